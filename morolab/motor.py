"""The Makeblock Smart Servo as the planner sees it: dead band, velocity floor, PWM <-> velocity.

Facts (paper sections 3.1 and 4.1, Table 1, Fig. 6, eq 17):

- A PWM command with ``|PWM| < 8`` does not turn the motor reliably: that is the *dead band*.
- At PWM 8 the three servos of the RRR SCARA took 1923, 1826 and 1812 ms for 50°
  (26.00, 27.37 and 27.59 °/s, Table 1). The paper plans with the fastest of them,
  ``v_min = 27.59 °/s``: a travel time short enough for that motor is short enough for all.
- Above the floor, the paper fits ``v = 3.5096 · PWM + 8.974`` (eq 17) to positive velocities;
  negative velocities use the mirror image ``v = 3.5096 · PWM - 8.974``. PWM runs to ±255.

**The paper's two figures disagree, and this model reconciles them.** Eq 17 turns
``v_min = 27.59 °/s`` into PWM 5.3, inside the dead band, while Table 1 measured 26-27.6 °/s *at*
PWM 8; the fitted line is poor next to the dead band (it says 37.05 °/s at PWM 8). So
:meth:`Servo.to_pwm` uses the line only where it asks for at least PWM 8, and commands PWM 8 for
every speed from ``v_min`` up to the line's speed at PWM 8: PWM 8 is the slowest command that
runs, and Table 1 shows it runs at about ``v_min``. Every velocity of at least ``v_min`` thus gets
a PWM of at least 8. Speeds below ``v_min`` keep the line's answer (0 where the line would cross zero), which is
inside the dead band: the motor would not move, which is why the planner never commands them.

>>> import morolab as ml
>>> servo = ml.Servo.paper()
>>> servo
Servo('paper', v_min=27.59 °/s, dead band |PWM| < 8, PWM ±255, v = 3.5096·PWM + 8.974 forward, v = 3.5096·PWM - 8.974 reverse)
>>> servo.to_pwm([27.59, 37.05, 100.0, -100.0, 0.0])
array([  8,   8,  26, -26,   0])
>>> servo.to_velocity([5, 8, 26]).round(2)
array([  0.  ,  37.05, 100.22])
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from ._checks import as_count, as_float_array, as_scalar
from .errors import InvalidInputError, MotorLimitError

__all__ = ["PwmLine", "Servo", "TABLE_1", "PAPER", "MOROBOT", "SERVO_PRESETS", "servo_preset"]

#: Paper Table 1: per-motor time (ms, mean and standard deviation of 20 runs) to turn 50° at
#: PWM 8, and the velocity the paper prints (°/s). Motor 3 gives the paper's v_min.
TABLE_1: dict[int, dict[str, float]] = {
    1: {"time_ms": 1923.0, "sd_ms": 8.82, "velocity": 26.00},
    2: {"time_ms": 1826.0, "sd_ms": 10.15, "velocity": 27.37},
    3: {"time_ms": 1812.0, "sd_ms": 16.10, "velocity": 27.59},
}


@dataclass(frozen=True)
class PwmLine:
    """A straight calibration line ``v = slope · PWM + intercept`` (°/s against PWM).

    ``r2`` is the coefficient of determination when the line was fitted to data.

    >>> round(PwmLine(3.5096, 8.974).velocity(8), 4)
    37.0508
    """

    slope: float
    intercept: float
    r2: float | None = None

    def velocity(self, pwm):
        """The line's velocity (°/s) at ``pwm``."""
        return self.slope * pwm + self.intercept

    def pwm(self, velocity):
        """The PWM at which the line reaches ``velocity`` (°/s): the paper's eq 17 for the fit."""
        return (velocity - self.intercept) / self.slope

    def __str__(self) -> str:
        sign = "+" if self.intercept >= 0 else "-"
        return f"v = {self.slope:.5g}·PWM {sign} {abs(self.intercept):.5g}"


