"""What the controller believes about each servo: a cloud of candidate motors (a particle filter)
that is narrowed by the whole-degree angle readout.

The readout says only which 1° cell a joint is in, and not even that for sure: a reading has
noise, an age and now and then an outlier (:class:`~morolab.readout.ReadoutModel`, the backend's
``readout_model``). A joint's true angle and speed, and the motor's own parameters, are not known;
each particle is one guess of all of them. The particles are simulated Smart Servos: a
:class:`~morolab.sim.servo.ServoArray` of shape (joints, particles) stepped by the simulator's own
:class:`~morolab.sim.stepper.ServoStepper` with the PWM that was really sent, so the controller
assumes exactly the model that :mod:`morolab.sim.servo` states (a real servo's may differ). Each
particle keeps its angles of the last few milliseconds, and a reading weighs it by how likely its
angle at the reading's age makes that reading (the readout model's likelihood: a mixture of an
honest reading and an outlier), so the guesses that would hardly have given the cell it reports
lose their weight. After a few cell changes the survivors agree on the angle to about a tenth of
a degree, and on the motor's dead band, gains and lags. A reading the honest part cannot explain
but the outlier part can is counted (:attr:`MotorBelief.outliers`) and changes little.

What is estimated (:data:`PRIOR`): the dead band ``pwm_min``, ``v_min``, the gains forward and
reverse, the driver, rotor and coasting lags and the coasting deceleration. The rest (the
acceleration limit, PWM 0's braking, the knee, the top speed) is the simulator's nominal
:data:`~morolab.sim.servo.NOMINAL`; the calibration line is the planner's (eq 17).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InvalidInputError
from ..readout import ReadoutModel
from ..sim.servo import NOMINAL, PARAMETERS, ServoArray, steady_speed
from ..sim.stepper import ServoStepper

__all__ = ["MotorBelief", "PRIOR"]

#: The nominal motor (the simulator's nominal Smart Servo, :data:`~morolab.sim.servo.NOMINAL`;
#: each value is an assumption about the hardware, see morolab.sim.servo) and how far, as a
#: factor, the controller doubts each: a particle draws every parameter uniformly in
#: nominal x [1 - spread, 1 + spread]. ``gain_reverse`` is the reverse speed's gain (the
#: simulator's gain x reverse_gain), drawn relative to the guess's own forward gain: its nominal
#: x (the forward gain drawn / its nominal) x [1 - spread, 1 + spread]. A motor is a speed and a
#: direction asymmetry; doubting the two apart covers a slow motor that is slower still in reverse
#: (the perturbed ensemble's products reach 0.58 and 1.46, outside 1 +- 0.3, where a belief that
#: could not hold them learnt a wrong dead band instead).
PRIOR = {
    "pwm_min": (NOMINAL.pwm_min, 0.25),
    "v_min": (None, 0.3),  # centred on the calibration's v_min
    "gain_forward": (NOMINAL.gain, 0.3),
    "gain_reverse": (NOMINAL.gain * NOMINAL.reverse_gain, 0.3),
    "tau_driver": (NOMINAL.tau_driver, 0.3),
    "tau_rotor": (NOMINAL.tau_rotor, 0.3),
    "tau_coast": (NOMINAL.tau_coast, 0.3),
    "coast_decel": (NOMINAL.coast_decel, 0.3),
}
#: A reading whose honest probability under the cloud is below this brings new guesses in its cell
#: (MotorBelief._rescue). Before the reading weighs them they carry RESCUE_WEIGHT of the joint's
#: weight where the readout has no outliers (nothing else explains the reading), and where it has,
#: what leaves them RESCUE_AFTER_ONE of it against "it was an outlier" after that one reading: an
#: outlier then moves the estimate by a twentieth of a degree, and each further reading like it
#: multiplies their odds by about 2 / outliers (18 at one reading in ten, 2000 at one in a thousand).
RESCUE_BELOW = 0.01
RESCUE_WEIGHT = 0.02
RESCUE_AFTER_ONE = 0.05
#: roughening of the motor parameters while a move runs (see MotorBelief.roughen). At 0.5 % the
#: cloud of a run collapsed onto one coasting: the readout says nothing inside a cell, so a joint
#: that coasted to rest 0.27° short of where the cloud put it (spread 0.01°) was never corrected,
#: and lines ended more than 1 mm off; at 1.5 % the worst of bench_control's lines on 20 motor
#: sets fell from 1.39 to 0.95 mm on the Smart Servo readout (medians alike).
ROUGHEN_MOVING = 0.015
_DT = 0.001  # s, the belief's integration step
#: The estimated parameters that vary continuously (roughened at each resampling), in draw order.
_PARAMS = ("v_min", "gain_forward", "gain_reverse", "tau_driver", "tau_rotor", "tau_coast", "coast_decel")


def _history(model: ReadoutModel) -> int:
    """How many milliseconds of each particle's angles a belief keeps for readings of ``model``."""
    return max(model.age_steps(_DT)) + 1


