"""The relay's on-board tracking controller, and its mirror in Python.

The relay firmware (``arduino/morolab_relay/tracker.*``) closes the loop itself: the host sends
each joint's motor model and the plan's segments as polynomial coefficients, and the Mega reads
the servos' angles every 10 ms on its own bus, estimates each joint's angle between the readout's
whole degrees, and sets the PWMs, so neither the USB link's latency nor the host's pace reaches
the loop. This module holds the same algorithm, step for step, so that it can be read, plotted and
run against any Backend (the simulator) from Python; ``tests/test_onboard.py`` holds the firmware's
C to it on the same inputs.

The algorithm, per joint, at every 10-ms tick:

1. **Estimate.** A model of the motor (:class:`MotorModel`: steady speed per PWM through a driver
   and a rotor lag, coasting at a limited deceleration, PWM 0 braking) is stepped every
   millisecond with the PWM really in force. It carries an interval that must hold the true
   angle: it widens by ``SPEED_DOUBT`` of the modelled speed plus ``DRIFT`` °/s, and every readout
   (the 1° cell it names) cuts it. A readout that leaves the cell pins the angle to the cell's
   edge within one period's travel. The estimate is the interval's middle.
2. **Track.** The commanded speed is the plan's velocity ``LEAD`` ahead plus ``KP`` times the
   error against the plan's position at the middle of the next command window, divided by the
   ratio the readouts found between the motor's speed and its model's (:meth:`TrackJoint.ratio`),
   turned into a PWM on the believed motor curve; a speed below the floor or between two PWM levels
   is made by a sigma-delta between the neighbouring levels (a dead-band PWM that coasts and the
   floor, or PWM n and n + 1). The plan's clock moves on a period a tick (the board's bus spaces
   the ticks about 13 ms apart, see ``HostTracker``'s ``ticks_ms``) and slows when a joint lags.
3. **Cut.** Near the goal the drive is cut at the millisecond whose predicted coast (from the
   speed the ratio gives) comes to rest on the goal (:func:`rest`, a closed form of the model's
   coast).
4. **Top up.** A joint at rest further than ``TOPUP_BAND`` from its goal gets a floor pulse whose
   predicted rest (at the ratio's speed) is nearest the goal, at most ``MAX_TOPUPS`` times.

The ratio shapes the PWMs and the predictions only: the estimate, and the relay's limit and
following-error checks, keep the model as sent: a readout that lies can change how hard the relay
drives, never where its checks reckon the joint is.

The constants below are the firmware's (``relay_config.h``, ``RELAY_TRACK_*``); a test reads the
header to prove they agree.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from .._checks import as_float_array
from ..errors import InvalidInputError
from ..motor import PAPER
from ..sim.servo import NOMINAL

__all__ = ["MotorModel", "BoardProgram", "TrackCore", "TrackJoint", "rest", "reference", "normalised", "TRACK_CONSTANTS",
           "NOMINAL_ERROR", "CALIBRATED_ERROR"]

# ---- the firmware's constants (relay_config.h RELAY_TRACK_*) ------------------------------------
PERIOD_MS = 10  # readout and control period
KP = 8.0  # 1/s, position-error gain
LEAD_MS = 30  # feedforward look-ahead while a joint speeds up (driver and rotor lags)...
LEAD_COAST_MS = 60  # ...and while it slows down (it coasts: the driver's and the coasting lag)
COAST_PWM = 2  # a dead-band PWM: the motor coasts (PWM 0 brakes)
CUT_BAND = 0.03  # °, a predicted rest this far short of the goal is good enough to cut
CUT_SPEED = 1.5  # the drive is cut only below 1.5 x the floor (unless it would overshoot anyway)
TOPUP_BAND = 0.08  # °, a joint at rest further than this from its goal gets a top-up
MAX_TOPUPS = 4
LAG_BAND = 0.4  # °, the plan's clock runs at full rate while every joint is this close...
LAG_SPAN = 1.5  # °, ...and slows to a tenth as the worst lag grows by this much more
SPEED_DOUBT = 0.05  # the estimate's interval widens by 5 % of the modelled speed...
DRIFT = 0.3  # °/s, ...plus this
CELL = 0.5 + 180.0 / NOMINAL.counts_per_rev  # °, half a readout cell plus half an encoder count (4096 per turn)
READ_NOISE = 0.05  # °, a reading's cell is widened by this: the Smart Servo's assumed noise, 1 sd (ml.ReadoutModel)
REST_SPEED = 0.3  # °/s, a joint slower than this (believed) is at rest
# the servo model's own constants are the simulator's nominal Smart Servo's (morolab.sim.servo)
A_MAX = NOMINAL.a_max  # °/s², the model's acceleration limit (3000)
STOP_DECEL = NOMINAL.stop_decel  # °/s², PWM 0 brakes (1500)
KNEE = NOMINAL.knee_pwm  # PWM over which the curve joins the calibration line (2)
V_MAX = NOMINAL.v_max  # °/s, the fastest steady speed a model gives (300)
KNEE_LEVELS = 16  # the knee's term counts up to 15 PWM above the dead band (e^-7.5: nothing beyond)
MAX_PULSE_MS = 40  # longest top-up pulse...
PULSE_STEP_MS = 2  # ...in steps of this
LANDING_STEPS = 60  # a landing's prediction steps the model at most this long before its closed form
TIMEOUT_FACTOR = 3  # a move not finished within 3 x its plan's duration...
TIMEOUT_MS = 4000  # ...plus this is a fault (FAULT LATE on the relay)
ARRIVE = 2.5  # °, every joint done with one further than this from its goal is no arrival (FAULT SHORT)
# The feedforward learns how fast the motor really runs against its model, per direction, from what
# the readouts move the estimate while the joint runs faster than ADAPT_SPEED:
ADAPT_SPEED = 3.0  # °/s
ADAPT_TRAVEL = 3.0  # °, the model's travel below which the ratio is trusted only in proportion
FORGET_TRAVEL = 90.0  # °, past this the evidence is halved (the ratio follows the recent travel)
RATIO_MIN, RATIO_MAX = 0.6, 1.6  # the ratio's bounds...
RATIO_ERRORS = 2  # ...and at most this many times the error the model states (MOT) from 1
RATIO_MIN_PERCENT, RATIO_MAX_PERCENT = int(round(RATIO_MIN * 100)), int(round(RATIO_MAX * 100))

#: The error a motor model states (the last number of its ``MOT`` frame): how far, as a fraction of
#: its speed, the model's speeds may be off its motor's. The relay's limit checks allow its reckoning
#: that much and no more (relay_config.h, "the limit band"): an honest move, whose model is within
#: what it states, never meets a limit it does not reach; a lying readout (one that sticks, drifts,
#: under-reads or re-zeroed) hides from them at most the start reading's cell and the stated error
#: over the joint's travel (once readings agreed with the model, what one honest reading may be off
#: and the stated error over the travel since). The nominal model claims the paper's own servo:
#: Table 1's motors, the model's gains within the 2 % spread of ``ml.servo_set`` (with it, no lying
#: readout carries a joint more than 3° past its limit over a 100° move).
NOMINAL_ERROR = 0.02
#: A self-calibrated model claims what self-calibration leaves on the perturbed ensemble (every servo
#: parameter within ±25 %): on 300 joint calibrations on the simulator the worst gain came out 23 %
#: off, and through the relay in simavr a forward gain came out 30 % off (1.51 for 1.165, 1 of 24
#: calibrations of perturbed set 3), when 20 % was claimed and honest moves near a limit ended
#: FAULT FOLLOW or FAULT LIMIT. A lie slower than that cannot be told from an honest move of such a
#: model, and may carry a joint that much of its travel past a limit before the relay sees it.
CALIBRATED_ERROR = 0.30

TRACK_CONSTANTS = {
    "PERIOD_MS": PERIOD_MS, "KP_MILLI": int(KP * 1000), "LEAD_MS": LEAD_MS, "LEAD_COAST_MS": LEAD_COAST_MS, "COAST_PWM": COAST_PWM,
    "CUT_BAND_MDEG": int(round(CUT_BAND * 1000)), "CUT_SPEED_PERCENT": int(CUT_SPEED * 100),
    "TOPUP_BAND_MDEG": int(round(TOPUP_BAND * 1000)), "MAX_TOPUPS": MAX_TOPUPS,
    "LAG_BAND_MDEG": int(LAG_BAND * 1000), "LAG_SPAN_MDEG": int(LAG_SPAN * 1000),
    "SPEED_DOUBT_PERCENT": int(SPEED_DOUBT * 100), "DRIFT_MDPS": int(DRIFT * 1000),
    "READ_NOISE_MDEG": int(round(READ_NOISE * 1000)),
    "REST_SPEED_MDPS": int(REST_SPEED * 1000), "MAX_PULSE_MS": MAX_PULSE_MS, "PULSE_STEP_MS": PULSE_STEP_MS,
    "LANDING_STEPS": LANDING_STEPS, "TIMEOUT_FACTOR": TIMEOUT_FACTOR, "TIMEOUT_MS": TIMEOUT_MS,
    "ARRIVE_MDEG": int(round(ARRIVE * 1000)), "ADAPT_SPEED_MDPS": int(round(ADAPT_SPEED * 1000)),
    "ADAPT_TRAVEL_MDEG": int(round(ADAPT_TRAVEL * 1000)), "FORGET_TRAVEL_MDEG": int(round(FORGET_TRAVEL * 1000)),
    "RATIO_MIN_PERCENT": RATIO_MIN_PERCENT, "RATIO_MAX_PERCENT": RATIO_MAX_PERCENT,
    "RATIO_ERRORS": RATIO_ERRORS,
}


# ---- the motor model --------------------------------------------------------------------------
@dataclass(frozen=True)
class MotorModel:
    """What the controller believes about one joint's motor, in the units the relay takes (the
    ``MOT`` frame): ``pwm_min`` (PWM), ``v_min`` (°/s at pwm_min), ``gain_forward`` and
    ``gain_reverse`` (relative to the calibration line), ``tau_driver``, ``tau_rotor`` and
    ``tau_coast`` (s), ``coast_decel`` (°/s²); ``slope`` and ``intercept`` are the calibration
    line (eq 17); ``error`` is how far (a fraction of its speed) the model states its speeds may be
    off, which the relay's limit checks allow its reckoning (:data:`NOMINAL_ERROR`,
    :data:`CALIBRATED_ERROR`). Values are rounded to the wire's resolution, so the mirror and the
    firmware compute with the same numbers.

    >>> m = MotorModel.nominal()
    >>> m
    MotorModel(pwm_min 8, v_min 27.59 °/s, gains 1/1, lags 8/25/50 ms, coast 400 °/s², error 2 %)
    >>> round(m.steady(8), 2), round(m.steady(-20), 2), m.steady(5)
    (27.59, -79.14, 0.0)
    """

    # the defaults are the simulator's nominal Smart Servo (morolab.sim.servo), not copies of it
    pwm_min: int = NOMINAL.pwm_min
    v_min: float = NOMINAL.v_min
    gain_forward: float = NOMINAL.gain
    gain_reverse: float = NOMINAL.gain * NOMINAL.reverse_gain
    tau_driver: float = NOMINAL.tau_driver
    tau_rotor: float = NOMINAL.tau_rotor
    tau_coast: float = NOMINAL.tau_coast
    coast_decel: float = NOMINAL.coast_decel
    slope: float = PAPER.forward.slope
    intercept: float = PAPER.forward.intercept
    error: float = NOMINAL_ERROR

    def __post_init__(self) -> None:
        checks = {"pwm_min": (1, 40), "v_min": (1.0, 200.0), "gain_forward": (0.2, 5.0), "gain_reverse": (0.2, 5.0),
                  "tau_driver": (0.0005, 0.5), "tau_rotor": (0.0005, 0.5), "tau_coast": (0.0005, 0.5),
                  "coast_decel": (10.0, 20000.0), "error": (0.005, 0.5)}
        for name, (low, high) in checks.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not low <= value <= high:
                raise InvalidInputError(f"MotorModel.{name} must lie within {low:g}..{high:g}, got {value!r}.")
        quantised = {"pwm_min": int(round(self.pwm_min)), "v_min": round(self.v_min, 2),
                     "gain_forward": round(self.gain_forward, 3), "gain_reverse": round(self.gain_reverse, 3),
                     "tau_driver": round(self.tau_driver, 4), "tau_rotor": round(self.tau_rotor, 4),
                     "tau_coast": round(self.tau_coast, 4), "coast_decel": float(round(self.coast_decel)),
                     "error": max(0.01, round(self.error, 2))}
        for name, value in quantised.items():
            object.__setattr__(self, name, value)

    @classmethod
    def nominal(cls, servo=PAPER) -> "MotorModel":
        """The nominal motor of ``servo``'s calibration (no self-calibration)."""
        return cls(pwm_min=int(servo.pwm_min), v_min=float(servo.v_min), slope=servo.forward.slope,
                   intercept=servo.forward.intercept)

    @classmethod
    def from_belief(cls, belief) -> list["MotorModel"]:
        """One model per joint: a :class:`MotorBelief`'s most likely dead band and mean parameters,
        stating :data:`CALIBRATED_ERROR`."""
        db = belief.pwm_min()
        p = {k: belief.parameter(k) for k in ("v_min", "gain_forward", "gain_reverse", "tau_driver", "tau_rotor",
                                              "tau_coast", "coast_decel")}
        return [cls(pwm_min=int(db[j]), v_min=float(p["v_min"][j]), gain_forward=float(p["gain_forward"][j]),
                    gain_reverse=float(p["gain_reverse"][j]), tau_driver=float(p["tau_driver"][j]),
                    tau_rotor=float(p["tau_rotor"][j]), tau_coast=float(p["tau_coast"][j]),
                    coast_decel=float(p["coast_decel"][j]), slope=belief.slope, intercept=belief.intercept,
                    error=CALIBRATED_ERROR)
                for j in range(len(db))]

    def frame(self, joint: int) -> str:
        """The ``MOT`` command body for joint ``joint`` (1-based)."""
        return (f"MOT {joint} {self.pwm_min} {round(self.v_min * 100)} {round(self.gain_forward * 1000)} "
                f"{round(self.gain_reverse * 1000)} {round(self.tau_driver * 10000)} {round(self.tau_rotor * 10000)} "
                f"{round(self.tau_coast * 10000)} {round(self.coast_decel)} {round(self.error * 100)}")

    def steady(self, pwm: int) -> float:
        """The steady speed (°/s, signed) this motor is believed to reach at ``pwm``."""
        mag = abs(int(pwm))
        if mag < self.pwm_min:
            return 0.0
        shortfall = self.slope * self.pwm_min + self.intercept - self.v_min
        above = mag - self.pwm_min
        knee = math.exp(-above / KNEE) if above < KNEE_LEVELS else 0.0
        speed = self.slope * mag + self.intercept - shortfall * knee
        speed = min(speed * (self.gain_reverse if pwm < 0 else self.gain_forward), V_MAX)
        return -speed if pwm < 0 else speed

    def level(self, speed: float) -> tuple[int, float]:
        """The highest PWM magnitude whose believed speed is at most ``speed`` (°/s, >= the floor)
        in the direction of its sign, and the fraction of the way to the next level up."""
        negative = speed < 0
        s = min(abs(speed), 2 * V_MAX)  # any speed a plan asks for fits the firmware's arithmetic
        gain = self.gain_reverse if negative else self.gain_forward
        k = int((s / gain - self.intercept) / self.slope)  # the line's level: at or above the curve's
        k = min(max(k, self.pwm_min), 254)
        sign = -1 if negative else 1
        low = abs(self.steady(sign * k))
        while k > self.pwm_min and low > s:
            k -= 1
            low = abs(self.steady(sign * k))
        high = abs(self.steady(sign * (k + 1)))
        while k < 254 and high <= s:
            k += 1
            low, high = high, abs(self.steady(sign * (k + 1)))
        frac = 0.0 if high <= low else min(1.0, max(0.0, (s - low) / (high - low)))
        return k, frac

    def __repr__(self) -> str:
        return (f"MotorModel(pwm_min {self.pwm_min}, v_min {self.v_min:g} °/s, gains {self.gain_forward:g}/"
                f"{self.gain_reverse:g}, lags {self.tau_driver * 1000:g}/{self.tau_rotor * 1000:g}/"
                f"{self.tau_coast * 1000:g} ms, coast {self.coast_decel:g} °/s², error {self.error * 100:g} %)")