def _fit_line(pwm: np.ndarray, velocity: np.ndarray, direction: str) -> PwmLine:
    if np.unique(pwm).size < 2:
        raise InvalidInputError(
            f"fitting the {direction} direction needs measurements at two or more different PWM "
            f"values outside the dead band, got {np.unique(pwm).size}: measure more PWM values."
        )
    design = np.column_stack([pwm, np.ones_like(pwm)])
    (slope, intercept), *_ = np.linalg.lstsq(design, velocity, rcond=None)
    predicted = slope * pwm + intercept
    ss_tot = float(((velocity - velocity.mean()) ** 2).sum())
    r2 = 1.0 - float(((velocity - predicted) ** 2).sum()) / ss_tot if ss_tot > 0 else 1.0
    if slope <= 0:
        raise InvalidInputError(
            f"the {direction} measurements give a line whose velocity falls as |PWM| rises "
            f"(slope {slope:.4g} °/s per PWM): check the signs of the PWM and velocity values."
        )
    return PwmLine(float(slope), float(intercept), r2)


@dataclass(frozen=True, repr=False)
class Servo:
    """Calibration of one Smart Servo: what PWM to send for a velocity, and back.

    ``v_min`` (°/s) is the slowest reliable speed (the speed at PWM ``pwm_min``); ``forward`` and
    ``reverse`` are the calibration lines for positive and negative PWM; ``pwm_max`` the largest
    |PWM| the servo accepts; ``v_limit`` an optional extra cap on |velocity| (°/s) that the
    planner must respect (the published morobot library caps at 140 °/s).

    Build one with :meth:`paper`, :meth:`morobot` or :meth:`fit`.
    """

    name: str
    v_min: float
    forward: PwmLine
    reverse: PwmLine
    pwm_min: int = 8
    pwm_max: int = 255
    v_limit: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str):
            raise InvalidInputError(f"a Servo's name must be text, got {self.name!r}.")
        for label, line in (("forward", self.forward), ("reverse", self.reverse)):
            if not isinstance(line, PwmLine):
                raise InvalidInputError(f"{label} must be a PwmLine(slope, intercept), got {line!r}.")
        object.__setattr__(self, "v_min", as_scalar(self.v_min, "v_min", unit="°/s"))
        if self.v_min <= 0:
            raise InvalidInputError(f"v_min must be a positive velocity in °/s, got {self.v_min}.")
        for label in ("pwm_min", "pwm_max"):
            object.__setattr__(self, label, as_count(getattr(self, label), label))
        if self.v_limit is not None:
            object.__setattr__(self, "v_limit", as_scalar(self.v_limit, "v_limit", unit="°/s"))
        if not 0 < self.pwm_min < self.pwm_max:
            raise InvalidInputError(
                f"need 0 < pwm_min < pwm_max, got pwm_min={self.pwm_min}, pwm_max={self.pwm_max}."
            )
        for label, line in (("forward", self.forward), ("reverse", self.reverse)):
            if not (np.isfinite(line.slope) and line.slope > 0 and np.isfinite(line.intercept)):
                raise InvalidInputError(
                    f"the {label} line must rise with PWM (positive, finite slope), got {line}."
                )
        if self.v_limit is not None and not (np.isfinite(self.v_limit) and self.v_limit >= self.v_min):
            raise InvalidInputError(
                f"v_limit must be a velocity of at least v_min = {self.v_min} °/s, got {self.v_limit}."
            )

    # ---- presets -------------------------------------------------------------------------
    @classmethod
    def paper(cls, motor: int | None = None) -> "Servo":
        """The paper's calibration: eq 17 and its mirror, v_min from Table 1.

        ``motor`` None gives the paper's choice, v_min = 27.59 °/s (the fastest motor at PWM 8);
        1, 2 or 3 gives that motor's own Table 1 velocity.

        >>> Servo.paper(1).v_min
        26.0
        """
        if motor is None:
            v_min, name = TABLE_1[3]["velocity"], "paper"
        elif motor in TABLE_1:
            v_min, name = TABLE_1[motor]["velocity"], f"paper motor {motor}"
        else:
            raise InvalidInputError(f"motor must be 1, 2 or 3 (Table 1's motors) or None, got {motor!r}.")
        return cls(name, v_min, PwmLine(3.5096, 8.974), PwmLine(3.5096, -8.974))

    @classmethod
    def morobot(cls) -> "Servo":
        """The published morobot library's constants: v_min 25.58854 °/s,
        PWM = (v + 12) / 4.6109 forward, (v - 9.1866) / 4.6109 reverse, |v| capped at 140 °/s.

        >>> Servo.morobot().to_pwm([140.0, -140.0])
        array([ 33, -32])
        """
        return cls(
            "morobot",
            25.58854,
            PwmLine(4.6109, -12.0),
            PwmLine(4.6109, 9.1866),
            v_limit=140.0,
        )

    @classmethod
    def fit(
        cls,
        pwm,
        velocity,
        *,
        v_min: float | None = None,
        name: str = "fitted",
        mirror: bool = False,
        pwm_min: int = 8,
        pwm_max: int = 255,
    ) -> "Servo":
        """Least-squares calibration from measured (PWM, velocity) pairs, as in the paper's Fig. 6.

        One line per direction: positive PWM values fit ``forward``, negative ones ``reverse``.
        Measurements inside the dead band (``|PWM| < pwm_min``) are left out: the motor does not
        run there reliably. With ``mirror=True`` a missing direction is the mirror of the other.
        ``v_min`` defaults to the slowest speed measured at ``±pwm_min`` (the larger of the two
        directions' means, as the paper takes the fastest motor), or, without such
        measurements, to the lines' speed there.

        >>> pwm = [8, 8, 20, 40, 60, -8, -20, -40, -60]
        >>> vel = [27.5, 27.7, 79.0, 149.0, 219.0, -27.0, -78.0, -150.0, -220.0]
        >>> servo = Servo.fit(pwm, vel)
        >>> round(servo.v_min, 2), str(servo.forward)
        (27.6, 'v = 3.6779·PWM + 0.40063')
        """
        p = as_float_array(pwm, "pwm").ravel()
        v = as_float_array(velocity, "velocity", unit="°/s").ravel()
        if p.shape != v.shape:
            raise InvalidInputError(
                f"pwm and velocity must pair up one to one, got {p.size} PWM values and {v.size} velocities."
            )
        keep = np.abs(p) >= pwm_min
        p, v = p[keep], v[keep]
        if np.any(np.sign(v) * np.sign(p) < 0):
            i = int(np.argmax(np.sign(v) * np.sign(p) < 0))
            raise InvalidInputError(
                f"measurement PWM {p[i]:g} -> {v[i]:g} °/s runs against its PWM's sign: "
                "give negative velocities for negative PWM."
            )
        lines = _direction_lines(p, v, pwm_min, mirror)
        if v_min is None:
            at_floor = []
            for sign, line in ((1, lines["forward"]), (-1, lines["reverse"])):
                m = p == sign * pwm_min
                at_floor.append(float(np.abs(v[m]).mean()) if m.any() else abs(line.velocity(sign * pwm_min)))
            v_min = max(at_floor)
        else:
            v_min = as_scalar(v_min, "v_min", unit="°/s")
        return cls(name, float(v_min), lines["forward"], lines["reverse"], pwm_min, pwm_max)

    # ---- limits --------------------------------------------------------------------------
    @property
    def v_max(self) -> float:
        """The largest |velocity| (°/s) the planner may command, in either direction."""
        top = min(self.forward.velocity(self.pwm_max), -self.reverse.velocity(-self.pwm_max))
        return float(min(top, self.v_limit)) if self.v_limit is not None else float(top)

    # ---- conversions ---------------------------------------------------------------------
    def to_pwm(self, velocity) -> np.ndarray:
        """The whole-number PWM command for each velocity (°/s); 0 stays 0.

        Uses the direction's line, raised to at least ``pwm_min`` for every ``|v| >= v_min``
        (see the module's note on the dead band). A velocity above :attr:`v_max` raises
        :class:`~morolab.errors.MotorLimitError`.
        """
        v = as_float_array(velocity, "velocity", unit="°/s")
        top = self.v_max
        if v.size and max(v.max(), -v.min()) > top + 1e-9 * top:
            bad = float(v.flat[int(np.argmax(np.abs(v)))])
            raise MotorLimitError(
                f"velocity {bad:.4g} °/s is beyond what servo '{self.name}' can run "
                f"(|v| <= {top:.4g} °/s): plan a longer or shorter move."
            )
        # each direction's line (eq 17); below v_min no floor (the motor would not move)
        f, r = self.forward, self.reverse
        sign = np.sign(v)
        if f.slope == r.slope and f.intercept == -r.intercept:  # mirror images (the paper's): one line, signed
            intercept, slope = sign * f.intercept, f.slope
        else:
            back = v < 0
            intercept, slope = np.where(back, r.intercept, f.intercept), np.where(back, r.slope, f.slope)
        low = (np.abs(v) >= self.v_min * (1 - 1e-12)) * float(self.pwm_min)
        pwm = line_pwm(v, intercept, slope, sign, low, self.pwm_max)
        return pwm if pwm.ndim else pwm[()]

    def to_velocity(self, pwm) -> np.ndarray:
        """The calibrated velocity (°/s) at each PWM: 0 inside the dead band, else the line."""
        p = as_float_array(pwm, "pwm")
        if (np.abs(p) > self.pwm_max).any():
            bad = float(p.flat[int(np.argmax(np.abs(p)))])
            raise InvalidInputError(f"PWM {bad:g} is outside the servo's range ±{self.pwm_max}.")
        v = np.where(p >= 0, self.forward.velocity(p), self.reverse.velocity(p))
        return np.where(np.abs(p) < self.pwm_min, 0.0, v)

    def in_dead_band(self, pwm) -> np.ndarray:
        """True where a PWM command is non-zero but too small to turn the motor."""
        p = as_float_array(pwm, "pwm")
        return (p != 0) & (np.abs(p) < self.pwm_min)

    def __repr__(self) -> str:
        cap = f", |v| <= {self.v_limit:g} °/s" if self.v_limit is not None else ""
        return (
            f"Servo({self.name!r}, v_min={self.v_min:.4g} °/s, dead band |PWM| < {self.pwm_min}, "
            f"PWM ±{self.pwm_max}{cap}, {self.forward} forward, {self.reverse} reverse)"
        )

    def plot(self, ax=None, **kwargs):
        """Draw velocity against PWM: the lines, the dead band, v_min; returns a :class:`~morolab.viz.Plot`."""
        from .viz import plot_servo

        return plot_servo(self, ax=ax, **kwargs)


