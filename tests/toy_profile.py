"""A profile written outside the package, in one file, as a course's student or instructor
would add one: two cubics per joint that meet half way through t1 at the middle position, with
1.25 times the mean speed there. Importing this file registers it as ``toy`` (the tests that use
it unregister it after, so that the rest of the suite sees the package's profiles alone); copied
into ``morolab/profiles/`` as it is, it is one of the package's profiles."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from morolab.profiles import Pieces, Profile, cubic_coefficients, register_profile


@register_profile
@dataclass(frozen=True)
class Toy(Profile):
    """Two cubics per joint: (q0, v0) to the middle position at ``boost`` times the mean speed in
    t1 / 2, then on to (q1, v1)."""

    name = "toy"
    degree = 3
    pieces_per_joint = 2

    boost: float = 1.25

    def pieces(self, q0, q1, v0, v1, t1):
        half = np.broadcast_to(np.asarray(t1, dtype=float)[:, None], np.shape(q0)) / 2
        middle = (q0 + q1) / 2
        speed = self.boost * (q1 - q0) / (2 * half)
        first = cubic_coefficients(q0, middle, v0, speed, half)
        second = cubic_coefficients(middle, q1, speed, v1, half)
        breaks = np.stack([0 * half, half, 2 * half], axis=-1)
        return Pieces(breaks, np.stack([first, second], axis=-2))