class _Cloud:
    """The particles: their motors (a ServoArray, shape (joints, particles)), their weights, a
    ServoStepper over those motors holding each particle's angle, speed and driver state, and each
    particle's angles of the last ``history`` milliseconds (``past``, a ring: ``ago(k)``)."""

    def __init__(self, servos: ServoArray, x, v, d, w, history: int = 1, past=None):
        self.servos = servos
        self.stepper = ServoStepper(servos, _DT)
        self.stepper.pos, self.stepper.vel, self.stepper.drive = (np.array(a, dtype=float) for a in (x, v, d))
        self.w = w
        self.past = np.repeat(self.x[None], history, axis=0) if past is None else np.array(past, dtype=float)
        self.head = 0  # past[head] is the angle now
        self.steps = 0  # ms stepped since the cloud was made
        self.pwm = np.zeros(self.x.shape[0], dtype=int)  # the PWM each joint was last driven with

    def ago(self, steps: int) -> np.ndarray:
        """Every particle's angle ``steps`` ms ago (at most the history's length back)."""
        if steps <= 0:
            return self.x
        H = self.past.shape[0]
        return self.past[(self.head - min(steps, H - 1)) % H]

    def forget(self) -> None:
        """The history becomes the angle now (after the angles were moved by hand)."""
        self.past[:] = self.x[None]

    @property
    def x(self) -> np.ndarray:
        return self.stepper.pos

    @x.setter
    def x(self, value) -> None:
        self.stepper.pos = value

    @property
    def v(self) -> np.ndarray:
        return self.stepper.vel

    @property
    def d(self) -> np.ndarray:
        return self.stepper.drive

    def samples(self, name: str) -> np.ndarray:
        """One of the belief's parameters (:data:`PRIOR`'s names) per joint and particle."""
        s = self.servos
        if name == "gain_forward":
            return s.gain
        if name == "gain_reverse":
            return s.gain * s.reverse_gain
        return getattr(s, name)

    def taken(self, pick: np.ndarray) -> "_Cloud":
        """The particles ``pick[joint]`` (indices per joint) as a cloud of their own."""
        take = lambda a: np.take_along_axis(a, pick, axis=1)  # noqa: E731
        servos = ServoArray.of(**{name: take(getattr(self.servos, name)) for name in PARAMETERS})
        H = self.past.shape[0]
        past = np.take_along_axis(np.roll(self.past, -self.head - 1, axis=0), pick[None], axis=2)  # oldest first
        out = _Cloud(servos, take(self.x), take(self.v), take(self.d), take(self.w), H, past)
        out.head = H - 1
        return out

    def drive(self, pwm, seconds: float) -> None:
        """Step every particle ``seconds`` with each joint's ``pwm`` held."""
        pwm = np.asarray(pwm).astype(int).reshape(-1, 1)
        self.pwm = pwm[:, 0]
        self.stepper.send(slice(None), pwm, target=steady_speed(pwm, self.servos))
        self.run(int(round(seconds / _DT)))

    def coast(self, steps: int) -> None:
        """Step every particle ``steps`` ms on a dead-band PWM (no drive, no brake: coasting)."""
        self.stepper.send(slice(None), np.ones((self.x.shape[0], 1), dtype=int), target=0.0)
        self.run(steps)

    def run(self, steps: int) -> None:
        H = self.past.shape[0]
        self.steps += steps
        for _ in range(steps):
            self.stepper.step()
            if H > 1:
                self.head = (self.head + 1) % H
                self.past[self.head] = self.stepper.pos

    def resample(self, j: int, idx: np.ndarray, rng, roughen: float, walk: float = 0.0, walk_range=(1, 255)) -> None:
        """Joint ``j``'s particles become the particles ``idx``, their parameters roughened
        (a relative spread of ``roughen``, one draw per parameter and particle, in the order of
        _PARAMS; the dead band, a whole PWM, moves one up within
        ``walk_range`` in a share ``walk / 2`` of the particles each way) and their states
        jittered."""
        s, N = self.servos, len(idx)
        for a in (self.x, self.v, self.d, *(getattr(s, name) for name in PARAMETERS)):
            a[j] = a[j, idx]
        factor = {name: np.exp(roughen * rng.standard_normal(N)) for name in _PARAMS}
        if walk:
            u = rng.random(N)
            s.pwm_min[j] = np.clip(s.pwm_min[j] + (u > 1.0 - walk / 2), *walk_range)
        for name in ("v_min", "tau_driver", "tau_rotor", "tau_coast", "coast_decel"):
            getattr(s, name)[j] *= factor[name]
        s.gain[j] *= factor["gain_forward"]
        s.reverse_gain[j] *= factor["gain_reverse"] / factor["gain_forward"]  # the reverse speed's gain x its factor
        self.stepper.retune(j)
        self.past[:, j] = self.past[:, j, idx]
        jitter = 0.004 * rng.standard_normal(N)
        self.x[j] += jitter
        self.past[:, j] += jitter
        self.v[j] += 0.05 * rng.standard_normal(N)
        self.w[j] = 1.0 / N

    def copy(self, j: int, src: np.ndarray, dst: np.ndarray, shift: np.ndarray) -> None:
        """Joint ``j``'s particles ``dst`` become copies of its particles ``src`` (motors, speeds,
        drives), their angles and their history moved by ``shift`` (°). As after :meth:`resample`,
        the next :meth:`drive` sets each copy's target speed for its own motor."""
        for a in (self.v, self.d, *(getattr(self.servos, name) for name in PARAMETERS)):
            a[j, dst] = a[j, src]
        self.stepper.retune(j)
        self.x[j, dst] = self.x[j, src] + shift
        self.past[:, j, dst] = self.past[:, j, src] + shift