def rest(model: MotorModel, v: float, d: float) -> float:
    """How far (°, signed) a joint moving at ``v`` °/s with driver state ``d`` °/s runs on once
    its PWM drops into the dead band: the driver decays (``d * tau_driver``) while the rotor coasts,
    at ``coast_decel`` down to ``coast_decel * tau_coast`` and exponentially below it.

    >>> round(rest(MotorModel.nominal(), 27.59, 27.59), 3)
    1.672
    """
    s = abs(v)
    knee = model.coast_decel * model.tau_coast
    coast = s * model.tau_coast if s <= knee else (s * s - knee * knee) / (2.0 * model.coast_decel) + knee * model.tau_coast
    return d * model.tau_driver + (coast if v >= 0 else -coast)


# ---- one joint's estimator and controller ----------------------------------------------------
#: The estimator counts in whole units, as the firmware does (an AVR has no floating-point unit):
#: angles in 1e-6 °, speeds in 0.001 °/s (so one millisecond at speed v moves v angle units),
#: the lags' gains in 1/2048, products rounded.
ANGLE_UNIT = 1_000_000  # per degree
SPEED_UNIT = 1000  # per °/s
GAIN_BITS = 11
GAIN_ONE = 1 << GAIN_BITS
A_STEP = int(A_MAX)  # speed units per ms: 3000 °/s² for 1 ms is 3 °/s
STOP_STEP = int(STOP_DECEL)
CELL_UNITS = int(round(CELL * ANGLE_UNIT))
READ_UNITS = CELL_UNITS + int(round(READ_NOISE * ANGLE_UNIT))  # half a reading's cell, widened by its noise
DOUBT_Q16 = int(SPEED_DOUBT * 65536)
DRIFT_UNITS = int(round(DRIFT * ANGLE_UNIT / 1000))  # 0.3 °/s for 1 ms: 300 angle units
ADAPT_SPEED_UNITS = int(round(ADAPT_SPEED * SPEED_UNIT))
ADAPT_UNITS = int(round(ADAPT_TRAVEL * ANGLE_UNIT))
FORGET_UNITS = int(round(FORGET_TRAVEL * ANGLE_UNIT))