PAPER = Servo.paper()
MOROBOT = Servo.morobot()
SERVO_PRESETS: dict[str, Servo] = {"paper": PAPER, "morobot": MOROBOT}


def servo_preset(name: str) -> Servo:
    """The named calibration: ``'paper'`` or ``'morobot'``.

    >>> servo_preset("morobot").v_min
    25.58854
    """
    try:
        return SERVO_PRESETS[name]
    except (KeyError, TypeError):
        raise InvalidInputError(
            f"unknown servo preset {name!r}: choose one of {', '.join(repr(k) for k in SERVO_PRESETS)}."
        ) from None


def _direction_lines(p: np.ndarray, v: np.ndarray, pwm_min: int, mirror: bool) -> dict[str, PwmLine]:
    """One fitted line per direction; a missing direction is refused, or mirrored."""
    lines: dict[str, PwmLine | None] = {"forward": None, "reverse": None}
    for direction, mask in (("forward", p > 0), ("reverse", p < 0)):
        if mask.any():
            lines[direction] = _fit_line(p[mask], v[mask], direction)
    for have, missing in (("forward", "reverse"), ("reverse", "forward")):
        if lines[missing] is None:
            if lines[have] is None or not mirror:
                raise InvalidInputError(
                    f"no measurements for the {missing} direction (PWM "
                    f"{'> ' if missing == 'forward' else '< -'}{pwm_min - 1}): measure it, or pass "
                    "mirror=True to use the mirror image of the other direction."
                )
            src = lines[have]
            lines[missing] = PwmLine(src.slope, -src.intercept, src.r2)
    return lines


