"""Simulator speed: simulated seconds per wall second, 3-joint RRR SCARA at 1 kHz.

Rows: stepping the servo dynamics for 10 s of motion (the goal: under 50 ms), the same plus
building the Recording (arrays, FK of the TCP, event detection), a whole cubic PTP schedule
played with its metrics, and the min-velocity stepping line of Fig. 13.

Run: python benchmarks/bench_sim.py [--seconds S] [--repeat R]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import morolab as ml


def best_of(repeat, fn):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    robot = ml.robot("rrr-scara")
    sim = ml.SimBackend(robot)
    pwm = np.array([20, -14, 9])

    def dynamics():
        sim.reset(robot.zero)
        sim.send(pwm)
        sim.wait(args.seconds)

    def with_recording():
        dynamics()
        sim.recording()

    sched = ml.schedule(ml.ptp(robot.zero, (53, 18, 30)), 10)
    start = np.array([161.37, -113.63, 0.0])
    goal = start + [0.0, 123.76, 0.0]
    rows = [
        (f"servo dynamics, {args.seconds:g} s at 1 kHz", best_of(args.repeat, dynamics), args.seconds),
        (f"... plus the Recording (FK, events)", best_of(args.repeat, with_recording), args.seconds),
    ]
    ptp_sim = sched.duration + 0.5
    rows.append(("cubic PTP (53, 18, 30) played + metrics", best_of(args.repeat, lambda: sim.run(sched).metrics()), ptp_sim))
    rec = ml.linear_stepping(sim, start, goal)
    rows.append(("min-velocity stepping line (Fig. 13)", best_of(args.repeat, lambda: ml.linear_stepping(sim, start, goal)), rec.duration))
    print(f"simulator, best of {args.repeat}")
    print(f"{'':46} {'sim s':>7} {'wall ms':>9} {'sim s per wall s':>17}")
    for name, wall, simulated in rows:
        print(f"{name:46} {simulated:7.3g} {wall * 1000:9.2f} {simulated / wall:17,.0f}")


if __name__ == "__main__":
    main()
