"""The emulated servo bus reads as a ReadoutModel says: a reading aged by the model's fixed age (and
up to its jitter more), with its noise and its outliers, so that bench_onboard.py and the relay's
tests can run on the same readout sets as the simulator (bench_control.READOUT_SETS).

Times are the harness's simulated time.
"""

import numpy as np
import pytest

import morolab as ml
from morolab.relay.simavr import SimulatedMega


def _lag(mega, pwm: int = 16) -> tuple[float, float]:
    """Joint 1 driven at ``pwm`` from 0°: how long (s) its readings trail its true angle, on
    average over 0.4 s of steady motion (well inside its limit), and its speed (°/s)."""
    backend = mega.backend(telemetry_ms=10)
    backend.send([pwm, 0, 0])
    backend.wait(0.25)
    samples = []
    for _ in range(20):
        samples.append((mega.bus.now(), float(backend.angles()[0])))
        backend.wait(0.02)
    backend.send([0, 0, 0])
    mega.sync()
    motion = mega.bus.recording()
    t, reading = np.array(samples).T
    truth = np.interp(t, motion.t, motion.q[:, 0])
    speed = float(np.median(np.gradient(motion.q[:, 0], motion.t)[(motion.t > t[0]) & (motion.t < t[-1])]))
    return float(np.mean(truth - reading) / speed), speed


def test_a_reading_is_as_old_as_the_harness_is_told(relay):
    relay.backend(telemetry_ms=10)  # (the HELLO)
    ideal, speed = _lag(relay)
    relay.reset(start=(0, 0, 0))
    relay.noise(1, sd=0.0, age_ms=0, outliers=0.0, fixed_ms=30)
    aged, _ = _lag(relay)
    assert speed > 50  # steady motion, fast enough that 30 ms is more than two degrees
    assert aged - ideal == pytest.approx(0.030, abs=0.006), (ideal, aged)


def test_a_simulated_mega_reads_as_its_readout_model_through_every_reset(firmware):
    model = ml.ReadoutModel(sd=0.0, age=0.03, jitter=0.0, outliers=0.0)
    with SimulatedMega(start=(0, 0, 0), readout_model=model) as mega:
        backend = mega.backend(telemetry_ms=10)
        assert backend.readout_model == model  # the host's estimators expect what the bus gives
        first, _ = _lag(mega)
        mega.reset(start=(0, 0, 0))
        second, _ = _lag(mega)
    with SimulatedMega(start=(0, 0, 0)) as mega:
        mega.backend(telemetry_ms=10)
        ideal, _ = _lag(mega)
    assert first - ideal == pytest.approx(0.030, abs=0.006) and second - ideal == pytest.approx(0.030, abs=0.006), \
        (ideal, first, second)


def test_a_readout_model_that_is_not_one_is_refused(firmware):
    with pytest.raises(ml.InvalidInputError, match="readout_model must be a morolab.ReadoutModel"):
        SimulatedMega(readout_model={"sd": 0.1})