def lag_gain(tau: float) -> int:
    """1 - exp(-1 ms / tau) in 1/2048: how far a first-order lag moves toward its input in 1 ms."""
    return int(math.floor(GAIN_ONE * (1.0 - math.exp(-0.001 / tau)) + 0.5))


def _gain(x: int, k: int) -> int:
    """``x * k / 2048``, rounded (half up), in whole units."""
    return (x * k + (GAIN_ONE >> 1)) >> GAIN_BITS


def units(value: float, per: int) -> int:
    """``value`` in whole units (``per`` units per 1), rounded half up as the firmware does."""
    return int(math.floor(value * per + 0.5))


class TrackJoint:
    """One joint of the on-board controller: the model stepped every millisecond, the interval
    the readout cuts, and the tracking state (``track``, ``settle``, ``pulse``, ``done``,
    ``idle``). Mirrors ``struct TrackJoint`` and the track_joint_* functions of the firmware's
    track_core.cpp, in the same whole units (:data:`ANGLE_UNIT`, :data:`SPEED_UNIT`)."""

    def __init__(self, model: MotorModel, readout: int, goal: float, active: bool, mono_ms: int):
        self.m = model
        self.kd, self.kr, self.kc = lag_gain(model.tau_driver), lag_gain(model.tau_rotor), lag_gain(model.tau_coast)
        self.coast_step = int(model.coast_decel)  # speed units per ms
        self.xu = int(readout) * ANGLE_UNIT
        self.lo, self.hi = self.xu - READ_UNITS, self.xu + READ_UNITS
        self.suspect = 0  # the last reading missed the interval above (+1) or below (-1)
        self.outliers = 0  # readings set aside (one that missed, and the next did not)
        self.vu = self.du = self.uu = 0
        self.pwm = 0  # in force at the motor (as far as the model knows)
        self.goal, self.mono_ms = float(goal), int(mono_ms)
        self.state = "track" if active else "idle"
        self.acc = 0.0
        self.topups = 0
        self.until = 0  # ms: the end of a top-up pulse
        self.pwm_out = 0  # the PWM this joint was last told
        self.changes: list[tuple[int, int]] = []  # (ms, pwm) that reached the servo, not yet in the model
        # per direction (0 forward, 1 reverse): the model's travel, and how far the readouts moved
        # the estimate on past it (angle units, positive where the motor ran further than its model)
        self.travel = [0, 0]
        self.gap = [0, 0]
        # the ratio's bounds: the stated error's reach (the wire's whole percent), as track_model_set
        reach = RATIO_ERRORS * (round(model.error * 100) / 100)
        self.ratio_low = max(1 - reach, RATIO_MIN_PERCENT / 100)
        self.ratio_high = min(1 + reach, RATIO_MAX_PERCENT / 100)

    def __copy__(self) -> "TrackJoint":
        """A copy to predict with (as the firmware copies the struct): its evidence lists its own."""
        twin = object.__new__(TrackJoint)
        twin.__dict__.update(self.__dict__)
        twin.travel, twin.gap = list(self.travel), list(self.gap)
        return twin

    @property
    def x(self) -> float:
        """The estimated angle, °."""
        return self.xu / ANGLE_UNIT

    @property
    def v(self) -> float:
        """The modelled speed, °/s."""
        return self.vu / SPEED_UNIT

    @property
    def d(self) -> float:
        """The modelled driver state, °/s."""
        return self.du / SPEED_UNIT

    def apply(self, pwm: int) -> None:
        """The motor got ``pwm`` now."""
        self.pwm = int(pwm)
        self.uu = units(self.m.steady(self.pwm), SPEED_UNIT)

    def step(self) -> None:
        """One millisecond of the model, the interval widened by its doubt."""
        v, d = self.vu, self.du
        if self.pwm == 0:  # PWM 0 brakes
            d = 0
            nv = v - min(v, STOP_STEP) if v >= 0 else v + min(-v, STOP_STEP)
        else:
            d += _gain(self.uu - d, self.kd)
            coasting = ((d >= 0 and v >= 0) or (d <= 0 and v <= 0)) and abs(d) < abs(v)  # as coasting()
            lim = self.coast_step if coasting else A_STEP
            dv = _gain(d - v, self.kc if coasting else self.kr)
            nv = v + min(max(dv, -lim), lim)
        move = (v + nv) >> 1
        doubt = ((abs(nv) * DOUBT_Q16) >> 16) + DRIFT_UNITS
        self.xu += move
        self.lo += move - doubt
        self.hi += move + doubt
        self.vu, self.du = nv, d
        if move:
            k = int(move < 0)
            self.travel[k] += abs(move)
            if self.travel[k] > FORGET_UNITS:  # halved (toward zero, as C's division)
                self.travel[k] //= 2
                self.gap[k] = int(self.gap[k] / 2)

    def scale(self, r: float) -> None:
        """Run ``r`` times the model's speed, drive and steady speed (the ratio the readouts found):
        for a copy to predict with."""
        self.vu, self.du, self.uu = (int(math.floor(x * r + 0.5)) for x in (self.vu, self.du, self.uu))

    def ratio(self, sign: int) -> float:
        """How fast the motor runs against its model in direction ``sign`` (1 or -1), from the
        readouts so far: 1 + gap / travel, trusted in proportion below ADAPT_TRAVEL of travel,
        within RATIO_ERRORS times the error the model states (a model is corrected by at most twice
        what it claims) and RATIO_MIN..RATIO_MAX."""
        k = int(sign < 0)
        r = 1.0 + self.gap[k] / max(self.travel[k], ADAPT_UNITS)
        return min(max(r, self.ratio_low), self.ratio_high)

    def coasting(self) -> bool:
        """The model slows on a lower drive (the driver state below the speed, same sign)."""
        d, v = self.du, self.vu
        return ((d >= 0 and v >= 0) or (d <= 0 and v <= 0)) and abs(d) < abs(v)

    def landing(self) -> float:
        """Where the joint comes to rest (°) if its PWM drops into the dead band now: the model
        is stepped while the drive still outruns the rotor or the coast is limited by its
        deceleration (at most LANDING_STEPS ms), then :func:`rest` closes the last part."""
        j = copy.copy(self)
        j.apply(COAST_PWM)
        knee = self.m.coast_decel * self.m.tau_coast * SPEED_UNIT
        for _ in range(LANDING_STEPS):
            if j.coasting() and abs(j.vu) <= knee:
                break
            j.step()
        return j.x + rest(self.m, j.v, j.d)

    def observe(self, readout: int, age_ms: int = 0) -> None:
        """Cut the interval with the readout's cell, widened by the noise a reading is expected
        to have (``READ_NOISE``) and moved on by the travel since the angle was read, ``age_ms``
        ago. A reading whose cell misses the interval ahead of a moving model (a motor faster than
        its model) pins the angle to the cell's near edge, within a period's travel; one that
        misses elsewhere is set aside as an outlier (counted in ``outliers``) unless the last one
        missed on the same side too: then it pins the angle within two periods' travel."""
        shift = self.vu * int(age_ms)
        low = int(readout) * ANGLE_UNIT - READ_UNITS + shift
        high = int(readout) * ANGLE_UNIT + READ_UNITS + shift
        lo, hi = max(self.lo, low), min(self.hi, high)
        if lo > hi:
            side = 1 if self.hi < low else -1
            # ahead of a moving model is where a motor faster than its model shows: believed at
            # once; elsewhere a reading is an outlier unless the next one misses on that side too
            ahead = abs(self.vu) > ADAPT_SPEED_UNITS and (1 if self.vu > 0 else -1) == side
            confirmed = self.suspect == side
            if not ahead and not confirmed:
                self.suspect = side
                self.outliers = min(self.outliers + 1, 0xFFFF)
                return
            if confirmed:
                self.outliers = max(self.outliers - 1, 0)  # it was not one
            reach = abs(self.vu) * (2 if confirmed else 1) * PERIOD_MS + ANGLE_UNIT // 20
            if self.hi < low:
                lo, hi = low, min(high, low + reach)
            else:
                lo, hi = max(low, high - reach), high
        self.suspect = 0
        before = self.xu
        self.lo, self.hi = lo, hi
        self.xu = lo + ((hi - lo) >> 1)  # as the firmware, whose (lo + hi) could overflow 32 bits
        if abs(self.vu) > ADAPT_SPEED_UNITS:  # the readout's say on the model's speed
            k = int(self.vu < 0)
            moved = self.xu - before if k == 0 else before - self.xu
            self.gap[k] = min(max(self.gap[k] + moved, -self.travel[k]), self.travel[k])


