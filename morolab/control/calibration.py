"""Self-calibration: a few seconds of open-loop PWM patterns at start-up, out and back, that teach
the belief each joint's motor (its dead band, gains, lags and coasting) before the first move.

On a backend whose commands act at once (the simulator) the pattern is sent command by command
and learnt from the readout every period; on a remote one (the relay, ``backend.remote``) each
part is played as a schedule by the board's clock and learnt from its stamped telemetry.
"""

from __future__ import annotations

import numpy as np

from ..errors import CalibrationError
from ..trajectory import Schedule
from .belief import ROUGHEN_MOVING, MotorBelief

__all__ = ["prior_belief", "self_calibrate", "probe_dead_bands", "pattern_schedule", "STAIRCASE", "USES", "PROBE"]

#: Out, then back: a staircase through the possible dead bands (which PWM starts the motor),
#: then what the moves use: runs at the floor and coasts, short floor pulses, and a faster run
#: and its coast. (level, seconds) per part; a level None is the coasting PWM, and the levels
#: of USES count from the dead band the staircase taught.
STAIRCASE = ((6, 0.06), (7, 0.06), (8, 0.06), (9, 0.06), (10, 0.08), (None, 0.25))
USES = ((0, 0.12), (None, 0.2)) * 2 + ((0, 0.01), (None, 0.08), (0, 0.02), (None, 0.1)) * 2 + ((8, 0.08), (None, 0.3))
#: The dead-band probe after the learning (probe_dead_bands): seconds at the believed dead band,
#: then seconds to come to rest; and the whole degrees a joint must move to have turned.
PROBE = (0.25, 0.25)
PROBE_COUNTS = 2
#: How widely the parameters are explored while they are learnt (MotorBelief.roughen).
ROUGHEN_LEARNING = 0.03
#: The share of the guesses each dead band keeps through the staircase (MotorBelief.dead_band_floor).
DEAD_BAND_FLOOR = 0.02


def prior_belief(servo, readout, particles: int, seed: int, readout_model=None) -> MotorBelief:
    """A belief from the prior around ``servo``'s calibration (its v_min and eq 17's line), for
    readings of ``readout_model`` (a backend's)."""
    return MotorBelief.start(readout, v_min=servo.v_min, slope=servo.forward.slope, intercept=servo.forward.intercept,
                             particles=particles, seed=seed, readout_model=readout_model)


def self_calibrate(loop, backend, q0) -> MotorBelief:
    """Run every joint of ``backend`` out and back from ``q0`` (°) through the PWM patterns,
    learning its motor on the way; ``loop`` gives the settings (``servo``, ``seed``,
    ``calibration_particles``, ``period``, ``coast_pwm``). About 3 s of motion, the way back,
    and a probe of each joint's dead band (:func:`probe_dead_bands`).

    >>> import morolab as ml
    >>> sim = ml.SimBackend("rrr-scara", servos=ml.servo_set(3, pwm_min=9))
    >>> belief = self_calibrate(ml.ClosedLoop(), sim, [0, 0, 0])
    >>> belief.pwm_min(), round(sim.now(), 1)
    (array([9, 9, 9]), 5.4)
    """
    J = backend.joints
    backend.reset(q0)
    belief = prior_belief(loop.servo, backend.angles(), loop.calibration_particles, loop.seed,
                          getattr(backend, "readout_model", None))
    robot = backend.robot
    if robot is not None:
        middle = robot.limits.mean(axis=1)
        direction = np.where(np.asarray(q0) <= middle, 1.0, -1.0)
    else:
        direction = np.ones(J)
    belief.roughen, belief.rescuing = ROUGHEN_LEARNING, False
    clock = {"start": backend.now(), "tick": 0, "stepped": 0}
    for sign in (1.0, -1.0):
        for part, relative in ((STAIRCASE, False), (USES, True)):
            base = belief.pwm_min() if relative else np.zeros(J, dtype=int)
            # on a readout whose noise or outliers can make a standing joint's reading change (which
            # looks like motion), the staircase keeps every dead band among the guesses
            changes = belief.readout_model.sd > 0 or belief.readout_model.outliers > 0
            belief.dead_band_floor = DEAD_BAND_FLOOR if changes and not relative else 0.0
            pattern = [((direction * sign * (loop.coast_pwm if level is None else base + level)).astype(int), seconds)
                       for level, seconds in part]
            if getattr(backend, "remote", False):
                _learn_from_run(backend, belief, pattern, loop.servo)
            else:
                _learn_live(backend, belief, pattern, clock, loop.period)
    belief.roughen, belief.rescuing, belief.dead_band_floor = ROUGHEN_MOVING, True, 0.0
    backend.send(np.zeros(J, dtype=int))
    probe_dead_bands(backend, belief, direction, loop.servo)
    if hasattr(backend, "move_to"):  # a real robot is brought back; the simulator is reset anyway
        backend.move_to(q0)
        backend.wait(0.8)
    return belief