def line_pwm(velocity, intercept, slope, sign, low, high, out: np.ndarray | None = None) -> np.ndarray:
    """Eq 17 in whole numbers, the one copy every PWM comes from: the PWM ``(velocity -
    intercept) / slope`` on the line of the direction ``sign`` (+1 forward, -1 reverse, 0 for
    PWM 0), rounded half away from zero, its magnitude kept within ``low`` .. ``high``. All
    arrays broadcast against ``velocity``; ``out`` (integers) receives the result if given.

    Rounding and sign are one step: adding half the sign and truncating (the cast to whole
    numbers) rounds the magnitude half up and keeps the sign, and since a truncation commutes
    with a clip to whole bounds, the clip to the signed bounds comes first, in the same pass.
    A line whose zero crossing lies above a slow speed gives it the wrong sign: ``low`` (0, or
    ``pwm_min`` out of the dead band) clips it. No checks: it is the motor model's own step
    (:meth:`Servo.to_pwm` for any velocity, :func:`floored_pwm` for the planner's commands).

    >>> line_pwm(np.array([100.0, -100.0]), np.array([8.974, -8.974]), 3.5096, np.array([1, -1]), 8, 255)
    array([ 26, -26])
    """
    x = np.asarray(np.subtract(velocity, intercept))  # laid out as the velocities are
    x /= slope
    # the bounds, signed: [low, high] going forward, [-high, -low] in reverse, [0, 0] standing
    # still (a minimum and a maximum: np.where's branches stall on a mix of signs)
    least, most = np.multiply(sign, low, dtype=float), np.multiply(sign, high, dtype=float)
    least, most = np.minimum(least, most), np.maximum(least, most)
    x += np.multiply(sign, 0.5)
    np.maximum(x, least, out=x)  # a clip, as two passes (numpy's clip against arrays is slower)
    return np.minimum(x, most, out=np.empty(x.shape, dtype=int) if out is None else out, casting="unsafe")