@dataclass(frozen=True)
class BoardProgram:
    """What the host sends for one on-board move: a model per joint, the segments (duration in ms,
    and per joint the coefficients of the polynomial in the segment's normalised time
    ``tau = t / T``, in millidegrees), and per joint the time from which the plan only heads for
    its goal (ms). Build one with :meth:`OnBoardLoop.program` or :meth:`OnBoardLoop.line_program`.

    >>> import morolab as ml
    >>> program = ml.OnBoardLoop().program(ml.ptp([0, 0, 0], [20, -10, 5]), [MotorModel.nominal()] * 3)
    >>> program
    BoardProgram(3 joints, 1 segments, 0.586 s)
    >>> program.frames()[3:6]
    ['GOAL 20000 -10000 5000', 'CO 1 0 0 4531 46408 -30939', 'CO 2 0 0 -4531 -16408 10939']
    >>> program.frames()[-1], program.run_frame()
    ('SEG 0 586 1', 'RUN 0 0 0')
    >>> [round(float(x), 3) for x in program.at(sum(program.durations_ms))[0]]
    [20.0, -10.0, 5.0]
    """

    models: tuple[MotorModel, ...]
    durations_ms: tuple[int, ...]
    coefficients: np.ndarray  # (segments, joints, 6), millidegrees, whole numbers
    mono_ms: tuple[int, ...]

    @property
    def joints(self) -> int:
        return len(self.models)

    @property
    def duration(self) -> float:
        """The plan's duration, s."""
        return sum(self.durations_ms) / 1000.0

    @property
    def goal(self) -> np.ndarray:
        """Each joint's angle at the end of the last segment (°)."""
        return self.coefficients[-1].sum(axis=1) / 1000.0

    @property
    def active(self) -> np.ndarray:
        """Which joints the plan moves (their polynomials' terms beyond the constant add up to
        more than 0.05°); the others coast throughout."""
        return np.abs(self.coefficients[:, :, 1:]).sum(axis=(0, 2)) / 1000.0 > 0.05

    def frames(self) -> list[str]:
        """Every command body that uploads this program (MOT per joint, GOAL, then CO and SEG per
        segment, the last SEG marked so); RUN (:meth:`run_frame`) follows."""
        out = [m.frame(j + 1) for j, m in enumerate(self.models)]
        out.append("GOAL " + " ".join(str(int(x)) for x in self.coefficients[-1].sum(axis=1)))
        last = len(self.durations_ms) - 1
        for seq, (ms, c) in enumerate(zip(self.durations_ms, self.coefficients)):
            for j in range(self.joints):
                top = 6 if c[j, 4:].any() else 4
                out.append("CO {} 0 {}".format(j + 1, " ".join(str(int(x)) for x in c[j, :4])))
                if top == 6:
                    out.append("CO {} 4 {}".format(j + 1, " ".join(str(int(x)) for x in c[j, 4:])))
            out.append(f"SEG {seq % 65536} {ms} {int(seq == last)}")
        return out

    def run_frame(self) -> str:
        """The ``RUN`` command body: each joint's time from which its plan only heads for its goal
        (ms), or -1 for a joint the plan does not move."""
        return "RUN " + " ".join(str(int(m)) if a else "-1" for m, a in zip(self.mono_ms, self.active))

    def at(self, t_ms: float) -> tuple[np.ndarray, np.ndarray]:
        """The plan's angles (°) and velocities (°/s) at ``t_ms`` ms, as the firmware evaluates them."""
        return reference(self.durations_ms, self.coefficients, t_ms)

    def __repr__(self) -> str:
        return f"BoardProgram({self.joints} joints, {len(self.durations_ms)} segments, {self.duration:.3g} s)"

    def plot(self, axes=None):
        """Each joint's planned angle and velocity as the relay evaluates them, with the segments'
        ends marked; returns a :class:`~morolab.viz.Plot`."""
        from ..viz import plot_board_program

        return plot_board_program(self, axes=axes)


