"""The "true" Smart Servo the simulator runs: what a real motor does with a PWM command, which is
not what the planner's calibration (:mod:`morolab.motor`) believes.

Every parameter has a unit and a source. Where the paper and the morobot library give no
number, the value is an assumption chosen to reproduce the paper's reported behaviour, and says
so.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from .._checks import as_count
from ..errors import InvalidInputError
from ..motor import TABLE_1

__all__ = ["ServoDynamics", "ServoArray", "servo_set", "perturbed_servo_set", "PERTURBED", "steady_speed", "NOMINAL",
           "PARAMETERS"]


@dataclass(frozen=True)
class ServoDynamics:
    """Physical parameters of one simulated Smart Servo.

    Speed at a steady PWM ``p`` (|p| >= ``pwm_min``):
    ``line(p) - (line(8) - v_min) * exp(-(|p| - 8) / knee_pwm)`` times ``gain``, capped
    at ``v_max``; 0 inside the dead band. The line is the paper's Fig. 6 fit; the knee bends it
    down to Table 1's measured speed at PWM 8, which is why the fit disagrees with Table 1.
    The velocity follows that speed through two lags (driver, then rotor) and an acceleration
    limit; group A moves use the servo's own regulator and brake.
    """

    #: |PWM| below which the motor does not turn (paper 4.1: "the minimum PWM value at which the
    #: motors rotate reliably is 8").
    pwm_min: int = 8
    #: Speed at PWM 8, °/s (paper Table 1; 27.59 for motor 3, the paper's v_min).
    v_min: float = 27.59
    #: The paper's fit above the dead band, v = slope * PWM + intercept (eq 17, Fig. 6), °/s.
    slope: float = 3.5096
    intercept: float = 8.974
    #: PWM over which the true curve joins the fitted line, in PWM units (assumption: the paper
    #: gives only the line and the PWM 8 point; 2 joins them by PWM ~15).
    knee_pwm: float = 2.0
    #: Top speed, °/s (the morobot library caps servo speed at 50 rpm = 300 °/s).
    v_max: float = 300.0
    #: This motor's speed relative to the nominal curve (seeded spread between motors; 1 = nominal).
    gain: float = 1.0
    #: Reverse speed relative to forward (assumption: the paper fits only positive speeds).
    reverse_gain: float = 1.0
    #: Driver (current) time constant, s (assumption: small geared DC servo).
    tau_driver: float = 0.008
    #: Rotor/gearbox time constant, s (assumption; with tau_driver it sets how far a 36-ms
    #: synchronised segment overshoots, paper 4.3.3 and Fig. 10).
    tau_rotor: float = 0.025
    #: Rotor time constant while the motor slows down on a lower PWM, s (assumption: the PWM
    #: driver drives harder than it brakes, so the motor coasts past where a faster plan wanted
    #: it to slow down; this is the overshoot at high speed of the paper's Fig. 12 and Table 2).
    tau_coast: float = 0.05
    #: Largest acceleration, °/s² (assumption; limits how fast a joint reaches 139 °/s).
    a_max: float = 3000.0
    #: Largest deceleration while coasting down on a lower PWM, °/s² (assumption, as tau_coast:
    #: a fast joint cannot shed speed as quickly as a plan asks, and overshoots).
    coast_decel: float = 400.0
    #: Deceleration when told PWM 0 (a stop), °/s² (assumption: the driver brakes on 0, so a
    #: stopped joint stands still within a few tens of milliseconds; the stop-and-go of Fig. 13).
    stop_decel: float = 1500.0
    #: Group A: the servo's own position regulator gain, 1/s, and the band (°) in which it
    #: counts as arrived and brakes (assumptions: a stiff regulator that stops at the target).
    regulator_gain: float = 12.0
    arrive_band: float = 0.3
    #: Group A brake: deceleration, °/s², while stopping at the target (assumption: an abrupt
    #: stop, the jerk of the paper's Fig. 2).
    brake_decel: float = 20000.0
    #: Encoder counts per revolution (Smart Servo: 4096, 0.088° each).
    counts_per_rev: int = 4096

    def __post_init__(self) -> None:
        for name in ("v_min", "slope", "knee_pwm", "v_max", "gain", "reverse_gain", "tau_driver",
                     "tau_rotor", "tau_coast", "a_max", "coast_decel", "stop_decel", "regulator_gain", "arrive_band", "brake_decel"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
                raise InvalidInputError(f"ServoDynamics.{name} must be a positive number, got {value!r}.")
        as_count(self.pwm_min, "pwm_min")
        as_count(self.counts_per_rev, "counts_per_rev")

    def steady_speed(self, pwm) -> np.ndarray:
        """The speed (°/s) the motor settles at for each PWM: the true curve, not the fit."""
        return steady_speed(pwm, self)


def steady_speed(pwm, servo) -> np.ndarray:
    """The true speed curve (°/s) of :class:`ServoDynamics` for ``pwm``, the one copy of it.

    ``servo`` is a ServoDynamics (scalar parameters) or a :class:`ServoArray` (an array per
    parameter, broadcast against ``pwm``).
    """
    p = np.asarray(pwm, dtype=float)
    mag = np.abs(p)
    line = servo.slope * mag + servo.intercept
    shortfall = (servo.slope * servo.pwm_min + servo.intercept) - servo.v_min
    speed = (line - shortfall * np.exp(-(mag - servo.pwm_min) / servo.knee_pwm)) * servo.gain
    speed = np.where(p < 0, speed * servo.reverse_gain, speed)
    speed = np.minimum(speed, servo.v_max)
    return np.where(mag < servo.pwm_min, 0.0, np.sign(p) * speed)


#: The names of ServoDynamics' parameters, in field order.
PARAMETERS = tuple(f.name for f in fields(ServoDynamics))
#: The nominal Smart Servo: the one source of the model's constants (the controller's belief and
#: the on-board mirror read theirs from here).
NOMINAL = ServoDynamics()


class ServoArray:
    """Many simulated servos at once: each :class:`ServoDynamics` parameter as an array of shape
    ``(sets, joints)``, one row per robot's servo set. What the vectorised stepper reads.

    >>> import morolab as ml
    >>> bank = ServoArray([ml.servo_set(3, seed=s) for s in range(4)])
    >>> bank
    ServoArray(4 sets x 3 joints)
    >>> bank.gain.shape
    (4, 3)
    """

    def __init__(self, sets):
        rows = [tuple(row) for row in sets]
        if not rows or not rows[0]:
            raise InvalidInputError("a ServoArray needs at least one set of at least one ServoDynamics.")
        joints = len(rows[0])
        for i, row in enumerate(rows):
            if len(row) != joints or not all(isinstance(s, ServoDynamics) for s in row):
                raise InvalidInputError(
                    f"servo set {i} must be {joints} ServoDynamics like the first set, got {len(row)} items "
                    f"of types {sorted({type(s).__name__ for s in row})}."
                )
        self.sets = rows
        unique: dict[int, int] = {}  # each distinct servo object once (a set repeated for many moves)
        servos = []
        for s in (s for row in rows for s in row):
            if id(s) not in unique:
                unique[id(s)] = len(servos)
                servos.append(s)
        table = np.array([[getattr(s, name) for name in PARAMETERS] for s in servos], dtype=float)
        index = np.array([[unique[id(s)] for s in row] for row in rows])
        for k, name in enumerate(PARAMETERS):
            setattr(self, name, table[index, k])

    @classmethod
    def of(cls, **parameters) -> "ServoArray":
        """Servos given parameter by parameter: each a number or an array (ServoDynamics' field
        names; those left out take the nominal :class:`ServoDynamics`' value), broadcast to one
        shape of two axes. What the controller's belief steps: one servo per joint and particle.

        >>> bank = ServoArray.of(gain=[[1.0, 1.1], [0.9, 1.0]], tau_coast=0.06)
        >>> bank, bank.tau_coast.tolist(), float(bank.v_max[0, 0])
        (ServoArray(2 sets x 2 joints), [[0.06, 0.06], [0.06, 0.06]], 300.0)
        """
        unknown = sorted(set(parameters) - set(PARAMETERS))
        if unknown:
            raise InvalidInputError(f"a ServoArray has no parameter {unknown[0]!r}: use the fields of ServoDynamics "
                                    f"({', '.join(PARAMETERS)}).")
        values = {name: np.asarray(parameters.get(name, getattr(NOMINAL, name)), dtype=float) for name in PARAMETERS}
        shape = np.broadcast_shapes(*(v.shape for v in values.values()))
        if len(shape) != 2:
            raise InvalidInputError(f"a ServoArray's parameters broadcast to two axes (sets, joints), "
                                    f"got shape {shape}.")
        out = object.__new__(cls)
        out.sets = None  # no ServoDynamics behind these servos
        for name, value in values.items():
            if not (np.isfinite(value).all() and (value > 0).all()):
                raise InvalidInputError(f"ServoArray.of: {name} must be positive numbers, "
                                        f"got {value.ravel()[:6].tolist()}.")
            setattr(out, name, np.array(np.broadcast_to(value, shape)))
        return out

    @property
    def shape(self) -> tuple[int, int]:
        """(sets, joints)."""
        return self.gain.shape

    def __repr__(self) -> str:
        n, j = self.shape
        return f"ServoArray({n} set{'' if n == 1 else 's'} x {j} joint{'' if j == 1 else 's'})"

    def take(self, sets) -> "ServoArray":
        """The servo sets at indices ``sets``, as a ServoArray."""
        out = object.__new__(ServoArray)
        out.sets = None if self.sets is None else [self.sets[i] for i in np.atleast_1d(sets)]
        for name in PARAMETERS:
            setattr(out, name, getattr(self, name)[sets])
        return out

    def steady_speed(self, pwm) -> np.ndarray:
        """The speed (°/s) each servo settles at for ``pwm`` (broadcast against ``(sets, joints)``)."""
        return steady_speed(pwm, self)


def servo_set(joints: int, *, seed: int | None = 0, spread: float = 0.02, **overrides) -> tuple[ServoDynamics, ...]:
    """One ServoDynamics per joint: the Table 1 motors' speeds at PWM 8 (motors 1, 2, 3, then
    repeating), times a seeded random gain of standard deviation ``spread`` (default 2%).

    The same seed gives the same motors. ``overrides`` set any other parameter for all joints.

    >>> [round(s.v_min, 2) for s in servo_set(3, spread=0)]
    [26.0, 27.37, 27.59]
    """
    joints = as_count(joints, "joints")
    if not (np.isfinite(spread) and 0 <= spread < 0.5):
        raise InvalidInputError(f"spread must be a fraction between 0 and 0.5, got {spread!r}.")
    rng = np.random.default_rng(seed)
    gains = 1.0 + spread * rng.standard_normal(joints) if spread else np.ones(joints)
    base = ServoDynamics(**overrides)
    out = []
    for j, g in zip(range(joints), gains):
        per_joint = {}
        if "v_min" not in overrides:  # an explicit value wins over Table 1
            per_joint["v_min"] = TABLE_1[j % 3 + 1]["velocity"]
        if "gain" not in overrides:
            per_joint["gain"] = float(max(0.5, g))
        out.append(replace(base, **per_joint))
    return tuple(out)


#: The parameters a perturbed servo set draws within its spread (dead band, gains, lags, coasting,
#: acceleration and braking): a model the planner's calibration no longer fits.
PERTURBED = ("pwm_min", "gain", "reverse_gain", "tau_driver", "tau_rotor", "tau_coast", "a_max",
             "coast_decel", "stop_decel")


def perturbed_servo_set(index: int, joints: int = 3, spread: float = 0.25) -> tuple[ServoDynamics, ...]:
    """Servo set ``index`` of the perturbed model: the motors of ``servo_set(joints, seed=index)``
    with every parameter in :data:`PERTURBED` multiplied by a draw in [1 - spread, 1 + spread]
    (the dead band rounded to whole PWM). A claim about the robot should hold on these too.

    >>> a, b = perturbed_servo_set(0), perturbed_servo_set(0)
    >>> a == b and a != servo_set(3, seed=0)
    True
    """
    if not (np.isfinite(spread) and 0 <= spread < 1):
        raise InvalidInputError(f"spread must be a fraction between 0 and 1, got {spread!r}.")
    rng = np.random.default_rng(10_000 + index)
    out = []
    for s in servo_set(joints, seed=index):
        draws = {name: getattr(s, name) * rng.uniform(1 - spread, 1 + spread) for name in PERTURBED}
        draws["pwm_min"] = int(round(draws["pwm_min"]))
        out.append(replace(s, **draws))
    return tuple(out)