def floored_pwm(velocity: np.ndarray, direction: np.ndarray, servos: Sequence["Servo"],
                out: np.ndarray | None = None) -> np.ndarray:
    """The PWM of commands already raised to the velocity floor, as :meth:`Servo.to_pwm` gives
    it, for many slots at once: ``velocity`` (°/s) has the joints on its last axis and one
    servo per joint in ``servos``; ``direction`` (broadcasting against it) is +1 or -1 for a
    moving joint, whose velocity has that sign and at least its servo's v_min (the planner's
    floor), and 0 for one that does not move (PWM 0). The line is chosen per joint and
    direction, not per value, and every moving command is out of the dead band: no speed check
    (the planner makes it). No checks: the planner's fast path; students use :meth:`Servo.to_pwm`.

    >>> floored_pwm(np.array([[27.59, -100.0, 0.0]]), np.array([1, -1, 0]), (PAPER,) * 3)
    array([[  8, -26,   0]])
    """
    c = _constants(servos)
    if c["mirrored"]:  # the reverse line is the forward one mirrored (the paper's): one line, signed
        intercept, slope = direction * _per_joint(c["forward intercept"], direction), _per_joint(c["forward slope"], direction)
    else:  # each joint's line as x * 1 + y * 0, which is exactly x
        back = direction < 0
        ahead = ~back
        intercept, slope = (_per_joint(c["forward " + name], back) * ahead + _per_joint(c["reverse " + name], back) * back
                            for name in ("intercept", "slope"))
    low, high = (_per_joint(c[name], direction) for name in ("pwm_min", "pwm_max"))
    return line_pwm(velocity, intercept, slope, direction, low, high, out)


