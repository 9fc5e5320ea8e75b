"""The simulated morobot: Smart Servo dynamics stepped at 1 kHz (or finer), and the robot's FK.

The dynamics are written twice, on purpose: here as a loop over one robot's joints in plain
Python floats, and in :class:`~morolab.sim.stepper.ServoStepper` in numpy for many robots at
once (:func:`~morolab.sim.simulate_many`). numpy costs some 0.4 µs a call whatever an array's
size, and a step takes about 30 calls: for one robot of three joints the loop is 3 to 7 times
faster (benchmarks/bench_sim.py), and every lesson, controller and the servo bus emulator step
one robot. The two perform the same floating-point operations in the same order, and
tests/test_sim_batch.py holds them equal to the last bit on PWM, stop, group A and brake moves.
"""

from __future__ import annotations

import math

import numpy as np

from .._checks import as_float_array, as_positive
from ..backend import Backend
from ..recording import Recording, detect_events
from ..robots import robot as get_robot
from ..errors import InvalidInputError
from ..readout import ReadoutModel
from .servo import ServoDynamics, servo_set
from .stepper import check_dt, lag

__all__ = ["SimBackend"]

_BLOCK = 1000  # readout samples drawn at a time


class SimBackend(Backend):
    """A morobot in software: the default backend, no hardware needed.

    ``robot`` is a Robot or its name (or None for bare servos, then give ``joints``);
    ``servos`` one :class:`ServoDynamics` per joint (default :func:`servo_set` with ``seed``);
    ``dt`` the integration step in s (1 ms: 1 kHz recordings); ``readout_model`` how the angle
    readout relates to the true angle (a :class:`~morolab.ReadoutModel`: noise, age and outliers,
    default the Smart Servo's assumed one; ``ReadoutModel.ideal()`` for the true angle rounded),
    its random draws seeded by ``seed``.

    Whatever PWM a servo got last keeps running until a new one arrives, as on the real bus.

    >>> import morolab as ml
    >>> sim = ml.SimBackend("rrr-scara", seed=1)
    >>> rec = sim.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
    >>> rec
    Recording(schedule on the rrr-scara, 3 joints, 1.15 s at 1000 Hz, 0 stops)
    """

    def __init__(self, robot="rrr-scara", *, servos=None, seed: int | None = 0, dt: float = 0.001, joints: int | None = None,
                 readout_model: ReadoutModel | None = None):
        self.robot = None if robot is None else get_robot(robot)
        if self.robot is None and joints is None:
            raise InvalidInputError("give a robot, or joints=N for bare servos without kinematics.")
        self.joints = self.robot.joints if self.robot is not None else int(joints)
        if joints is not None and self.robot is not None and joints != self.robot.joints:
            raise InvalidInputError(f"the {self.robot.name} has {self.robot.joints} joints, not {joints}.")
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0):
            raise InvalidInputError(f"seed must be a whole number of 0 or more (or None for fresh draws), got {seed!r}.")
        self.servos = tuple(servos) if servos is not None else servo_set(self.joints, seed=seed)
        if len(self.servos) != self.joints or not all(isinstance(s, ServoDynamics) for s in self.servos):
            raise InvalidInputError(f"servos must be {self.joints} ServoDynamics, one per joint.")
        self.dt = check_dt(as_positive(dt, "dt"))
        if readout_model is not None and not isinstance(readout_model, ReadoutModel):
            raise InvalidInputError(f"readout_model must be a ml.ReadoutModel (for example ml.ReadoutModel(sd=0.1)), "
                                    f"got {type(readout_model).__name__}.")
        self.readout_model = readout_model if readout_model is not None else ReadoutModel()
        # the readout's draws come in blocks of samples counted from the backend's making, each block
        # from its own stream: the same seed gives the same readings however a controller waits
        self._readout_seed = None if seed is None else [int(seed), 25]
        self._readout_fresh = np.random.default_rng()  # seed None: a new draw every time
        self._samples = 0  # readout samples drawn since the backend was made
        self._block = (-1, None)
        s = self.servos
        self._kd = lag(self.dt, np.array([x.tau_driver for x in s])).tolist()
        self._km = lag(self.dt, np.array([x.tau_rotor for x in s])).tolist()
        self._kc = lag(self.dt, np.array([x.tau_coast for x in s])).tolist()
        self._amax = [x.a_max * self.dt for x in s]
        self._dmax = [x.coast_decel * self.dt for x in s]
        self._brake = [x.brake_decel * self.dt for x in s]
        self._stop = [x.stop_decel * self.dt for x in s]
        self.reset(np.zeros(self.joints))

    def __repr__(self) -> str:
        what = self.robot.name if self.robot is not None else f"{self.joints} bare servos"
        return f"SimBackend({what}, dt = {self.dt * 1000:g} ms, t = {self._t:.3f} s)"

    # ---- primitives ------------------------------------------------------------------------
    def reset(self, q) -> None:
        q = as_float_array(q, "q", unit="°").reshape(-1)
        if q.size != self.joints:
            raise InvalidInputError(f"reset needs {self.joints} joint angles, got {q.size}.")
        self._t = 0.0
        self._step = 0
        self._pos = [float(x) for x in q]
        self._vel = [0.0] * self.joints
        self._drive = [0.0] * self.joints
        self._pwm = [0] * self.joints
        self._target_speed = [0.0] * self.joints
        self._mode = ["pwm"] * self.joints  # "pwm", "regulate" (group A), "brake", "hold"
        self._goal = [0.0] * self.joints
        self._set_speed = [0.0] * self.joints
        self._log_t = [0.0]
        self._log_pwm = [list(self._pwm)]
        self._log_q = [list(self._pos)]
        self._log_v = [list(self._vel)]
        self._draws = [self._draw(1)]

    def send(self, pwm) -> None:
        p = as_float_array(pwm, "pwm").reshape(-1)
        if p.size != self.joints:
            raise InvalidInputError(f"send needs one PWM per joint ({self.joints}), got {p.size}.")
        if (np.abs(p) > 255).any() or (p != np.round(p)).any():
            raise InvalidInputError(f"PWM values must be whole numbers in -255..255, got {p.tolist()}.")
        for j, value in enumerate(p.astype(int).tolist()):
            self.send_joint(j, value)

    def send_joint(self, j: int, pwm: int) -> None:
        """Command one joint's PWM (0-based joint index), as one bus frame does."""
        self._pwm[j] = int(pwm)
        self._mode[j] = "pwm"
        self._target_speed[j] = float(self.servos[j].steady_speed(int(pwm)))

    def move_to(self, q, speed_rpm: float = 25.0) -> None:
        q = as_float_array(q, "q", unit="°").reshape(-1)
        if q.size != self.joints:
            raise InvalidInputError(f"move_to needs {self.joints} joint angles, got {q.size}.")
        rpm = as_positive(speed_rpm, "speed_rpm", unit="rpm")
        for j in range(self.joints):
            self.move_joint(j, float(q[j]), rpm)

    def move_joint(self, j: int, angle: float, speed_rpm: float) -> None:
        """Group A for one joint: regulate to ``angle`` (°) at ``speed_rpm``, then brake."""
        self._goal[j] = float(angle)
        self._set_speed[j] = min(float(speed_rpm) * 6.0, self.servos[j].v_max)
        self._mode[j] = "regulate"
        self._pwm[j] = 0

    def now(self) -> float:
        return self._t

    def angles(self) -> np.ndarray:
        """Whole degrees, as the servo library reports them (from 4096 counts per revolution),
        with the noise, age and outliers of :attr:`readout_model` (drawn once per sample: the
        recording's ``readout`` holds the same readings)."""
        draws = self._draws[-1][-1]
        step = self._step
        q = [self._log_q[max(0, step - int(age))][j] for j, age in enumerate(draws[:, 1])]
        counts = [s.counts_per_rev for s in self.servos]
        return np.array([int(self.readout_model.reading(q[j], draws[j], counts[j])) for j in range(self.joints)])

    def counts(self) -> np.ndarray:
        """The encoder counts (4096 per revolution) of each joint."""
        return np.array([round(p / 360.0 * s.counts_per_rev) for p, s in zip(self._pos, self.servos)])

    def is_still(self) -> bool:
        """True when every joint is at rest and nothing drives it (PWM 0, or arrived)."""
        return all(m in ("hold", "pwm") and abs(v) < 0.5 and (m == "hold" or self._target_speed[j] == 0.0)
                   for j, (m, v) in enumerate(zip(self._mode, self._vel)))

    def close(self) -> None:
        """Stop every servo (PWM 0). The simulator holds nothing else; it may be used again."""
        for j in range(self.joints):
            self.send_joint(j, 0)

    def wait(self, seconds: float) -> None:
        if seconds < 0 or not math.isfinite(seconds):
            raise InvalidInputError(f"wait needs a time of 0 s or more, got {seconds}.")
        log_t, log_pwm, log_q, log_v = self._log_t, self._log_pwm, self._log_q, self._log_v
        n = int(round(seconds / self.dt))
        for _ in range(n):
            self._advance()
            self._step += 1
            self._t = self._step * self.dt
            log_t.append(self._t)
            log_pwm.append(list(self._pwm))
            log_q.append(list(self._pos))
            log_v.append(list(self._vel))
        if n:
            self._draws.append(self._draw(n))

    def _draw(self, n: int) -> np.ndarray:
        """The readout model's random part for the next ``n`` samples (see ReadoutModel.draw)."""
        rows = []
        while n > 0:
            block, offset = divmod(self._samples, _BLOCK)
            if self._block[0] != block:
                rng = (self._readout_fresh if self._readout_seed is None
                       else np.random.default_rng([*self._readout_seed, block]))
                self._block = (block, self.readout_model.draw(rng, _BLOCK, self.joints, self.dt))
            take = min(n, _BLOCK - offset)
            rows.append(self._block[1][offset:offset + take])
            self._samples += take
            n -= take
        return np.concatenate(rows)

    def _regulate(self, j: int, v: float) -> tuple[str, float]:
        """Group A: joint j's own regulator aims at its goal angle, then brakes on arrival."""
        s = self.servos[j]
        err = self._goal[j] - self._pos[j]
        if abs(err) <= s.arrive_band or (v != 0.0 and err * v < 0.0):
            self._mode[j] = "brake"
            return "brake", 0.0
        speed = min(self._set_speed[j], max(s.v_min, s.regulator_gain * abs(err)))
        return "regulate", (speed if err > 0 else -speed)

    def _advance(self) -> None:
        """One integration step of every joint: driven towards its target speed with the
        driver's and rotor's lags, limited acceleration and slower coasting, or braked.

        The scalar twin of :meth:`ServoStepper.step <morolab.sim.stepper.ServoStepper.step>`
        (see the module's docstring for why there are two): change one, change both."""
        pos, vel, drive, mode = self._pos, self._vel, self._drive, self._mode
        dt = self.dt
        for j in range(self.joints):
            v = vel[j]
            m = mode[j]
            if m == "pwm":
                u = self._target_speed[j]
                if self._pwm[j] == 0:
                    m = "stop"
            elif m == "regulate":
                m, u = self._regulate(j, v)
            if m == "stop" or m == "brake" or m == "hold":
                drive[j] = 0.0
                b = self._stop[j] if m == "stop" else self._brake[j]
                new_v = 0.0 if abs(v) <= b else (v - b if v > 0 else v + b)
                if m != "stop" and new_v == 0.0:
                    mode[j] = "hold"
            else:
                d = drive[j] + (u - drive[j]) * self._kd[j]
                drive[j] = d
                # driving (speeding up, or reversing) vs coasting down on a lower PWM
                coasting = d * v >= 0.0 and abs(d) < abs(v)
                dv = (d - v) * (self._kc[j] if coasting else self._km[j])
                a = self._dmax[j] if coasting else self._amax[j]
                new_v = v + (a if dv > a else -a if dv < -a else dv)
            pos[j] += 0.5 * (v + new_v) * dt
            vel[j] = new_v

    def recording(self, **extra) -> Recording:
        t = np.array(self._log_t)
        q = np.array(self._log_q)
        v = np.array(self._log_v)
        pwm = np.array(self._log_pwm, dtype=int)
        counts = np.array([s.counts_per_rev for s in self.servos], dtype=float)
        draws = np.concatenate(self._draws)
        source = np.maximum(np.arange(len(t))[:, None] - draws[..., 1].astype(int), 0)
        readout = self.readout_model.reading(np.take_along_axis(q, source, axis=0), draws, counts)
        with np.errstate(invalid="ignore"):  # a linkage driven apart gives NaN, not an error
            tcp = self.robot.fk(q, check=False) if self.robot is not None else None
        return Recording(t, pwm, q, readout, v, tcp, detect_events(t, v), robot=self.robot, **extra)
