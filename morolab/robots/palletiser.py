"""The palletising robot: a turning base and a two-link arm kept level by a parallelogram."""

from __future__ import annotations

import numpy as np

from .base import Robot, acos_or_nan

__all__ = ["Palletiser"]


_acos = acos_or_nan


class Palletiser(Robot):
    """The palletiser (library class ``morobot_p``).

    Servo 1 turns the base (q1 = m1); servo 2 lifts the upper arm ``a1`` = 120 mm (q2 = m2, from
    the horizontal); servo 3 sets, through a parallelogram, the elevation of the forearm ``a2`` =
    150 mm to -(m3 + 90)°; the flange sits ``a3`` = 26.27 mm ahead of the wrist and stays level.
    The shoulder is ``d1`` = 88.2 mm above the base; the pose frame is shifted 10 mm in x and
    -15 mm in z. Pose ``(x, y, z)`` in mm.

    The interior elbow angle is 90° - m2 - m3; the library keeps it within [20°, 135°], and so
    does this model. Home is (0, 75, -25): elbow angle 40°.

    >>> robot = Palletiser()
    >>> robot.fk(robot.home).round(2)
    array([130.72,   0.  ,  53.16])
    >>> robot.ik([130.72, 0, 53.16]).round(2)
    array([  0.,  75., -25.])
    """

    name = "palletiser"
    title = "palletiser"
    d1 = 88.2
    a1 = 120.0
    a2 = 150.0
    a3 = 26.27
    x_offset = 10.0
    z_offset = -15.0
    joint_names = ("joint 1 (base)", "joint 2 (upper arm)", "joint 3 (forearm)")
    limits = np.array([[-360.0, 360.0], [0.0, 115.0], [-100.0, 28.0]])
    elbow_range = (20.0, 135.0)
    branches = ("elbow-up",)
    view = "side"
    view_labels = ("reach along the arm [mm]", "z [mm]")

    @property
    def home(self) -> np.ndarray:
        return np.array([0.0, 75.0, -25.0])

    def project(self, points, q=None) -> tuple[np.ndarray, ...]:
        """The arm's own vertical plane: distance from the base axis against height. With ``q``
        the points are projected on the arm's heading (exact for the arm); without it each
        point's own reach is used."""
        pts = np.asarray(points, dtype=float)
        rel = pts[:, :2] - [self.x_offset, 0.0]
        if q is None:
            return np.hypot(rel[:, 0], rel[:, 1]) + self.x_offset, pts[:, 2]
        heading = np.radians(np.asarray(q, dtype=float).reshape(-1)[0])
        return rel @ np.array([np.cos(heading), np.sin(heading)]) + self.x_offset, pts[:, 2]

    def elbow_angle(self, q) -> np.ndarray:
        """The interior angle between upper arm and forearm, 90° - m2 - m3 (degrees)."""
        q = self.as_joints(q)
        return 90.0 - q[..., 1] - q[..., 2]

    def _extra_ok(self, q):
        elbow = 90.0 - q[..., 1] - q[..., 2]
        lo, hi = self.elbow_range
        return (elbow >= lo - 1e-9) & (elbow <= hi + 1e-9)

    def _extra_problem(self, q):
        lo, hi = self.elbow_range
        return (
            f"the elbow angle 90 - q2 - q3 would be {90.0 - q[1] - q[2]:.4g}°, outside the "
            f"palletiser's rule {lo:g} <= 90 - q2 - q3 <= {hi:g}"
        )

    def _fk(self, q):
        t1, t2 = np.radians(q[..., 0]), np.radians(q[..., 1])
        t23 = np.radians(-q[..., 2] - 90.0)  # the forearm's elevation
        reach = self.a1 * np.cos(t2) + self.a2 * np.cos(t23) + self.a3
        z = self.d1 + self.a1 * np.sin(t2) + self.a2 * np.sin(t23) + self.z_offset
        return np.stack([np.cos(t1) * reach + self.x_offset, np.sin(t1) * reach, z], axis=-1)

    def _planar(self, p):
        x, y = p[..., 0] - self.x_offset, p[..., 1]
        rho = np.hypot(x, y) - self.a3
        h = p[..., 2] - self.z_offset - self.d1
        return x, y, rho, h

    def _ik(self, p, branch):
        x, y, rho, h = self._planar(p)
        s2 = rho**2 + h**2
        s = np.sqrt(s2)
        with np.errstate(invalid="ignore", divide="ignore"):
            q2 = _acos((self.a1**2 + s2 - self.a2**2) / (2 * self.a1 * s)) + np.arctan2(h, rho)
        elbow = _acos((self.a1**2 + self.a2**2 - s2) / (2 * self.a1 * self.a2))
        q1 = np.degrees(np.arctan2(y, x))
        return np.stack([q1, np.degrees(q2), 90.0 - np.degrees(q2) - np.degrees(elbow)], axis=-1)

    def _reach_problem(self, p):
        _, _, rho, h = self._planar(p[None, :])
        s = float(np.hypot(rho[0], h[0]))
        lo, hi = abs(self.a2 - self.a1), self.a1 + self.a2
        if not lo <= s <= hi:
            return (
                f"the wrist would be {s:.2f} mm from the shoulder, outside the arm's reach "
                f"[{lo:g}, {hi:g}] mm"
            )
        return ""

    def links(self, q):
        q = self.as_joints(q).reshape(3)
        t1, t2, t23 = np.radians(q[0]), np.radians(q[1]), np.radians(-q[2] - 90.0)
        u = np.array([np.cos(t1), np.sin(t1), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        base = np.array([self.x_offset, 0.0, self.z_offset])
        shoulder = base + self.d1 * up
        elbow = shoulder + self.a1 * (np.cos(t2) * u + np.sin(t2) * up)
        wrist = elbow + self.a2 * (np.cos(t23) * u + np.sin(t23) * up)
        tcp = wrist + self.a3 * u
        return [np.array([base, shoulder, elbow, wrist, tcp])]
