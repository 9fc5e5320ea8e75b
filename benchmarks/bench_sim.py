"""Simulator speed: simulated seconds per wall second, 3-joint RRR SCARA at 1 kHz.

Rows: stepping the servo dynamics for 10 s of motion (the goal: under 50 ms), the same plus
building the Recording (arrays, FK of the TCP, event detection), a whole cubic PTP schedule
played with its metrics, and the min-velocity stepping line of Fig. 13.

Then the batch simulator: ``--moves`` (10,000) cubic PTP moves across the workspace, each with
its own start, goal and duration, simulated with their metrics by ``ml.simulate_many`` (the
goal: under 5 s in all), against the same moves played one by one; with the CPU time (the
machine may be shared) and the peak memory the batch allocates.

Run: python benchmarks/bench_sim.py [--seconds S] [--repeat R] [--moves N]
"""

from __future__ import annotations

import argparse
import time
import tracemalloc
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


def workload(n: int, robot, seed: int = 14):
    """n cubic PTP schedules (10 slots) between random joint vectors of ``robot``, the planner's
    refusals (moves too short or too lopsided for v_min) left out."""
    q = robot.sample_joints(4 * n, seed=seed)
    out = []
    for start, goal in zip(q[0::2], q[1::2]):
        try:
            out.append(ml.schedule(ml.ptp(start, goal), 10))
        except ml.MorolabError:
            continue
        if len(out) == n:
            return out
    raise RuntimeError(f"only {len(out)} of {n} moves could be planned")


def batch_rows(n: int, robot) -> None:
    t = time.perf_counter()
    moves = workload(n, robot)
    planning = time.perf_counter() - t
    simulated = sum(m.duration + 0.5 for m in moves)
    wall, cpu = time.perf_counter(), time.process_time()
    result = ml.simulate_many(moves, robot)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    tracemalloc.start()
    ml.simulate_many(moves, robot)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    few = moves[:100]
    one = time.perf_counter()
    for m in few:
        ml.SimBackend(robot).run(m).metrics()
    one = (time.perf_counter() - one) / len(few)
    print(f"\nbatch simulator: {n:,} cubic PTP moves across the workspace (planned one by one in {planning:.1f} s, not timed)")
    print(f"  mean duration {simulated / n:.3f} s with the 0.5 s settle: {simulated:,.0f} simulated s at 1 kHz")
    print(f"  simulate_many + metrics:   {wall:7.2f} s in all ({cpu:.2f} s CPU), {wall / n * 1e6:6.0f} µs per move, "
          f"{simulated / wall:,.0f} sim s per wall s")
    print(f"  one by one (SimBackend.run + metrics, first {len(few)}): {one * 1e3:.2f} ms per move, "
          f"{one * n:.1f} s for {n:,} ({one * n / wall:.0f}x the batch)")
    print(f"  peak memory the batch allocates: {peak / 1e6:.0f} MB; {result!r}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--moves", type=int, default=10_000, help="moves for the batch simulator (0: skip it)")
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
        ("... plus the Recording (FK, events)", best_of(args.repeat, with_recording), args.seconds),
    ]
    ptp_sim = sched.duration + 0.5
    rows.append(("cubic PTP (53, 18, 30) played + metrics", best_of(args.repeat, lambda: sim.run(sched).metrics()), ptp_sim))
    rec = ml.linear_stepping(sim, start, goal)
    rows.append(("min-velocity stepping line (Fig. 13)", best_of(args.repeat, lambda: ml.linear_stepping(sim, start, goal)), rec.duration))
    print(f"simulator, best of {args.repeat}")
    print(f"{'':46} {'sim s':>7} {'wall ms':>9} {'sim s per wall s':>17}")
    for name, wall, simulated in rows:
        print(f"{name:46} {simulated:7.3g} {wall * 1000:9.2f} {simulated / wall:17,.0f}")
    if args.moves:
        batch_rows(args.moves, robot)


if __name__ == "__main__":
    main()
