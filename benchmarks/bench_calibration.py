"""Self-calibration's spread: how much the motor models it learns depend on the belief's draws
and on the start's timing, and what that costs the on-board algorithm, which tracks with the
learnt models as they are.

For each number of guesses per joint (``calibration_particles``), on perturbed servo sets
(bench_control.perturbed_servos, every dynamics parameter within ±25 %), several calibrations on
the simulator, each with another seed of the belief and the pattern started a few milliseconds
later (as it is on the relay, where the host's command reaches the board at any point of its
10 ms period). Each calibration's models are scored two ways:

- the model's worst speed error against the servo's, over every PWM from the dead band to 40
  both ways (bench_onboard.model_error);
- the mirror of the on-board algorithm (``OnBoardLoop(calibrate=False)`` with those models)
  playing four of bench_control's PTP moves on the same simulator: the final TCP error.

Run: python benchmarks/bench_calibration.py [--particles 1500 5000] [--sets 6] [--draws 4]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import morolab as ml
from morolab.control.onboard_loop import OnBoardLoop

import bench_control
import bench_onboard

#: The PTP moves each calibration's models play (indices into bench_control.PTP_MOVES).
MOVES = (0, 2, 5, 7)


def measure(particles: int, sets: int, draws: int) -> dict[str, np.ndarray]:
    """Model errors (one per joint and calibration) and final TCP errors (one per move and
    calibration), for ``draws`` calibrations on each of ``sets`` perturbed sets."""
    model_errors, final = [], []
    for index in range(sets):
        servos = bench_control.perturbed_servos(index)
        for draw in range(draws):
            sim = ml.SimBackend("rrr-scara", servos=servos, readout_model=ml.ReadoutModel.ideal())
            start = sim.robot.ik(np.asarray(bench_control.PTP_MOVES[MOVES[0]][0], dtype=float))
            sim.reset(start)
            sim.wait(0.0023 * draw + 0.001 * index)  # the pattern starts somewhere in a readout period
            models = OnBoardLoop(calibration_particles=particles, seed=10 + draw).models(sim, start)
            model_errors += [abs(bench_onboard.model_error(m, s)) for m, s in zip(models, servos)]
            tracker = OnBoardLoop(calibrate=False)
            for i in MOVES:
                a, b = bench_control.PTP_MOVES[i]
                recording = tracker.run(sim, ml.ptp(a, b, robot=sim.robot), models=models)
                final.append(recording.metrics()["final_tcp_error_mm"])
    return {"model": np.array(model_errors), "final": np.array(final)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, nargs="+", default=[1500, 5000],
                        help="guesses per joint to compare (default 1500, ClosedLoop's, and 5000, OnBoardLoop's)")
    parser.add_argument("--sets", type=int, default=6, help="perturbed servo sets (default 6)")
    parser.add_argument("--draws", type=int, default=4, help="calibrations per set (default 4)")
    args = parser.parse_args()
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    print(f"# {args.sets} perturbed sets x {args.draws} calibrations, each scored on {len(MOVES)} PTP moves")
    print(f"{'guesses':>8} {'s per cal.':>10} {'model err. median':>18} {'p90':>6} {'worst':>6} "
          f"{'PTP median (mm)':>16} {'p90':>6} {'worst':>6} {'> 0.3 mm':>9}")
    for particles in args.particles:
        began = time.perf_counter()
        got = measure(particles, args.sets, args.draws)
        seconds = (time.perf_counter() - began) / (args.sets * args.draws)
        m, f = got["model"], got["final"]
        print(f"{particles:8d} {seconds:10.1f} {np.median(m):18.1%} {np.percentile(m, 90):6.1%} {m.max():6.1%} "
              f"{np.median(f):16.3f} {np.percentile(f, 90):6.3f} {f.max():6.3f} {np.mean(f > 0.3):9.0%}", flush=True)


if __name__ == "__main__":
    main()
