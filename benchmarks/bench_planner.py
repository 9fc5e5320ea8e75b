"""Plan and sample 10,000 synchronised 3-joint segments; print segments per second.

Rows:
- morolab ptp() + schedule(): the full pipeline a lesson runs per move (validation, eq 16,
  boundary speeds, exact peak-velocity check against the servo, k = 10 slots, the floor, PWM).
- morolab ptp_many(): the same pipeline, the same results, for all moves in one call (cubic,
  and quintic).
- morolab vectorised kernel: the same synchronised cubic segments through
  cubic_coefficients() and evaluate() on (10000, 3) arrays at once (coefficients and the
  velocities at the slot midpoints, no floor or PWM).
- Robotics Toolbox for Python jtraj(): one quintic per segment with the same start/goal,
  end velocities and sample times (positions, velocities, accelerations; no floor, no PWM),
  when roboticstoolbox-python is installed (pip install -e '.[bench]').
- Ruckig calculate(): a time-synchronised, jerk-limited 3-DoF move with the same start/goal and
  end velocities (the servo's top speed as its velocity limit; no floor, no PWM), alone and
  with the 10 slot-midpoint samples read back by at_time(), when ruckig is installed.

The per-segment figures and the ratios of ptp_many() to the peers come last.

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


def run_ruckig(ruckig, starts, goals, samples: bool):
    dof = starts.shape[1]
    otg = ruckig.Ruckig(dof)
    inp = ruckig.InputParameter(dof)
    out = ruckig.Trajectory(dof)
    v_b = ml.PAPER.v_min - ml.BOUNDARY_MARGIN
    inp.max_velocity = [ml.PAPER.v_max] * dof
    inp.max_acceleration = [2000.0] * dof  # °/s², about what the simulated servo reaches
    inp.max_jerk = [50000.0] * dof
    inp.current_acceleration = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    for q0, q1 in zip(starts, goals):
        v = (np.sign(q1 - q0) * v_b).tolist()
        inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
        inp.current_velocity, inp.target_velocity = v, v
        otg.calculate(inp, out)
        if samples:
            step = out.duration / SLOTS
            for k in range(SLOTS):
                out.at_time((k + 0.5) * step)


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
    batch = {}
    for profile in ("cubic", "quintic"):
        t = best_of(args.repeat, lambda: ml.ptp_many(starts, goals, profile=profile, slots=SLOTS))
        rows.append((f"morolab ptp_many() {profile}, one call (+ schedule, PWM)", t))
        batch[profile] = t
    t = best_of(args.repeat, lambda: run_kernel(starts, goals))
    rows.append(("morolab vectorised kernel (coefficients + slot velocities)", t))
    try:
        from roboticstoolbox import jtraj
    except ImportError:
        jtraj = None
    peers = {}
    if jtraj is not None:
        t = best_of(args.repeat, lambda: run_jtraj(jtraj, starts, goals))
        rows.append(("Robotics Toolbox jtraj(), per move", t))
        peers["jtraj"] = t
    try:
        import ruckig
    except ImportError:
        ruckig = None
    if ruckig is not None:
        t = best_of(args.repeat, lambda: run_ruckig(ruckig, starts, goals, samples=False))
        rows.append(("Ruckig calculate(), per move", t))
        peers["Ruckig calculate()"] = t
        t = best_of(args.repeat, lambda: run_ruckig(ruckig, starts, goals, samples=True))
        rows.append((f"Ruckig calculate() + {SLOTS} at_time(), per move", t))
        peers[f"Ruckig calculate() + {SLOTS} samples"] = t

    print(f"{n} synchronised 3-joint segments, {SLOTS} slots each, best of {args.repeat}")
    print(f"{'':60} {'seconds':>9} {'segments/s':>12} {'µs/segment':>11}")
    for name, seconds in rows:
        print(f"{name:60} {seconds:9.4f} {n / seconds:12,.0f} {seconds / n * 1e6:11.2f}")
    for peer, seconds in peers.items():
        for profile, mine in batch.items():
            print(f"ptp_many() {profile} is {seconds / mine:6.1f}x faster per segment than {peer}")
    if jtraj is None:
        print("Robotics Toolbox for Python: not installed (pip install -e '.[bench]' to compare)")
    if ruckig is None:
        print("Ruckig: not installed (pip install -e '.[bench]' to compare)")


if __name__ == "__main__":
    main()