#: The largest float: beyond any velocity, and (unlike infinity) 0 when multiplied by 0.
_BEYOND = float(np.finfo(float).max)


def floor_bounds(direction: np.ndarray, servos: Sequence["Servo"]) -> tuple[np.ndarray, np.ndarray]:
    """The velocity floor as bounds to clip a planned velocity with: a joint moving in
    ``direction`` +1 is commanded at least its servo's v_min, one moving in -1 at most -v_min,
    one that does not move (0) exactly 0. ``direction`` has one column per servo.

    >>> low, high = floor_bounds(np.array([1, -1, 0]), (PAPER,) * 3)
    >>> np.clip([10.0, -50.0, 3.0], low, high)
    array([ 27.59, -50.  ,   0.  ])
    """
    along = direction * _per_joint(_constants(servos)["v_min"], direction)  # v_min along the way, 0 standing still
    beyond = direction * _BEYOND  # as good as infinity for a finite velocity, and 0 standing still
    return np.minimum(along, beyond), np.maximum(along, beyond)  # (no np.where: it stalls on mixed signs)


def _constants(servos: Sequence["Servo"]) -> dict:
    """The per-joint constants of the planner's floor and PWM for these servos: one number where
    every joint's servo agrees, else a tuple with one per joint."""
    first = servos[0]
    same = all(s is first or s == first for s in servos)
    values = {"v_min": [s.v_min for s in servos], "pwm_min": [s.pwm_min for s in servos],
              "pwm_max": [s.pwm_max for s in servos]}
    for side in ("forward", "reverse"):
        for name in ("intercept", "slope"):
            values[f"{side} {name}"] = [getattr(getattr(s, side), name) for s in servos]
    constants = {name: v[0] if same or all(x == v[0] for x in v) else tuple(v) for name, v in values.items()}
    constants["mirrored"] = all(s.forward.slope == s.reverse.slope and s.forward.intercept == -s.reverse.intercept
                                for s in (servos[:1] if same else servos))
    return constants


def _per_joint(value, like: np.ndarray):
    """A constant of :func:`_constants` as one number, or its joints' values spread over an
    array shaped and laid out as ``like`` (a per-joint row broadcast over slots and moves would
    make numpy step three values at a time)."""
    if not isinstance(value, tuple):
        return value
    spread = np.empty_like(like, dtype=np.asarray(value).dtype)
    spread[...] = value
    return spread


def as_servos(servo: Any, joints: int) -> tuple[Servo, ...]:
    """One Servo per joint from a Servo, a preset name, or a sequence of either (private helper)."""
    if isinstance(servo, (Servo, str)):
        one = servo_preset(servo) if isinstance(servo, str) else servo
        return (one,) * joints
    if isinstance(servo, Sequence) and not isinstance(servo, (bytes,)):
        items = tuple(servo_preset(s) if isinstance(s, str) else s for s in servo)
        if len(items) != joints or not all(isinstance(s, Servo) for s in items):
            raise InvalidInputError(
                f"servo must be one Servo (or preset name) for all joints or one per joint "
                f"({joints}), got {len(items)} item(s)."
            )
        return items
    raise InvalidInputError(
        f"servo must be a Servo, a preset name ('paper' or 'morobot') or one per joint, got {servo!r}."
    )