class MotorBelief:
    """A particle cloud per joint over (angle, speed, motor parameters).

    ``v_min`` (°/s) is the calibrated speed at the dead band (the planner's Servo.v_min),
    ``slope`` and ``intercept`` its calibration line (eq 17); ``particles`` per joint; ``seed``
    for the draws; ``readout_model`` what a reading says (a :class:`~morolab.ReadoutModel`,
    default the Smart Servo's assumed one). Build it with :meth:`start` at the first readout;
    then :meth:`step` with every PWM sent and :meth:`update` with every readout.

    >>> b = MotorBelief.start([0, 0, 0], v_min=27.59, slope=3.5096, intercept=8.974, particles=100)
    >>> bool(abs(b.angle()).max() < 0.1), b.spread().round(1)     # the start is only known to ±0.5°
    (True, array([0.3, 0.3, 0.3]))
    >>> b.step([20, 0, 0], 0.05)                  # PWM 20 on joint 1 for 50 ms...
    >>> b.update([1, 0, 0])                       # ...and the readout says it reached 1°
    >>> bool(0.5 <= b.angle()[0] <= 1.5), bool(b.spread()[0] < 0.3)
    (True, True)
    """

    #: The parameters a belief estimates, as :meth:`parameter` and :meth:`samples` name them.
    PARAMETERS = ("pwm_min", *_PARAMS)

    def __init__(self, cloud: _Cloud, v_min: float, slope: float, intercept: float, rng,
                 readout_model: ReadoutModel | None = None):
        self.cloud = cloud
        self.calibrated_v_min, self.slope, self.intercept = float(v_min), float(slope), float(intercept)
        self.rng = rng
        self.readout_model = readout_model if readout_model is not None else ReadoutModel()
        self._ages = self.readout_model.age_steps(_DT)
        #: readings per joint taken for outliers (the honest reading could hardly give them)
        self.outliers = np.zeros(cloud.x.shape[0], dtype=int)
        self._last_read = 0  # the cloud's steps at the last reading
        self._puzzled = np.zeros(cloud.x.shape[0], dtype=bool)  # the last reading: one no guess explained
        #: how often new guesses were brought in where a reading said the joint was (_rescue)
        self.rescues = 0
        self.resamples = 0
        #: relative spread (1 sd) added to the motor parameters at each resampling: enough to keep
        #: a learning cloud exploring; smaller while a move runs, because over a few hundred
        #: resamplings it adds up to a random walk of parameters the move does not observe, but
        #: not so small that the cloud collapses onto one motor (see ROUGHEN_MOVING)
        self.roughen = ROUGHEN_MOVING
        #: the fraction of particles whose dead band moves one PWM up at each resampling, while a
        #: move runs and only after a reading no guess explained, sent at the believed floor
        #: (_floor_in_doubt). A dead band believed too low is found out so, when its joint stands
        #: still at the believed floor; one believed too high harms nothing
        #: (the PWMs sent all turn the motor), no reading would stop a walk down from ending at a
        #: PWM that does not turn it, and a walk without cause moves the believed floor a move uses.
        self.dead_band_walk = ROUGHEN_MOVING
        #: the share of the guesses each dead band of the prior keeps at a resampling (0: none):
        #: self-calibration's staircase sets it on a readout whose noise or outliers can make a
        #: standing joint's reading change, so that one such change, which looks like motion,
        #: cannot rule out the true dead band for good (and without evidence, a dead band held at
        #: that share never becomes the one believed)
        self.dead_band_floor = 0.0
        #: the dead bands the walk keeps to, per joint: those the belief started with (its prior's)
        self.dead_band_range = (cloud.servos.pwm_min.min(axis=1), cloud.servos.pwm_min.max(axis=1))
        #: whether a reading no guess explains brings new guesses in its cell (_rescue): yes while a
        #: move runs, when the motor is known and only the angle can be lost; not while a
        #: self-calibration learns the motor, when copies moved into the cell would make guesses of
        #: a wrong motor look right
        self.rescuing = True

    # ---- construction ----------------------------------------------------------------------
    @classmethod
    def start(cls, readout, *, v_min: float, slope: float, intercept: float, particles: int = 300, seed: int = 0,
              prior: dict | None = None, readout_model: ReadoutModel | None = None) -> "MotorBelief":
        """Particles spread over the readout's cells (the start is known only to its 1° cell,
        and to the readout's noise) and over the prior's parameter ranges."""
        model = readout_model if readout_model is not None else ReadoutModel()
        n0 = np.asarray(readout, dtype=float).reshape(-1)
        if particles < 10:
            raise InvalidInputError(f"a belief needs at least 10 particles per joint, got {particles}.")
        rng = np.random.default_rng(seed)
        J, N = n0.size, int(particles)
        prior = dict(PRIOR, **(prior or {}))
        p = {}
        for name in _PARAMS:
            nominal, spread = prior[name]
            nominal = v_min if name == "v_min" else nominal
            p[name] = nominal * rng.uniform(1 - spread, 1 + spread, (J, N))
        p["gain_reverse"] *= p["gain_forward"] / prior["gain_forward"][0]  # (see PRIOR)
        nominal, spread = prior["pwm_min"]
        low, high = int(math.floor(nominal * (1 - spread))), int(math.ceil(nominal * (1 + spread)))
        pwm_min = rng.integers(low, high + 1, (J, N)).astype(float)
        x = n0[:, None] + rng.uniform(-0.5, 0.5, (J, N)) + model.sd * rng.standard_normal((J, N))
        servos = ServoArray.of(pwm_min=pwm_min, v_min=p["v_min"], slope=slope, intercept=intercept,
                               gain=p["gain_forward"], reverse_gain=p["gain_reverse"] / p["gain_forward"],
                               **{name: p[name] for name in ("tau_driver", "tau_rotor", "tau_coast", "coast_decel")})
        z = np.zeros((J, N))
        cloud = _Cloud(servos, x, z, z, np.full((J, N), 1.0 / N), _history(model))
        belief = cls(cloud, v_min, slope, intercept, rng, model)
        _doubt_the_first_reading(belief)
        return belief

    @classmethod
    def certain(cls, servos, q, *, particles: int = 10, readout_model: ReadoutModel | None = None) -> "MotorBelief":
        """A belief that knows everything: every particle of joint j is the simulated motor
        ``servos[j]`` (a :class:`~morolab.ServoDynamics`) at rest at angle ``q[j]`` (°). It then
        predicts what the simulator does (tests/test_control.py holds the two to the same path).
        Its readout model is ``readout_model`` (default the ideal one).

        >>> import morolab as ml
        >>> b = MotorBelief.certain(ml.servo_set(3), [0, 0, 0])
        >>> b.step([20, -20, 0], 0.2)
        >>> b.speed().round(1)
        array([ 79.3, -78.9,   0. ])
        """
        servos = tuple(servos)
        q = np.asarray(q, dtype=float).reshape(-1)
        if len(servos) != q.size:
            raise InvalidInputError(f"a certain belief needs one ServoDynamics per joint angle: {len(servos)} servos, "
                                    f"{q.size} angles.")
        fields = {name: np.repeat([[float(getattr(s, name))] for s in servos], particles, axis=1)
                  for name in PARAMETERS}
        z = np.zeros((q.size, particles))
        model = readout_model if readout_model is not None else ReadoutModel.ideal()
        cloud = _Cloud(ServoArray.of(**fields), q[:, None] + z, z, z, np.full(z.shape, 1.0 / particles), _history(model))
        s = servos[0]
        return cls(cloud, s.v_min, s.slope, s.intercept, np.random.default_rng(0), model)

    def reseed(self, readout, particles: int) -> "MotorBelief":
        """A new belief for a new move: this one's motor parameters (resampled to ``particles``)
        with the angle spread over the new readout's cells and the motors at rest."""
        c = self.cloud
        J = c.x.shape[0]
        n0 = np.asarray(readout, dtype=float).reshape(-1)
        idx = np.stack([self.rng.choice(c.x.shape[1], size=particles, p=c.w[j]) for j in range(J)])
        cloud = c.taken(idx)
        cloud.w = np.full((J, particles), 1.0 / particles)
        fresh = MotorBelief(cloud, self.calibrated_v_min, self.slope, self.intercept, self.rng, self.readout_model)
        fresh.dead_band_range = self.dead_band_range
        fresh.rest_at(n0)
        _doubt_the_first_reading(fresh)
        return fresh

    def rest_at(self, readout) -> None:
        """The motors stand still somewhere in the readout's cells (whole degrees): a new part of a
        calibration after a pause the belief did not follow. Each particle keeps its parameters
        and its weight; its angle is spread over the cell, its speed and drive are zero."""
        c = self.cloud
        n0 = np.asarray(readout, dtype=float).reshape(-1)
        c.x = n0[:, None] + self.rng.uniform(-0.5, 0.5, c.x.shape)
        if self.readout_model.sd:
            c.x = c.x + self.readout_model.sd * self.rng.standard_normal(c.x.shape)
        c.v[:] = 0.0
        c.d[:] = 0.0
        c.forget()

    # ---- stepping and updating ---------------------------------------------------------------
    def step(self, pwm, seconds: float) -> None:
        """Advance every particle by ``seconds`` with each joint's ``pwm`` held."""
        if int(round(seconds / _DT)):
            self.cloud.drive(pwm, seconds)

    def update(self, readout) -> None:
        """Weigh the particles by a readout (whole degrees, one per joint) through the readout
        model's likelihood, each particle's angle taken at the reading's age; resample a joint when
        its weights concentrate.

        A reading the cloud's honest readings could hardly give (the motor ran away from every
        guess, or it is an outlier) brings a few new guesses in the cell it reports
        (:meth:`_rescue`): the next readings then decide between them and the old. A reading the
        outlier part of the model explains better than the honest part is counted in
        :attr:`outliers`. With the ideal readout the particles are instead moved into the
        reported cell (there the cell is certain)."""
        c, model = self.cloud, self.readout_model
        n = np.asarray(readout, dtype=float).reshape(-1)
        since, self._last_read = c.steps - self._last_read, c.steps
        honest, outlier = model.likelihood(n, np.stack([c.ago(k) for k in self._ages]))
        explained = (c.w * honest).sum(axis=1)
        self._puzzled = explained < RESCUE_BELOW
        p = model.outliers
        if p:
            self.outliers += p * (c.w * outlier).sum(axis=1) > (1.0 - p) * explained  # more likely an outlier than honest
        if self.rescuing and not model.is_ideal and self._puzzled.any():
            for j in np.flatnonzero(self._puzzled):
                self._rescue(j, n[j], since * _DT)
            honest, outlier = model.likelihood(n, np.stack([c.ago(k) for k in self._ages]))
        w = c.w * ((1.0 - p) * honest + p * outlier)
        total = w.sum(axis=1, keepdims=True)
        lost = total[:, 0] < 1e-300
        if lost.any():  # no particle agrees: keep them all, as they were
            w[lost] = c.w[lost]
            total = w.sum(axis=1, keepdims=True)
        c.w = w / total
        if model.is_ideal:
            c.x = np.clip(c.x, n[:, None] - 0.5, n[:, None] + 0.5)
        ess = 1.0 / (c.w**2).sum(axis=1)
        for j in np.flatnonzero(ess < 0.5 * c.x.shape[1]):
            self._resample(j)

    def _rescue(self, j: int, reading: float, since: float) -> None:
        """Joint ``j``'s lightest tenth of particles become copies of guesses drawn by weight,
        each moved so that at the reading's age it stands in the cell ``reading`` names, no
        further past the cell's near edge than it travels in the ``since`` seconds since the last
        reading (the joint crossed the edge in that time, unless the reading is an outlier);
        together they get a small share of the joint's weight (:data:`RESCUE_WEIGHT`). A
        particle filter whose guesses all fell behind the motor (or ran ahead) has none left
        where the truth is, and no weighing can bring one back."""
        c = self.cloud
        N = c.x.shape[1]
        m = max(1, N // 10)
        dst = np.argsort(c.w[j])[:m]
        src = self.rng.choice(N, size=m, p=c.w[j])
        then = np.mean([c.ago(k)[j, src] for k in self._ages], axis=0)
        reach = np.minimum(1.0, np.abs(c.v[j, src]) * since + 0.05 + 2 * self.readout_model.sd)
        into = self.rng.uniform(0.0, 1.0, m) * reach
        aim = np.where(then < reading, reading - 0.5 + into, reading + 0.5 - into)
        c.copy(j, src, dst, aim - then)
        keep = np.ones(N, dtype=bool)
        keep[dst] = False
        p = self.readout_model.outliers
        odds = RESCUE_AFTER_ONE / (1.0 - RESCUE_AFTER_ONE) * (0.5 * p) / (1.0 - p)  # against an outlier's likelihood
        share = min(RESCUE_WEIGHT, odds / (1.0 + odds)) if p else RESCUE_WEIGHT
        c.w[j, keep] *= (1.0 - share) / c.w[j, keep].sum()
        c.w[j, dst] = share / m
        self.rescues += 1

    def _floor_in_doubt(self, j: int) -> bool:
        """Whether joint ``j``'s dead band may be believed too low: a move runs (the motor is not
        being learnt), the last reading was one no guess explained, and the PWM in force is the
        believed floor, the one PWM a dead band one too low would have the motor not turn at."""
        if not (self.rescuing and self._puzzled[j]):
            return False
        return abs(int(self.cloud.pwm[j])) == int(self.pwm_min()[j])

    def _resample(self, j: int) -> None:
        c = self.cloud
        N = c.x.shape[1]
        positions = (self.rng.random() + np.arange(N)) / N
        idx = np.minimum(np.searchsorted(np.cumsum(c.w[j]), positions), N - 1)
        walk = self.dead_band_walk if self._floor_in_doubt(j) else 0.0
        c.resample(j, idx, self.rng, self.roughen, walk,
                   (self.dead_band_range[0][j], self.dead_band_range[1][j]))  # roughening keeps the cloud from collapsing to one motor
        if self.dead_band_floor:
            self._keep_dead_bands(j)
        self.resamples += 1

    def _keep_dead_bands(self, j: int) -> None:
        """Each dead band of joint ``j``'s prior keeps at least :attr:`dead_band_floor` of its
        guesses: guesses of the commonest dead band take the missing ones (all weigh the same
        just after a resampling)."""
        db = self.cloud.servos.pwm_min[j]
        N = db.size
        need = int(math.ceil(self.dead_band_floor * N))
        for d in np.arange(self.dead_band_range[0][j], self.dead_band_range[1][j] + 1):
            short = need - int((db == d).sum())
            if short > 0:
                values, counts = np.unique(db, return_counts=True)
                donors = np.flatnonzero(db == values[np.argmax(counts)])
                db[self.rng.choice(donors, size=min(short, donors.size - 1), replace=False)] = d
        self.cloud.stepper.retune(j)

    def rule_out_dead_bands(self, j: int, up_to: int) -> None:
        """Joint ``j`` did not turn at PWM ``up_to`` (a probe held it there from rest): its dead
        band is above. Guesses of a dead band ``up_to`` or below lose their weight; if no other
        guess is left, every guess keeps its other parameters with the dead band ``up_to`` + 1.

        >>> b = MotorBelief.start([0, 0, 0], v_min=27.59, slope=3.5096, intercept=8.974, particles=100)
        >>> b.rule_out_dead_bands(0, 9)
        >>> int(b.pwm_min()[0]), int(b.samples("pwm_min")[0].min())
        (10, 10)
        """
        c = self.cloud
        db = c.servos.pwm_min[j]
        ruled = db <= up_to
        if ruled.all():
            db[:] = up_to + 1
            c.stepper.retune(j)
            high = self.dead_band_range[1].copy()
            high[j] = max(int(high[j]), up_to + 1)
            self.dead_band_range = (self.dead_band_range[0], high)
        else:  # (the resampling takes up the motors it draws)
            c.w[j, ruled] = 0.0
            c.w[j] /= c.w[j].sum()
            self._resample(j)

    # ---- what the controller asks -------------------------------------------------------------
    def angle(self) -> np.ndarray:
        """The estimated angle of each joint (°): the weighted mean of the particles."""
        return (self.cloud.w * self.cloud.x).sum(axis=1)

    def speed(self) -> np.ndarray:
        """The estimated speed of each joint (°/s)."""
        return (self.cloud.w * self.cloud.v).sum(axis=1)

    def fastest(self) -> np.ndarray:
        """Each joint's fastest particle's |speed| (°/s): below a few °/s every guess is at rest."""
        return np.abs(self.cloud.v).max(axis=1)

    def spread(self) -> np.ndarray:
        """The standard deviation of each joint's angle estimate (°)."""
        m = self.angle()[:, None]
        return np.sqrt((self.cloud.w * (self.cloud.x - m) ** 2).sum(axis=1))

    @property
    def weights(self) -> np.ndarray:
        """Each particle's weight, shape (joints, particles), summing to 1 per joint."""
        return self.cloud.w

    def samples(self, name: str) -> np.ndarray:
        """Every particle's value of a motor parameter, shape (joints, particles)."""
        if name not in self.PARAMETERS:
            raise InvalidInputError(f"no motor parameter {name!r}: use one of {', '.join(sorted(self.PARAMETERS))}.")
        return self.cloud.samples(name)

    def parameter(self, name: str) -> np.ndarray:
        """Each joint's weighted mean of a motor parameter (see :data:`PRIOR` for the names)."""
        return (self.cloud.w * self.samples(name)).sum(axis=1)

    def pwm_min(self) -> np.ndarray:
        """Each joint's most likely dead band (the smallest PWM that turns it)."""
        db = self.cloud.servos.pwm_min
        out = []
        for j in range(db.shape[0]):
            values = np.unique(db[j])
            out.append(int(values[np.argmax([self.cloud.w[j][db[j] == x].sum() for x in values])]))
        return np.array(out)

    def ladder(self, sign: np.ndarray, top: int = 255) -> tuple[np.ndarray, np.ndarray]:
        """Per joint, the PWM levels that turn it (dead band .. ``top``) in direction ``sign``,
        and the believed steady speed (°/s, positive) at each: shapes (J, L). The speed curve is
        the simulator's (:func:`~morolab.sim.servo.steady_speed`) for the weighted mean motor
        with the most likely dead band."""
        J = self.cloud.x.shape[0]
        levels = np.arange(0, top + 1)
        w = self.cloud.w
        mean = {name: (w * getattr(self.cloud.servos, name)).sum(axis=1, keepdims=True) for name in PARAMETERS}
        mean["pwm_min"] = self.pwm_min()[:, None].astype(float)
        mean["reverse_gain"] = self.parameter("gain_reverse")[:, None] / mean["gain"]
        direction = np.where(np.asarray(sign)[:, None] < 0, -1, 1)
        speed = np.abs(steady_speed(direction * levels[None, :], ServoArray.of(**mean)))
        return np.broadcast_to(levels, (J, levels.size)), speed

    def rest_if(self, plan: list[tuple[np.ndarray, float]], *, particles: int = 48) -> np.ndarray:
        """Where each joint would come to rest (°, mean over a subset of particles) if the PWM
        ``plan`` [(pwm per joint, seconds), ...] were sent from now and then left to coast."""
        sub = self._subset(particles)
        for pwm, seconds in plan:
            sub.drive(pwm, seconds)
        return self._coast_to_rest(sub, 1)[0]

    def rests_after(self, plan: list[tuple[np.ndarray, float]], pulse, step: float, counts, *,
                    particles: int = 48) -> np.ndarray:
        """:meth:`rest_if` for several pulse lengths at once: the plan, then ``pulse`` (PWM per
        joint) for ``n * step`` seconds for each ``n`` in ``counts`` (ascending), then coasting.
        Shape (len(counts), joints). One pulse is stepped, and its states coast together."""
        sub = self._subset(particles)
        for pwm, seconds in plan:
            sub.drive(pwm, seconds)
        sub.drive(pulse, 0.0)
        snapshots, done = [], 0
        for n in counts:
            sub.run(int(round((n - done) * step / _DT)))
            done = n
            snapshots.append((sub.x.copy(), sub.v.copy(), sub.d.copy()))
        groups = len(snapshots)
        tiled = ServoArray.of(**{name: np.tile(getattr(sub.servos, name), (1, groups)) for name in PARAMETERS})
        x, v, d = (np.concatenate(parts, axis=1) for parts in zip(*snapshots))
        return self._coast_to_rest(_Cloud(tiled, x, v, d, np.tile(sub.w, (1, groups))), groups)

    def _subset(self, particles: int) -> _Cloud:
        """The ``particles`` heaviest particles of each joint (all of them when there are fewer)."""
        c = self.cloud
        N = c.x.shape[1]
        pick = np.argsort(c.w, axis=1)[:, -particles:] if N > particles else np.tile(np.arange(N), (c.x.shape[0], 1))
        return c.taken(pick)

    @staticmethod
    def _coast_to_rest(sub: _Cloud, groups: int) -> np.ndarray:
        """Coast ``sub`` (``groups`` equal blocks of particles side by side) until it has all but
        stopped; each block's weighted mean angle per joint, shape (groups, joints)."""
        for _ in range(8):  # coast in 25-ms chunks until the subset has all but stopped
            sub.coast(25)
            if (np.abs(sub.v) < 0.05).all():
                break
        J = sub.x.shape[0]
        w = sub.w.reshape(J, groups, -1)
        x = sub.x.reshape(J, groups, -1)
        return ((w * x).sum(axis=2) / w.sum(axis=2)).T

    def __repr__(self) -> str:
        J, N = self.cloud.x.shape
        db = self.pwm_min().tolist()
        g = self.parameter("gain_forward").round(3).tolist()
        tc = (self.parameter("tau_coast") * 1000).round(1).tolist()
        return (f"MotorBelief({J} joints x {N} particles, angle {self.angle().round(2).tolist()}° "
                f"± {self.spread().round(3).tolist()}°, dead band {db}, gain {g}, tau_coast {tc} ms)")

    def plot(self, axes=None):
        """Histograms of each joint's believed motor parameters; returns a :class:`~morolab.viz.Plot`."""
        from ..viz import plot_belief

        return plot_belief(self, axes=axes)


#: the share of a fresh belief's guesses placed a degree either side of its first reading (each
#: way) on a readout with outliers; they weigh what the readout model gives an outlier there
DOUBTED_SHARE = 0.05


def _doubt_the_first_reading(belief: "MotorBelief") -> None:
    """A fresh ``belief`` at rest in its first reading's cells, on a readout with outliers: that
    reading may itself be one. A few guesses per joint (DOUBTED_SHARE each way) move a degree
    down or up, weighing together what the model gives an outlier (``outliers`` / 2 each
    way), the rest the remainder. Without them a first reading a degree off put every guess in
    the wrong cell: the next, honest, readings then had to rescue the belief while the loop
    already drove on the wrong estimate (a line's start, 1 mm off, on a readout of one reading
    in ten off)."""
    p = belief.readout_model.outliers
    c = belief.cloud
    J, N = c.x.shape
    m = max(1, int(round(DOUBTED_SHARE * N)))
    if not p or N < 2 * m + 1:
        return
    for j in range(J):
        picks = belief.rng.choice(N, size=2 * m, replace=False)
        c.x[j, picks[:m]] -= 1.0
        c.x[j, picks[m:]] += 1.0
        c.w[j] = (1.0 - p) / (N - 2 * m)
        c.w[j, picks] = 0.5 * p / m
    c.forget()
