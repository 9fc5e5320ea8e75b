"""What the controller believes about each servo: a cloud of candidate motors (a particle filter)
that is narrowed by the whole-degree angle readout.

The readout says only which 1° cell a joint is in. A joint's true angle and speed, and the
motor's own parameters, are not known; each particle is one guess of all of them, stepped
through the same motor model with the PWM that was really sent. A readout removes the guesses
that would have left the cell it reports, so after a few cell changes the survivors agree on
the angle to about a tenth of a degree, and on the motor's dead band, gains and lags.

The model (the controller's assumption about a Smart Servo, the structure that
:mod:`morolab.sim.servo` states; a real servo's may differ):

- a steady speed per PWM ``p``: 0 inside the dead band ``|p| < pwm_min``; above it the
  calibration line ``slope * |p| + intercept`` bent down to ``v_min`` at the dead band over a
  knee of 2 PWM, times a gain per direction;
- the speed follows it through a driver lag ``tau_driver`` and a rotor lag ``tau_rotor``, or
  ``tau_coast`` with at most ``coast_decel`` while it slows on a lower PWM (coasting);
- PWM 0 brakes at ``stop_decel``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InvalidInputError

__all__ = ["MotorBelief", "PRIOR"]

#: Nominal motor (the values the simulator states for its nominal Smart Servo; each one is an
#: assumption about the hardware, see morolab.sim.servo) and how far, as a factor, the controller
#: doubts each: a particle draws every parameter uniformly in nominal x [1 - spread, 1 + spread].
PRIOR = {
    "pwm_min": (8, 0.25),
    "v_min": (None, 0.3),  # centred on the calibration's v_min
    "gain_forward": (1.0, 0.3),
    "gain_reverse": (1.0, 0.3),
    "tau_driver": (0.008, 0.3),
    "tau_rotor": (0.025, 0.3),
    "tau_coast": (0.05, 0.3),
    "coast_decel": (400.0, 0.3),
}
_A_MAX = 3000.0  # °/s², rarely reached; not estimated
_STOP_DECEL = 1500.0  # °/s², PWM 0 is used only at rest
_KNEE = 2.0  # PWM
#: roughening of the motor parameters while a move runs (see MotorBelief.roughen)
ROUGHEN_MOVING = 0.005
_DT = 0.001  # s, the belief's integration step
_PARAMS = ("v_min", "gain_forward", "gain_reverse", "tau_driver", "tau_rotor", "tau_coast", "coast_decel")


@dataclass
class _Cloud:
    x: np.ndarray  # (J, N) angle, °
    v: np.ndarray  # speed, °/s
    d: np.ndarray  # driver state, °/s
    w: np.ndarray  # weights (sum 1 per joint)
    p: dict  # parameter arrays (J, N)

    def copy(self) -> "_Cloud":
        return _Cloud(self.x.copy(), self.v.copy(), self.d.copy(), self.w.copy(), {k: a.copy() for k, a in self.p.items()})


class MotorBelief:
    """A particle cloud per joint over (angle, speed, motor parameters).

    ``v_min`` (°/s) is the calibrated speed at the dead band (the planner's Servo.v_min),
    ``slope`` and ``intercept`` its calibration line (eq 17); ``particles`` per joint; ``seed``
    for the draws. Build it with :meth:`start` at the first readout; then :meth:`step` with
    every PWM sent and :meth:`update` with every readout.

    >>> b = MotorBelief.start([0, 0, 0], v_min=27.59, slope=3.5096, intercept=8.974, particles=100)
    >>> bool(abs(b.angle()).max() < 0.1), b.spread().round(1)     # the start is only known to ±0.5°
    (True, array([0.3, 0.3, 0.3]))
    >>> b.step([20, 0, 0], 0.05)                  # PWM 20 on joint 1 for 50 ms...
    >>> b.update([1, 0, 0])                       # ...and the readout says it reached 1°
    >>> bool(0.5 <= b.angle()[0] <= 1.5), bool(b.spread()[0] < 0.3)
    (True, True)
    """

    def __init__(self, cloud: _Cloud, v_min: float, slope: float, intercept: float, rng):
        self.cloud = cloud
        self.calibrated_v_min, self.slope, self.intercept = float(v_min), float(slope), float(intercept)
        self.rng = rng
        self.resamples = 0
        #: relative spread (1 sd) added to the motor parameters at each resampling: enough to keep
        #: a learning cloud exploring; small while a move runs, because over a few hundred
        #: resamplings it adds up to a random walk of parameters the move does not observe
        self.roughen = ROUGHEN_MOVING

    # ---- construction ----------------------------------------------------------------------
    @classmethod
    def start(cls, readout, *, v_min: float, slope: float, intercept: float, particles: int = 300, seed: int = 0,
              prior: dict | None = None) -> "MotorBelief":
        """Particles spread over the readout's cells (the start is known only to its 1° cell)
        and over the prior's parameter ranges."""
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
        nominal, spread = prior["pwm_min"]
        low, high = int(math.floor(nominal * (1 - spread))), int(math.ceil(nominal * (1 + spread)))
        p["pwm_min"] = rng.integers(low, high + 1, (J, N)).astype(float)
        x = n0[:, None] + rng.uniform(-0.5, 0.5, (J, N))
        z = np.zeros((J, N))
        return cls(_Cloud(x, z.copy(), z.copy(), np.full((J, N), 1.0 / N), p), v_min, slope, intercept, rng)

    def reseed(self, readout, particles: int) -> "MotorBelief":
        """A new belief for a new move: this one's motor parameters (resampled to ``particles``)
        with the angle spread over the new readout's cells and the motors at rest."""
        c = self.cloud
        J = c.x.shape[0]
        n0 = np.asarray(readout, dtype=float).reshape(-1)
        idx = np.stack([self.rng.choice(c.x.shape[1], size=particles, p=c.w[j]) for j in range(J)])
        take = lambda a: np.take_along_axis(a, idx, axis=1)  # noqa: E731
        p = {k: take(a) for k, a in c.p.items()}
        x = n0[:, None] + self.rng.uniform(-0.5, 0.5, (J, particles))
        z = np.zeros((J, particles))
        return MotorBelief(_Cloud(x, z.copy(), z.copy(), np.full((J, particles), 1.0 / particles), p),
                           self.calibrated_v_min, self.slope, self.intercept, self.rng)

    # ---- the model ---------------------------------------------------------------------------
    def _speed(self, pwm: np.ndarray, p: dict) -> np.ndarray:
        """Steady speed (°/s) per particle for each joint's PWM (shape (J,) -> (J, N))."""
        pw = np.asarray(pwm, dtype=float)[:, None]
        mag = np.abs(pw)
        db = p["pwm_min"]
        line = self.slope * mag + self.intercept
        shortfall = self.slope * db + self.intercept - p["v_min"]
        speed = line - shortfall * np.exp(-(mag - db) / _KNEE)
        speed = speed * np.where(pw < 0, -p["gain_reverse"], p["gain_forward"])
        return np.where(mag < db, 0.0, np.clip(speed, -300.0, 300.0))

    @staticmethod
    def _advance(c: _Cloud, u: np.ndarray, braking: np.ndarray, steps: int) -> None:
        kd = 1.0 - np.exp(-_DT / c.p["tau_driver"])
        km = 1.0 - np.exp(-_DT / c.p["tau_rotor"])
        kc = 1.0 - np.exp(-_DT / c.p["tau_coast"])
        dmax = c.p["coast_decel"] * _DT
        amax = _A_MAX * _DT
        brake = braking[:, None]
        x, v, d = c.x, c.v, c.d
        for _ in range(steps):
            d = np.where(brake, 0.0, d + (u - d) * kd)
            coasting = (d * v >= 0.0) & (np.abs(d) < np.abs(v))
            lim = np.where(coasting, dmax, amax)
            dv = np.clip((d - v) * np.where(coasting, kc, km), -lim, lim)
            stop = np.sign(v) * np.minimum(np.abs(v), _STOP_DECEL * _DT)
            nv = np.where(brake, v - stop, v + dv)
            x = x + 0.5 * (v + nv) * _DT
            v = nv
        c.x, c.v, c.d = x, v, d

    def step(self, pwm, seconds: float) -> None:
        """Advance every particle by ``seconds`` with each joint's ``pwm`` held."""
        pwm = np.asarray(pwm, dtype=float).reshape(-1)
        steps = int(round(seconds / _DT))
        if steps:
            self._advance(self.cloud, self._speed(pwm, self.cloud.p), pwm == 0, steps)

    def update(self, readout, *, sigma: float = 0.03, project: bool = True) -> None:
        """Weigh the particles by the readout (whole degrees): a particle outside its joint's
        cell by more than ``sigma`` (°, the encoder's 0.088° counts and timing) loses its
        weight; the rest are projected into the cell; resample when the weights concentrate."""
        c = self.cloud
        n = np.asarray(readout, dtype=float).reshape(-1)[:, None]
        outside = np.maximum(np.abs(c.x - n) - 0.5, 0.0)
        w = c.w * np.exp(-0.5 * (outside / sigma) ** 2)
        total = w.sum(axis=1, keepdims=True)
        lost = total[:, 0] < 1e-300
        if lost.any():  # no particle agrees: keep them all, they are projected below
            w[lost] = 1.0
            total = w.sum(axis=1, keepdims=True)
        c.w = w / total
        if project:
            c.x = np.clip(c.x, n - 0.5, n + 0.5)
        ess = 1.0 / (c.w**2).sum(axis=1)
        for j in np.flatnonzero(ess < 0.5 * c.x.shape[1]):
            self._resample(j)

    def _resample(self, j: int) -> None:
        c = self.cloud
        N = c.x.shape[1]
        positions = (self.rng.random() + np.arange(N)) / N
        idx = np.minimum(np.searchsorted(np.cumsum(c.w[j]), positions), N - 1)
        for a in (c.x, c.v, c.d):
            a[j] = a[j, idx]
        for name, a in c.p.items():
            a[j] = a[j, idx]
            if name != "pwm_min":  # roughening keeps the cloud from collapsing to one motor
                a[j] *= np.exp(self.roughen * self.rng.standard_normal(N))
        c.x[j] += 0.004 * self.rng.standard_normal(N)
        c.v[j] += 0.05 * self.rng.standard_normal(N)
        c.w[j] = 1.0 / N
        self.resamples += 1

    # ---- what the controller asks -------------------------------------------------------------
    def angle(self) -> np.ndarray:
        """The estimated angle of each joint (°): the weighted mean of the particles."""
        return (self.cloud.w * self.cloud.x).sum(axis=1)

    def speed(self) -> np.ndarray:
        """The estimated speed of each joint (°/s)."""
        return (self.cloud.w * self.cloud.v).sum(axis=1)

    def spread(self) -> np.ndarray:
        """The standard deviation of each joint's angle estimate (°)."""
        m = self.angle()[:, None]
        return np.sqrt((self.cloud.w * (self.cloud.x - m) ** 2).sum(axis=1))

    def parameter(self, name: str) -> np.ndarray:
        """Each joint's weighted mean of a motor parameter (see :data:`PRIOR` for the names)."""
        if name not in self.cloud.p:
            raise InvalidInputError(f"no motor parameter {name!r}: use one of {', '.join(sorted(self.cloud.p))}.")
        return (self.cloud.w * self.cloud.p[name]).sum(axis=1)

    def pwm_min(self) -> np.ndarray:
        """Each joint's most likely dead band (the smallest PWM that turns it)."""
        db = self.cloud.p["pwm_min"]
        out = []
        for j in range(db.shape[0]):
            values = np.unique(db[j])
            out.append(int(values[np.argmax([self.cloud.w[j][db[j] == x].sum() for x in values])]))
        return np.array(out)

    def ladder(self, sign: np.ndarray, top: int = 255) -> tuple[np.ndarray, np.ndarray]:
        """Per joint, the PWM levels that turn it (dead band .. ``top``) in direction ``sign``,
        and the believed steady speed (°/s, positive) at each: shapes (J, L)."""
        J = self.cloud.x.shape[0]
        db = self.pwm_min()
        levels = np.arange(0, top + 1)
        means = {k: self.parameter(k)[:, None] for k in ("gain_forward", "gain_reverse", "v_min")}
        line = self.slope * levels[None, :] + self.intercept
        shortfall = self.slope * db[:, None] + self.intercept - means["v_min"]
        speed = line - shortfall * np.exp(-(levels[None, :] - db[:, None]) / _KNEE)
        gain = np.where(np.asarray(sign)[:, None] < 0, means["gain_reverse"], means["gain_forward"])
        speed = np.where(levels[None, :] < db[:, None], 0.0, np.minimum(speed * gain, 300.0))
        return np.broadcast_to(levels, (J, levels.size)), speed

    def rest_if(self, plan: list[tuple[np.ndarray, float]], *, particles: int = 48) -> np.ndarray:
        """Where each joint would come to rest (°, mean over a subset of particles) if the PWM
        ``plan`` [(pwm per joint, seconds), ...] were sent from now and then left to coast."""
        sub = self._subset(particles)
        self._follow(sub, plan)
        return self._coast_to_rest(sub, 1)[0]

    def rests_after(self, plan: list[tuple[np.ndarray, float]], pulse, step: float, counts, *,
                    particles: int = 48) -> np.ndarray:
        """:meth:`rest_if` for several pulse lengths at once: the plan, then ``pulse`` (PWM per
        joint) for ``n * step`` seconds for each ``n`` in ``counts`` (ascending), then coasting.
        Shape (len(counts), joints). One pulse is stepped, and its states coast together."""
        sub = self._subset(particles)
        self._follow(sub, plan)
        pulse = np.asarray(pulse, dtype=float)
        u = self._speed(pulse, sub.p)
        snapshots, done = [], 0
        for n in counts:
            self._advance(sub, u, pulse == 0, int(round((n - done) * step / _DT)))
            done = n
            snapshots.append(sub.copy())
        batch = _Cloud(*(np.concatenate([getattr(c, k) for c in snapshots], axis=1) for k in ("x", "v", "d", "w")),
                       {k: np.concatenate([c.p[k] for c in snapshots], axis=1) for k in sub.p})
        return self._coast_to_rest(batch, len(snapshots))

    def _follow(self, sub: _Cloud, plan: list[tuple[np.ndarray, float]]) -> None:
        """Step ``sub`` through the PWM ``plan`` [(pwm per joint, seconds), ...]."""
        for pwm, seconds in plan:
            pwm = np.asarray(pwm, dtype=float)
            self._advance(sub, self._speed(pwm, sub.p), pwm == 0, int(round(seconds / _DT)))

    def _subset(self, particles: int) -> _Cloud:
        """The ``particles`` heaviest particles of each joint (all of them when there are fewer)."""
        c = self.cloud
        N = c.x.shape[1]
        pick = np.argsort(c.w, axis=1)[:, -particles:] if N > particles else np.tile(np.arange(N), (c.x.shape[0], 1))
        take = lambda a: np.take_along_axis(a, pick, axis=1)  # noqa: E731
        return _Cloud(take(c.x), take(c.v), take(c.d), take(c.w), {k: take(a) for k, a in c.p.items()})

    def _coast_to_rest(self, sub: _Cloud, groups: int) -> np.ndarray:
        """Coast ``sub`` (``groups`` equal blocks of particles side by side) until it has all but
        stopped; each block's weighted mean angle per joint, shape (groups, joints)."""
        still = np.zeros(sub.x.shape[0], dtype=bool)
        for _ in range(8):  # coast in 25-ms chunks until the subset has all but stopped
            self._advance(sub, np.zeros_like(sub.x), still, 25)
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
        """Histograms of each joint's believed motor parameters; returns the Figure."""
        import matplotlib.pyplot as plt

        names = ["pwm_min", *_PARAMS]
        J = self.cloud.x.shape[0]
        if axes is None:
            cols = min(3, len(names))  # at most 8 inches wide: a notebook column
            rows = -(-len(names) // cols)
            fig, axes = plt.subplots(rows, cols, figsize=(2.5 * cols, 2.2 * rows), squeeze=False)
            for ax in np.ravel(axes)[len(names):]:
                ax.remove()
            axes = np.ravel(axes)[: len(names)]
        else:
            fig = np.ravel(axes)[0].figure
        for ax, name in zip(np.ravel(axes), names):
            for j in range(J):
                ax.hist(self.cloud.p[name][j], bins=20, weights=self.cloud.w[j], alpha=0.5, label=f"joint {j + 1}")
            ax.set_title(name, fontsize=8)
            ax.tick_params(labelsize=7)
        np.ravel(axes)[0].legend(fontsize=7)
        fig.tight_layout()
        return fig