def reference(durations_ms, coefficients, t_ms: float) -> tuple[np.ndarray, np.ndarray]:
    """Angles (°) and velocities (°/s) of the segment polynomials at ``t_ms`` (clamped to the
    plan), by Horner's rule for the polynomial and its derivative at once on the normalised
    coefficients, as the firmware does."""
    t = max(0.0, float(t_ms))
    i = 0
    while i < len(durations_ms) - 1 and t >= durations_ms[i]:
        t -= durations_ms[i]
        i += 1
    T = float(durations_ms[i])
    tau = min(t / T, 1.0)
    c = coefficients[i] / 1000.0
    nonzero = np.flatnonzero(c[:, 1:].any(axis=0))
    top = int(nonzero.max()) + 1 if nonzero.size else 0
    q = c[:, top].copy()
    v = np.zeros(c.shape[0])
    for k in range(top - 1, -1, -1):
        v = v * tau + q
        q = q * tau + c[:, k]
    return q, v * 1000.0 / T


def normalised(coefficients, t1: float) -> np.ndarray:
    """A segment's coefficients c0..cn (ascending powers of seconds) as whole millidegrees of the
    polynomial in tau = t / t1, padded to six: what a ``CO`` frame carries."""
    c = as_float_array(coefficients, "coefficients")
    scaled = c * (float(t1) ** np.arange(c.shape[-1]))
    out = np.zeros(c.shape[:-1] + (6,))
    out[..., : c.shape[-1]] = np.rint(scaled * 1000.0)
    return out


