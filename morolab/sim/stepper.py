"""The Smart Servo dynamics, stepped in numpy for many servos at once.

A :class:`ServoStepper` holds the state of ``(sets, joints)`` servos (a set is one robot's
servos) and advances all of them by one step ``dt`` per :meth:`ServoStepper.step`; the batch
simulator (:func:`~morolab.sim.simulate_many`) steps one set per move. The single simulator
(:class:`~morolab.sim.SimBackend`) has the same dynamics as a scalar loop, which is 3 to 7 times
faster for one robot (numpy's cost per call, not per value, dominates there); the two perform
the same floating-point operations in the same order, and tests/test_sim_batch.py holds them
equal to the last bit. Change one, change both.

Each servo is in one of four modes:

- ``PWM`` (group B): driven towards the true speed of its last PWM (:func:`steady_speed`)
  through the driver's and rotor's lags, with limited acceleration, and slower while coasting
  down to a lower speed; on PWM 0 it stops with the stop deceleration instead (no drive).
- ``REGULATE`` (group A): its own regulator aims at a goal angle at a set speed; on arrival
  (within ``arrive_band``, or once it runs past the goal) it switches to ``BRAKE``.
- ``BRAKE``: the hard stop at the goal with the brake deceleration, then ``HOLD`` at rest.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInputError
from .servo import ServoArray, steady_speed

__all__ = ["ServoStepper", "PWM", "REGULATE", "BRAKE", "HOLD", "lag", "check_dt"]

PWM, REGULATE, BRAKE, HOLD = 0, 1, 2, 3


class ServoStepper:
    """The state of ``servos.shape = (sets, joints)`` simulated servos, stepped together.

    ``pos`` (°), ``vel`` (°/s), ``drive`` (°/s, the driver's lagged target), ``pwm``, ``mode``;
    all of shape ``(sets, joints)``. Integration: the velocity changes once per step, the
    position follows by the trapezoid rule.

    >>> import morolab as ml
    >>> from morolab.sim.servo import ServoArray
    >>> stepper = ServoStepper(ServoArray([ml.servo_set(3, seed=s) for s in range(2)]), 0.001)
    >>> stepper.send([0, 1], [[20, 0, -20], [20, 0, -20]])
    >>> for _ in range(1000):
    ...     stepper.step()
    >>> stepper.vel.round(1)
    array([[ 79.3,   0. , -80.2],
           [ 79.7,   0. , -79.7]])
    """

    def __init__(self, servos: ServoArray, dt: float):
        self.servos = servos
        self.dt = float(dt)
        self.half_dt = 0.5 * self.dt
        for name, value in self._coefficients(slice(None)).items():
            setattr(self, name, value)
        self.reset(np.zeros(servos.shape))

    def _coefficients(self, rows) -> dict[str, np.ndarray]:
        """The per-step coefficients of the servo sets ``rows``, from their parameters."""
        s, dt = self.servos, self.dt
        return {"kd": lag(dt, s.tau_driver[rows]), "km": lag(dt, s.tau_rotor[rows]), "kc": lag(dt, s.tau_coast[rows]),
                "amax": s.a_max[rows] * dt, "dmax": s.coast_decel[rows] * dt, "brake": s.brake_decel[rows] * dt,
                "stop": s.stop_decel[rows] * dt}

    def retune(self, rows) -> None:
        """Take up new parameters of the servo sets ``rows`` (changed in place in :attr:`servos`),
        keeping every servo's state; they act from the next :meth:`send`."""
        for name, value in self._coefficients(rows).items():
            getattr(self, name)[rows] = value

    @property
    def shape(self) -> tuple[int, int]:
        return self.servos.shape

    def reset(self, q) -> None:
        """Every servo at rest at ``q`` (°, broadcast to ``(sets, joints)``), told PWM 0."""
        shape = self.shape
        self.pos = np.array(np.broadcast_to(np.asarray(q, dtype=float), shape))
        self.vel = np.zeros(shape)
        self.drive = np.zeros(shape)
        self.pwm = np.zeros(shape, dtype=int)
        self.target = np.zeros(shape)  # the speed the driver aims at (PWM's, or the regulator's)
        self.mode = np.full(shape, PWM, dtype=np.int8)
        self.goal = np.zeros(shape)
        self.set_speed = np.zeros(shape)
        self.braking = np.ones(shape, dtype=bool)  # stopping on PWM 0, braking or holding
        self.decel = self.stop.copy()  # the braking servos' speed change per step
        self._regulating = False
        self._arriving = False

    def send(self, sets, pwm, target=None) -> None:
        """Command a PWM row (whole numbers, one per joint) to each of the servo ``sets``
        (indices); ``target`` is their true speeds if known already (:func:`steady_speed`)."""
        pwm = np.asarray(pwm)
        if target is None:
            target = steady_speed(pwm, self.servos.take(sets))
        self.pwm[sets] = pwm
        self.mode[sets] = PWM
        self.target[sets] = target
        self.braking[sets] = pwm == 0
        self.decel[sets] = self.stop[sets]

    def send_one(self, index: tuple[int, int], pwm: int) -> None:
        """Command one servo's PWM: ``index`` is (set, joint)."""
        self.pwm[index] = pwm
        self.mode[index] = PWM
        self.target[index] = float(self.servos.sets[index[0]][index[1]].steady_speed(pwm))
        self.braking[index] = pwm == 0
        self.decel[index] = self.stop[index]

    def move(self, index: tuple[int, int], angle: float, speed: float) -> None:
        """Group A for one servo: regulate to ``angle`` (°) at ``speed`` (°/s, capped at its
        v_max), then brake there."""
        self.goal[index] = float(angle)
        self.set_speed[index] = min(float(speed), float(self.servos.v_max[index]))
        self.mode[index] = REGULATE
        self.pwm[index] = 0
        self.braking[index] = False
        self._regulating = True

    def _regulate(self) -> None:
        """Group A: each regulating servo's target speed towards its goal; arrivals brake."""
        regulating = self.mode == REGULATE
        if not regulating.any():
            self._regulating = False
            return
        v = self.vel
        err = self.goal - self.pos
        arrive = regulating & ((np.abs(err) <= self.servos.arrive_band) | ((v != 0.0) & (err * v < 0.0)))
        if arrive.any():
            self.mode[arrive] = BRAKE
            self.braking[arrive] = True
            self.decel[arrive] = self.brake[arrive]
            self._arriving = True
        s = self.servos
        speed = np.minimum(self.set_speed, np.maximum(s.v_min, s.regulator_gain * np.abs(err)))
        self.target = np.where(regulating & ~arrive, np.where(err > 0, speed, -speed), self.target)

    def step(self) -> None:
        """One integration step of every servo."""
        if self._regulating:
            self._regulate()
        v = self.vel
        speed = np.abs(v)
        # driving (speeding up, or reversing) vs coasting down on a lower PWM
        d = self.target - self.drive
        d *= self.kd
        d += self.drive
        coasting = d * v >= 0.0
        coasting &= np.abs(d) < speed
        dv = d - v
        dv *= np.where(coasting, self.kc, self.km)
        limit = np.where(coasting, self.dmax, self.amax)
        np.minimum(dv, limit, out=dv)
        np.negative(limit, out=limit)
        np.maximum(dv, limit, out=dv)
        dv += v
        if self.braking.any():
            # stopping, braking or holding: no drive, a fixed deceleration down to rest
            stopped = v - np.sign(v) * self.decel
            stopped[speed <= self.decel] = 0.0
            new_v = np.where(self.braking, stopped, dv)
            self.drive = np.where(self.braking, 0.0, d)
        else:  # every servo driven (the common case while a move runs): the same values, fewer calls
            new_v, self.drive = dv, d
        if self._arriving:
            self._hold(new_v)
        v += new_v
        v *= self.half_dt  # 0.5 * (v + new_v) * dt to the last bit: halving is exact
        self.pos += v
        self.vel = new_v

    def _hold(self, new_v: np.ndarray) -> None:
        braking = self.mode == BRAKE
        self.mode[braking & (new_v == 0.0)] = HOLD
        self._arriving = bool((self.mode == BRAKE).any())

    #: Everything the stepper holds per servo.
    PER_SERVO = ("kd", "km", "kc", "amax", "dmax", "brake", "stop", "pos", "vel", "drive", "pwm", "target",
                 "mode", "goal", "set_speed", "braking", "decel")

    def drop(self, count: int) -> None:
        """Forget the first ``count`` servo sets (finished moves of a batch): the others are
        then sets 0, 1, ..."""
        self.servos = self.servos.take(np.arange(count, self.shape[0]))
        for name in self.PER_SERVO:
            setattr(self, name, getattr(self, name)[count:].copy())

    def is_still(self) -> np.ndarray:
        """Per set: every servo at rest and nothing driving it (PWM without speed, or arrived)."""
        m = self.mode
        still = (np.abs(self.vel) < 0.5) & ((m == HOLD) | ((m == PWM) & (self.target == 0.0)))
        return still.all(axis=1)


def lag(dt: float, tau: np.ndarray) -> np.ndarray:
    """The fraction of the gap a first-order lag of time constant ``tau`` closes in ``dt``.

    math.exp per value: numpy's vectorised exp may differ in the last bit with the array's
    length, and a servo's coefficients must not depend on how many servos step with it.
    """
    tau = np.asarray(tau, dtype=float)
    return 1.0 - np.fromiter(map(math.exp, (-dt / tau).ravel().tolist()), float, count=tau.size).reshape(tau.shape)


def check_dt(dt: float) -> float:
    """The integration step the servo dynamics need: 2 ms or less."""
    if dt > 0.002:
        raise InvalidInputError(f"dt = {dt} s is too coarse for the servo dynamics: use 0.002 s or less.")
    return dt