def probe_dead_bands(backend, belief: MotorBelief, direction, servo) -> None:
    """Hold each joint's believed dead band for PROBE[0] seconds from rest, in ``direction``: a
    joint that did not move PROBE_COUNTS whole degrees has a higher dead band, ruled into the
    belief, and is held again one PWM up. A motor turning at its dead band covers at least
    (PROBE[0] - its lag) x the slowest v_min the prior allows, more than PROBE_COUNTS + 1 degrees,
    so a joint that moved less than PROBE_COUNTS stood still (a noise flicker or an outlier moves
    a reading by one). The learning cannot tell some too-low dead bands from the true one (a
    slower, later start fits the same few readings), and a dead band believed too low is the
    harmful mistake: the moves then send a PWM that does not turn the motor. One believed too high
    harms nothing: every PWM sent turns the motor."""
    top = belief.dead_band_range[1]
    unproven = np.ones(backend.joints, dtype=bool)
    while unproven.any():
        pwm = belief.pwm_min()
        before = _settled_readout(backend)
        _hold(backend, (np.where(unproven, direction, 0) * pwm).astype(int), PROBE[0], servo)
        moved = np.abs(_settled_readout(backend) - before) >= PROBE_COUNTS
        for j in np.flatnonzero(unproven & ~moved):
            if pwm[j] >= top[j]:
                raise CalibrationError(f"joint {j + 1} did not turn at PWM {pwm[j]}, the highest dead band the motor "
                                       "model allows (morolab.control.PRIOR['pwm_min']): free the joint, check its servo "
                                       "and its cable, and calibrate again (a servo that needs more is outside the model).")
            belief.rule_out_dead_bands(j, int(pwm[j]))
        unproven &= ~moved  # (a joint proven stays where it is)


def _hold(backend, pwm, seconds: float, servo) -> None:
    """``pwm`` (per joint) for ``seconds``, then the joints left to come to rest."""
    if getattr(backend, "remote", False):
        backend.run(pattern_schedule([(pwm, seconds)], (servo,) * backend.joints), settle=PROBE[1])
    else:
        backend.send(pwm)
        backend.wait(seconds)
        backend.send(np.zeros(backend.joints, dtype=int))
        backend.wait(PROBE[1])


def _settled_readout(backend, readings: int = 5) -> np.ndarray:
    """Each joint's median of a few readings of a joint at rest (an outlier among them is outvoted)."""
    out = [np.asarray(backend.angles(), dtype=float)]
    for _ in range(readings - 1):
        backend.wait(0.01)
        out.append(np.asarray(backend.angles(), dtype=float))
    return np.median(out, axis=0)


def _learn_live(backend, belief: MotorBelief, pattern, clock: dict, period: float) -> None:
    """Send each (PWM, seconds) of ``pattern`` and learn from the readout every ``period``, on a
    schedule of half periods; the belief is stepped by the milliseconds that really passed."""
    h = period / 2
    for pwm, seconds in pattern:
        backend.send(pwm)
        for _ in range(max(1, int(round(seconds / h)))):
            if clock["tick"] % 2 == 0:
                belief.update(backend.angles())
            clock["tick"] += 1
            backend.wait(max(0.0, clock["start"] + clock["tick"] * h - backend.now()))
            passed = int(round((backend.now() - clock["start"]) * 1000))
            belief.step(pwm, (passed - clock["stepped"]) / 1000)
            clock["stepped"] = passed


def _learn_from_run(backend, belief: MotorBelief, pattern, servo, settle: float = 0.25) -> None:
    """Play ``pattern`` as a schedule (the board times every PWM), then step the belief along
    it and update it with each stamped readout of the recording. Each joint's PWM changes are
    placed where they reach its servo on the recording's time axis (``backend.pwm_delay``): the
    few milliseconds a bus takes are a third of a short pulse, and the belief would otherwise
    learn a motor that starts early and runs fast."""
    sched = pattern_schedule(pattern, (servo,) * backend.joints)
    belief.rest_at(backend.angles())  # after the last part's settle, unseen by the belief: at rest
    rec = backend.run(sched, settle=settle)
    times = rec.t - backend.schedule_start
    end = int(round(max(times.max(initial=0.0), sched.duration) * 1000)) + 1
    pwm_at = _pwm_by_millisecond(sched, np.round(np.asarray(backend.pwm_delay) * 1000).astype(int), end)
    stepped = 0
    for t, readout in zip(times, rec.readout):
        if t < 0:
            continue  # read before the pattern began: the robot stood still
        ms = int(round(t * 1000))
        while stepped < ms:  # runs of one PWM row
            same = np.flatnonzero((pwm_at[stepped:ms] != pwm_at[stepped]).any(axis=1))
            n = int(same[0]) if same.size else ms - stepped
            belief.step(pwm_at[stepped], n / 1000)
            stepped += n
        belief.update(readout)


def pattern_schedule(pattern, servos) -> Schedule:
    """A PWM pattern ((PWM per joint, seconds) per part) as a Schedule the board times, for the
    joints' ``servos``."""
    edges = np.concatenate([[0.0], np.cumsum([seconds for _, seconds in pattern])])
    rows = np.array([pwm for pwm, _ in pattern], dtype=int)
    zeros = np.zeros(rows.shape)
    return Schedule(t=edges[:-1], sample_t=edges[:-1], planned=zeros, velocity=zeros, pwm=rows,
                    raised=zeros.astype(bool), segment=np.zeros(len(rows), dtype=int), duration=float(edges[-1]),
                    slots=len(rows), sampling="calibration pattern", servos=tuple(servos))


def _pwm_by_millisecond(schedule: Schedule, delay_ms, end: int) -> np.ndarray:
    """``[ms, joint]``: the PWM each joint's servo has in each millisecond of a played ``schedule``,
    joint j's changes ``delay_ms[j]`` after their times."""
    table = np.zeros((end, schedule.pwm.shape[1]), dtype=int)
    for t, pwm in schedule.commands():
        for j, d in enumerate(delay_ms):
            table[min(end, max(0, int(round(t * 1000)) + int(d))):, j] = pwm[j]
    return table