#: How long after a decision its PWMs act (the firmware's writes go out 0-4.5 ms after it decides;
#: the mirror sends them 3 ms after the readout).
COMMAND_DELAY_MS = 3


class TrackCore:
    """The whole on-board tracker for one move: every joint's :class:`TrackJoint`, the plan's
    clock and the decisions of each tick. Mirrors the firmware's track_core.cpp function for
    function: :meth:`change` (a PWM reached a servo at a time), :meth:`advance` (step the models
    to a time), :meth:`observe` (a readout), :meth:`decide` (one tick)."""

    def __init__(self, program: BoardProgram, readout):
        self.program = program
        self.total = sum(program.durations_ms)
        goal, active = program.goal, program.active  # a joint the polynomials do not move is idle
        self.joints = [TrackJoint(m, int(readout[j]), goal[j], bool(active[j]), program.mono_ms[j] if active[j] else 0)
                       for j, m in enumerate(program.models)]
        self.model_ms = 0
        self.t_ref = 0.0  # ms of the plan
        self.rate = 1.0

    def change(self, joint: int, pwm: int, at_ms: int) -> None:
        """Servo ``joint`` got ``pwm`` at ``at_ms`` (ms since the start)."""
        self.joints[joint].changes.append((int(at_ms), int(pwm)))

    def advance(self, to_ms: int) -> list[tuple[int, int, int]]:
        """Step every joint's model to ``to_ms``, applying each PWM change at its millisecond;
        the changes applied, as (joint, ms, pwm)."""
        applied = []
        for t in range(self.model_ms, int(to_ms)):
            for j, tj in enumerate(self.joints):
                while tj.changes and tj.changes[0][0] <= t:
                    ms, pwm = tj.changes.pop(0)
                    tj.apply(pwm)
                    applied.append((j, t, pwm))
                tj.step()
        self.model_ms = max(self.model_ms, int(to_ms))
        return applied

    def observe(self, joint: int, readout: int, age_ms: int = 0) -> None:
        """Joint ``joint``'s readout, read ``age_ms`` ago."""
        self.joints[joint].observe(int(readout), age_ms)

    def finished(self) -> bool:
        return self.t_ref >= self.total and all(tj.state in ("done", "idle") for tj in self.joints)

    def short_of_goal(self) -> list[str]:
        """Once :meth:`finished`: what the relay reports as FAULT SHORT (a joint's estimate further
        than ARRIVE from its goal), as a note; none when every joint arrived."""
        errors = [(abs(tj.goal - tj.x), j, tj.goal - tj.x) for j, tj in enumerate(self.joints) if tj.state != "idle"]
        size, j, error = max(errors, default=(0.0, 0, 0.0))
        return [f"came to rest off its goal: joint {j + 1} {error:+.2f}° from it"] if size > ARRIVE else []

    def decide(self, now: int) -> tuple[list[int], dict[int, tuple[int, int]]]:
        """One tick at ``now`` ms: the PWM per joint for the window from now + COMMAND_DELAY_MS,
        and the timed writes {joint: (ms after the window starts, PWM)}; then the plan's clock
        moves on by one period at its rate."""
        P = PERIOD_MS
        ahead_ms = COMMAND_DELAY_MS + P / 2  # the middle of the command window
        mid = self.t_ref + ahead_ms * self.rate  # at the last tick's rate
        q_mid, v_mid = self.program.at(mid)
        v_fast = self.program.at(mid + LEAD_MS * self.rate)[1]
        v_slow = self.program.at(mid + LEAD_COAST_MS * self.rate)[1]
        v_lead = np.where(np.abs(v_slow) < np.abs(v_fast), v_slow, v_fast)  # slowing down: the coasting lag
        lag = 0.0
        for tj, qr, vr in zip(self.joints, q_mid, v_mid):
            if tj.state == "track" and vr != 0:
                lag = max(lag, math.copysign(1.0, vr) * (qr - (tj.x + tj.v * ahead_ms / 1000.0)))
        self.rate = min(1.0, max(0.1, 1.0 - (lag - LAG_BAND) / LAG_SPAN))
        out, timed = [], {}
        for j, tj in enumerate(self.joints):
            ahead = copy.copy(tj)  # where the joint will be when the command acts
            ahead.xu += tj.vu * COMMAND_DELAY_MS
            pwm, write = self._joint(tj, ahead, q_mid[j], v_lead[j], now)
            tj.pwm_out = pwm
            out.append(pwm)
            if write is not None:
                timed[j] = write
        self.t_ref = min(float(self.total), self.t_ref + P * self.rate)
        return out, timed

    def _joint(self, tj: TrackJoint, ahead: TrackJoint, q_r: float, v_r: float, now: int):
        direction = 1.0 if tj.goal - tj.x >= 0 else -1.0
        over = self.t_ref >= self.total
        if (tj.state == "track" and over and self.t_ref >= tj.mono_ms and abs(tj.v) <= REST_SPEED
                and abs(tj.d) <= REST_SPEED):
            # the plan is over (past the joint's last reversal too, where the cut may act) and the
            # joint at rest by its model: the bounded top-ups finish it
            # (left tracking, a noisy readout could keep it hunting about its goal until FAULT LATE)
            tj.state = "settle"
        if tj.state == "track":
            wanted = v_r * self.rate + KP * (q_r - (ahead.x + ahead.v * PERIOD_MS / 2000.0))
            sign = 1 if (wanted > 0 or (wanted == 0 and direction > 0)) else -1
            pwm = _level(tj, wanted / tj.ratio(sign), direction)
            cut = _cut(tj, ahead, pwm, self.t_ref, direction)
            return cut if cut is not None else (pwm, None)
        if tj.state == "pulse":
            if now + COMMAND_DELAY_MS < tj.until:
                return tj.pwm_out, None  # the pulse runs on into this window; its end is a timed write
            tj.state = "settle"
        if tj.state == "settle" and over:
            return _top_up(tj, ahead, now)
        return COAST_PWM, None


