"""Plan and sample 10,000 synchronised 3-joint segments; print segments per second.

Rows:
- morolab ptp() + schedule(): the full pipeline a lesson runs per move (validation, eq 16,
  boundary speeds, exact peak-velocity check against the servo, k = 10 slots, the floor, PWM).
- morolab vectorised kernel: the same synchronised cubic segments through
  cubic_coefficients() and evaluate() on (10000, 3) arrays at once (coefficients and the
  velocities at the slot midpoints, no floor or PWM).
- Robotics Toolbox for Python jtraj(): one quintic per segment with the same start/goal,
  end velocities and sample times (positions, velocities, accelerations; no floor, no PWM),
  when roboticstoolbox-python is installed (pip install -e '.[bench]').

Run: python benchmarks/bench_planner.py [--segments N] [--repeat R]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import morolab as ml

SLOTS = 10


def workload(n: int, seed: int = 2023):
    """Random start/goal pairs inside the RRR SCARA's limits that the paper's servo can play."""
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-100, -100, -180]), np.array([100, 100, 180])
    starts, goals = [], []
    while len(starts) < n:
        q0 = rng.uniform(lo, hi)
        q1 = np.clip(q0 + rng.uniform(-60, 60, 3), lo, hi)
        d = np.abs(q1 - q0)
        if d.min() < 5 or d.max() / d.min() > 8:  # keep within the servo's speed (no refusals)
            continue
        starts.append(q0)
        goals.append(q1)
    return np.array(starts), np.array(goals)


def best_of(repeat: int, fn) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def run_morolab(starts, goals):
    for q0, q1 in zip(starts, goals):
        ml.schedule(ml.ptp(q0, q1), SLOTS)


def run_kernel(starts, goals):
    t1 = np.min(np.abs(goals - starts) / ml.PAPER.v_min, axis=1)[:, None]  # eq 16
    v = np.sign(goals - starts) * (ml.PAPER.v_min - ml.BOUNDARY_MARGIN)
    c = ml.cubic_coefficients(starts, goals, v, v, t1)  # (n, 3, 4)
    slot_t = (np.arange(SLOTS) + 0.5) / SLOTS  # (k,) fractions of t1
    # velocity at every slot midpoint of every segment: evaluate per segment's own time scale
    tau = (slot_t[:, None] * t1[:, 0][None, :])[..., None]  # (k, n, 1)
    return ml.evaluate(c, tau, 1, outer=False)  # (k, n, 3)


def run_jtraj(jtraj, starts, goals):
    v_b = ml.PAPER.v_min - ml.BOUNDARY_MARGIN
    for q0, q1 in zip(starts, goals):
        t1 = float(np.min(np.abs(q1 - q0)) / ml.PAPER.v_min)
        v = np.sign(q1 - q0) * v_b
        jtraj(q0, q1, (np.arange(SLOTS) + 0.5) * t1 / SLOTS, v, v)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    starts, goals = workload(args.segments)
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    n = args.segments

    rows = []
    t = best_of(args.repeat, lambda: run_morolab(starts, goals))
    rows.append(("morolab ptp() + schedule(), per move", t))
    t = best_of(args.repeat, lambda: run_kernel(starts, goals))
    rows.append(("morolab vectorised kernel (coefficients + slot velocities)", t))
    try:
        from roboticstoolbox import jtraj
    except ImportError:
        jtraj = None
    if jtraj is not None:
        t = best_of(args.repeat, lambda: run_jtraj(jtraj, starts, goals))
        rows.append(("Robotics Toolbox jtraj(), per move", t))

    print(f"{n} synchronised 3-joint segments, {SLOTS} slots each, best of {args.repeat}")
    print(f"{'':60} {'seconds':>9} {'segments/s':>12}")
    for name, seconds in rows:
        print(f"{name:60} {seconds:9.4f} {n / seconds:12,.0f}")
    if jtraj is None:
        print("Robotics Toolbox for Python: not installed (pip install -e '.[bench]' to compare)")


if __name__ == "__main__":
    main()
