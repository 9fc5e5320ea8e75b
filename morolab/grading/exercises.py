"""Every exercise the course ships, by key: the paper's math (:mod:`.sets_paper`), the stepping
line on the simulated robot (:mod:`.sets_robot`), the design sets (:mod:`.sets_design`) and the
profiles beyond the paper (:mod:`.sets_profiles`).
What an exercise is made of is in :mod:`.kit`.

An exercise's checks say what passes and why not for every rule its prompt states (its visible
cases); its hidden cases, grouped in named categories, are drawn afresh for each grading run.
"""

from __future__ import annotations

from .kit import BACKEND, CallFailed, Case, Exercise, Parameters, ReferenceFailed, answer
from .sets_design import DESIGN
from .sets_profiles import PROFILES_SETS
from .sets_paper import CUBIC, CUBIC_PEAK, IK, LINE, OVERSHOOT, PWM, QUINTIC, QUINTIC_PEAK, T1, VIA
from .sets_robot import STEPPING, SimHost, stepping_task

__all__ = ["Case", "Exercise", "Parameters", "EXERCISES", "CallFailed", "ReferenceFailed", "BACKEND", "answer",
           "SimHost", "stepping_task"]

EXERCISES: dict[str, Exercise] = {
    e.key: e for e in (CUBIC, CUBIC_PEAK, T1, PWM, VIA, LINE, QUINTIC, QUINTIC_PEAK, IK, STEPPING, OVERSHOOT, *DESIGN,
                       *PROFILES_SETS)
}