def _level(tj: TrackJoint, speed: float, direction: float) -> int:
    """The PWM for ``speed`` (°/s) by a sigma-delta between the neighbouring levels."""
    m = tj.m
    sign = 1 if (speed > 0 or (speed == 0 and direction > 0)) else -1
    floor = abs(m.steady(sign * m.pwm_min))
    s = abs(speed)
    if s < floor:
        low, high, frac = COAST_PWM, m.pwm_min, s / floor
    else:
        low, frac = m.level(sign * s)
        high = low + 1
    tj.acc += frac
    if tj.acc >= 0.5:
        tj.acc -= 1.0
        return sign * high
    return sign * low


def _cut(tj: TrackJoint, ahead: TrackJoint, pwm: int, t_ref: float, direction: float):
    """Near the goal: (PWM, (ms, coast)) cutting the drive at the millisecond whose predicted
    rest is on the goal, or None to keep tracking."""
    m = tj.m
    if t_ref < tj.mono_ms or abs(tj.goal - tj.x) >= abs(tj.v) * 0.08 + tj.v * tj.v / 500.0 + 0.6:
        return None
    r = tj.ratio(1 if tj.vu >= 0 else -1)  # the coast starts at the speed the readouts found
    now = copy.copy(ahead)
    now.scale(r)
    rest_now = now.landing()
    later = copy.copy(ahead)
    later.apply(pwm)
    later.scale(r)
    for _ in range(PERIOD_MS):
        later.step()
    rest_later = later.landing()
    short_now = direction * (tj.goal - rest_now)
    short_later = direction * (tj.goal - rest_later)
    floor = abs(m.steady(int(direction) * m.pwm_min))
    if abs(tj.v) > CUT_SPEED * floor and short_later > -CUT_BAND:
        return None  # still fast: the plan slows it first
    if short_now <= CUT_BAND:
        tj.state = "settle"
        return COAST_PWM, None
    if short_later <= CUT_BAND:
        tj.state = "settle"
        span = short_now - short_later
        ms = int(round(PERIOD_MS * short_now / span)) if span > 0 else PERIOD_MS
        return pwm, (min(max(ms, 1), PERIOD_MS), COAST_PWM)
    return None


