"""What a Smart Servo's angle readout says about the true angle: a stated model of its noise, its
age and its outliers, used both ways round. The simulator draws readings from it
(:meth:`ReadoutModel.draw`, :meth:`ReadoutModel.reading`), and the closed loop's belief weighs
what a reading says (:meth:`ReadoutModel.likelihood`), so the two can never disagree about what a
servo reads like.

A reading is made in four steps, as the relay's servo-bus emulation (``arduino/sim/sim_servo.c``,
the ``noise`` command, whose age is this model's ``jitter`` with ``age`` 0) makes it:

1. the angle is taken some time ago: ``age`` seconds (the reply crossing the half-duplex bus,
   which a controller knows), plus a further random part, uniformly between 0 and ``jitter``
   seconds (when in its own cycle the servo sampled its encoder, which it does not);
2. the encoder adds a normal error of ``sd`` degrees (a 12-bit magnetic encoder's noise, of the
   order of its 0.088° count);
3. the angle is rounded to the encoder's 4096 counts per turn, then to whole degrees (the servo
   library's readout);
4. now and then (a fraction ``outliers`` of the readings) the reading is a degree off, either way.

Which values are measured: none. The paper reports only that the readout is whole degrees; the
defaults are assumptions, each said where it is defined, and lesson 9 and
``benchmarks/bench_control.py`` show how the closed loop fares across a range of them.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError

__all__ = ["ReadoutModel", "COUNTS_PER_REV"]

#: Encoder counts per revolution of the Smart Servo (0.088° each).
COUNTS_PER_REV = 4096
#: The narrowest error (°, 1 sd) a likelihood uses: the encoder's count rounded to whole degrees
#: moves a cell's edges by up to half a count (0.044°), and the belief's own 1-ms steps.
_SD_FLOOR = 0.03
#: At most this many ages at which a likelihood places a reading (the jitter's whole steps, spread evenly).
_AGE_POINTS = (0, 1, 2, 3)


@dataclass(frozen=True)
class ReadoutModel:
    """How a servo's whole-degree angle readout relates to its true angle.

    - ``sd`` (°): the encoder's noise, a normal error added before the rounding. Default 0.05
      (assumed: of the order of the 12-bit encoder's 0.088° count, which is what such magnetic
      encoders are sold as; not measured on a Smart Servo).
    - ``age`` (s): a reading gives the angle ``age`` seconds before it arrives... Default 0.001
      (assumed: one reply frame at 115200 baud takes about 1 ms).
    - ``jitter`` (s): ...and a further 0 to ``jitter`` seconds before, uniformly. Default 0.001
      (assumed: the servo samples its encoder at a rate we do not know, at least 1 kHz).
    - ``outliers`` (fraction of readings): a reading a whole degree off, up or down at random.
      Default 0.001 (assumed: a reply that passes its checksum with a wrong angle, or an encoder
      glitch; no rate has been measured).

    ``ReadoutModel.ideal()`` is the readout the simulator gave before this model: the true angle
    now, rounded, never wrong.

    >>> import morolab as ml
    >>> ml.ReadoutModel()
    ReadoutModel(sd 0.05°, 1-2 ms old, 1 outlier in 1000)
    >>> ml.ReadoutModel.ideal().is_ideal, ml.ReadoutModel(sd=0.2, age=0.03, outliers=0.1).is_ideal
    (True, False)
    >>> sim = ml.SimBackend("rrr-scara", readout_model=ml.ReadoutModel(sd=0.2, outliers=0))
    >>> sim.reset([10.45, 0, 0])
    >>> readings = []
    >>> for _ in range(1000):
    ...     sim.wait(0.001)
    ...     readings.append(int(sim.angles()[0]))
    >>> sorted(set(readings)), 0.3 < readings.count(11) / 1000 < 0.5    # 10.45° + noise > 10.5°: 40 %
    ([10, 11], True)
    """

    sd: float = 0.05
    age: float = 0.001
    jitter: float = 0.001
    outliers: float = 0.001

    def __post_init__(self) -> None:
        for name, top, unit in (("sd", 5.0, "°"), ("age", 0.25, " s"), ("jitter", 0.25, " s"), ("outliers", 0.5, "")):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
                raise InvalidInputError(f"ReadoutModel.{name} must be a number, got {value!r}.")
            if not 0 <= value <= top:
                raise InvalidInputError(f"ReadoutModel.{name} = {value!r}{unit} is outside 0..{top:g}{unit}: "
                                        f"{self._meaning(name)}")
            object.__setattr__(self, name, float(value) + 0.0)  # + 0.0: -0.0 is 0

    @staticmethod
    def _meaning(name: str) -> str:
        return {"sd": "it is the encoder's noise in degrees (a Smart Servo's is about 0.05).",
                "age": "it is how old every reading is, in seconds (the relay's bus: about 0.001).",
                "jitter": "it is the random part of a reading's age, in seconds (a few milliseconds at most).",
                "outliers": "it is the fraction of readings a degree off (0.001 is one in a thousand)."}[name]

    @classmethod
    def ideal(cls) -> "ReadoutModel":
        """The true angle now, rounded to whole degrees, never wrong."""
        return cls(sd=0.0, age=0.0, jitter=0.0, outliers=0.0)

    @property
    def is_ideal(self) -> bool:
        return self.sd == 0 and self.age == 0 and self.jitter == 0 and self.outliers == 0

    def __repr__(self) -> str:
        if self.is_ideal:
            return "ReadoutModel(ideal: the true angle now, rounded)"
        if not self.outliers:
            rate = "no outliers"
        elif self.outliers < 0.01:
            rate = f"1 outlier in {1 / self.outliers:.0f}"
        else:
            rate = f"{self.outliers * 100:g} % outliers"
        old = f"{self.age * 1000:g}" + (f"-{(self.age + self.jitter) * 1000:g}" if self.jitter else "")
        return f"ReadoutModel(sd {self.sd:g}°, {old} ms old, {rate})"

    def to_dict(self) -> dict:
        return {"sd": self.sd, "age": self.age, "jitter": self.jitter, "outliers": self.outliers}

    # ---- making readings (the simulator) --------------------------------------------------------
    def draw(self, rng, samples: int, joints: int, dt: float) -> np.ndarray:
        """The random part of ``samples`` readings of each of ``joints`` servos, one row each:
        ``[sample, joint, (noise °, age in steps of dt, outlier -1/0/+1)]``."""
        out = np.zeros((samples, joints, 3))
        if self.sd:
            out[..., 0] = self.sd * rng.standard_normal((samples, joints))
        out[..., 1] = _steps(self.age, dt)
        if self.jitter:
            out[..., 1] += rng.integers(0, _steps(self.jitter, dt) + 1, (samples, joints))
        if self.outliers:
            wrong = rng.random((samples, joints)) < self.outliers
            out[..., 2] = np.where(wrong, np.where(rng.random((samples, joints)) < 0.5, -1, 1), 0)
        return out

    @staticmethod
    def reading(q, draws, counts_per_rev=COUNTS_PER_REV) -> np.ndarray:
        """Whole-degree readings of the angles ``q`` (°, each already the one its reading's age
        points at) with their ``draws`` (the last axis of :meth:`draw`'s rows)."""
        deg = np.asarray(q, dtype=float) + draws[..., 0]
        counts = np.rint(deg / 360.0 * counts_per_rev)
        return (np.rint(counts * 360.0 / counts_per_rev) + draws[..., 2]).astype(int)

    # ---- weighing readings (the belief) --------------------------------------------------------
    def age_steps(self, dt: float) -> tuple[int, ...]:
        """How far back (in steps of ``dt``) a likelihood looks for the angle a reading gave: the
        ages :meth:`draw` gives, equally likely (at most four of them, spread evenly over the
        jitter's whole steps)."""
        fixed, spread = _steps(self.age, dt), _steps(self.jitter, dt)
        picks = np.linspace(0, spread, min(spread + 1, len(_AGE_POINTS)))
        return tuple(fixed + int(round(k)) for k in picks)

    def likelihood(self, reading, past) -> tuple[np.ndarray, np.ndarray]:
        """How likely each candidate angle makes ``reading`` (whole degrees, one per joint):
        ``past`` holds the candidates' angles at each of :meth:`age_steps`' ages, shape
        (ages, joints, candidates). Returns (the honest reading's probability, the outlier's),
        each (joints, candidates); their mixture by ``outliers`` is the reading's likelihood."""
        n = np.asarray(reading, dtype=float).reshape(1, -1, 1)
        s = math.hypot(self.sd, _SD_FLOOR) * math.sqrt(2.0)
        x = np.asarray(past, dtype=float)

        def cell(centre):  # P(the noisy angle rounds into the cell around centre), mean over the ages
            return (0.5 * (_erf((centre + 0.5 - x) / s) - _erf((centre - 0.5 - x) / s))).mean(axis=0)

        honest = cell(n)
        outlier = 0.5 * (cell(n - 1) + cell(n + 1)) if self.outliers else np.zeros_like(honest)
        return honest, outlier


def _steps(seconds: float, dt: float) -> int:
    """``seconds`` in whole steps of ``dt``, halves up (a reading's age, as the simulator draws it)."""
    return int(math.floor(seconds / dt + 0.5 + 1e-9))


def _erf(z: np.ndarray) -> np.ndarray:
    """The error function, vectorised (numpy has none; math.erf per element is 30x slower)."""
    # Abramowitz and Stegun 7.1.26, |error| < 1.5e-7: ample for a likelihood.
    a = np.abs(z)
    t = 1.0 / (1.0 + 0.3275911 * a)
    y = 1.0 - (((((1.061405429 * t - 1.453152027) * t) + 1.421413741) * t - 0.284496736) * t + 0.254829592) * t * np.exp(-a * a)
    return np.sign(z) * y