def _top_up(tj: TrackJoint, ahead: TrackJoint, now: int):
    """A joint at rest away from its goal: the floor pulse whose predicted rest is nearest the
    goal, as (PWM now, (ms, coast)); or done."""
    if abs(tj.v) > REST_SPEED or abs(tj.d) > REST_SPEED:
        return COAST_PWM, None
    error = tj.goal - tj.x
    if abs(error) <= TOPUP_BAND or tj.topups >= MAX_TOPUPS:
        tj.state = "done"
        return COAST_PWM, None
    sign = 1 if error > 0 else -1
    pulse = copy.copy(ahead)
    pulse.apply(sign * tj.m.pwm_min)
    pulse.scale(tj.ratio(sign))
    best_ms, best = 0, abs(error)
    for ms in range(1, MAX_PULSE_MS + 1):
        pulse.step()
        if ms % PULSE_STEP_MS:
            continue
        landing = pulse.landing()
        miss = abs(tj.goal - landing)
        if miss < best - 1e-3:
            best_ms, best = ms, miss
        if sign * (tj.goal - landing) < 0:
            break
    if best_ms == 0:
        tj.state = "done"
        return COAST_PWM, None
    tj.topups += 1
    tj.state = "pulse"
    tj.until = now + COMMAND_DELAY_MS + best_ms
    return sign * tj.m.pwm_min, (best_ms, COAST_PWM)
