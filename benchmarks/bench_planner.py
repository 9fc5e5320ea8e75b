"""Plan and sample 10,000 synchronised 3-joint segments; print segments per second, on two
workloads in the same run.

Workloads:
- filtered: random moves inside the RRR SCARA's limits chosen so that the paper's servo plays
  every one (each joint moves at least 5°, at most 60°, the joints' distances within a ratio of
  8): nothing is refused, nothing is held.
- unfiltered: start and goal uniform in [-90, 90]° per joint, as an ordinary workload has them:
  about one move in ten is refused for speed (its shortest joint sets a time the longest cannot
  make), about one in thirty holds a joint that moves less than a degree.

Rows, for each workload:
- morolab ptp() + schedule(): the full pipeline a lesson runs per move (validation, eq 16,
  boundary speeds, exact peak-velocity check against the servo, k = 10 slots, the floor, PWM);
  a refused move raises its error, which the loop catches.
- morolab ptp_many(): the same pipeline, the same results (refusals marked per move, their
  reasons worded when read), for all moves in one call (cubic, and quintic).
- morolab vectorised kernel (filtered workload only, where no joint is held): the same
  synchronised cubic segments through cubic_coefficients() and evaluate() on (10000, 3) arrays
  at once (coefficients and the velocities at the slot midpoints, no floor or PWM).
- Robotics Toolbox for Python jtraj(): one quintic per segment with the same start and goal
  (a held joint stays at its start), end velocities and sample times as the planner's
  (positions, velocities, accelerations; no floor, no PWM, nothing refused), when
  roboticstoolbox-python is installed (pip install -e '.[bench]').
- Ruckig calculate(): a time-synchronised, jerk-limited 3-DoF move with the same start, goal
  and end velocities (the servo's top speed as its velocity limit; no floor, no PWM), alone
  and with the 10 slot-midpoint samples read back by at_time(), when ruckig is installed.

The peers' inputs are worked out before the clock starts (Python lists, per move), so their
rows time the peer's own call; a move in which no joint moves (none in either workload) is left
out of theirs. Every row is timed as the best of --repeat runs, each at least 0.2 s long (a
fast call is repeated within a run and its time divided), so a fast row and a slow one see the
machine's load alike. Per-segment figures come last, with the ratios of ptp_many() to the peers.

Run: python benchmarks/bench_planner.py [--segments N] [--repeat R]
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np

import morolab as ml

SLOTS = 10
#: The shortest run a row is timed over (s).
RUN_SECONDS = 0.2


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


def unfiltered(n: int, seed: int = 2023):
    """Start and goal uniform in [-90, 90]° per joint: every move, refused or held, is kept."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-90, 90, (n, 3)), rng.uniform(-90, 90, (n, 3))


def best_of(repeat: int, fn) -> float:
    """The shortest time (s) of one call of ``fn``, over ``repeat`` runs of at least RUN_SECONDS."""
    times = []
    for _ in range(repeat):
        calls, t = 0, time.perf_counter()
        while True:
            fn()
            calls += 1
            elapsed = time.perf_counter() - t
            if elapsed >= RUN_SECONDS:
                break
        times.append(elapsed / calls)
    return min(times)


def run_morolab(starts, goals, refused: tuple = ()):
    """ptp() + schedule() move by move; the errors in ``refused`` (the unfiltered workload's
    refusals, the single call's way to say so) are caught, any other is raised."""
    for q0, q1 in zip(starts, goals):
        try:
            ml.schedule(ml.ptp(q0, q1), SLOTS)
        except refused:
            pass


def run_kernel(starts, goals):
    t1 = np.min(np.abs(goals - starts) / ml.PAPER.v_min, axis=1)[:, None]  # eq 16
    v = np.sign(goals - starts) * (ml.PAPER.v_min - ml.BOUNDARY_MARGIN)
    c = ml.cubic_coefficients(starts, goals, v, v, t1)  # (n, 3, 4)
    slot_t = (np.arange(SLOTS) + 0.5) / SLOTS  # (k,) fractions of t1
    # velocity at every slot midpoint of every segment: evaluate per segment's own time scale
    tau = (slot_t[:, None] * t1[:, 0][None, :])[..., None]  # (k, n, 1)
    return ml.evaluate(c, tau, 1, outer=False)  # (k, n, 3)


def peer_moves(starts, goals) -> list[tuple[list, list, list, float]]:
    """Each move as the peers get it: start, goal (a held joint at its start) and end velocities
    as lists, and the planner's travel time t1,max (eq 16 over the joints that move)."""
    plan = ml.ptp_many(starts, goals, slots=1)
    keep = np.isfinite(plan.t1_max)
    return [(a.tolist(), b.tolist(), v.tolist(), float(t)) for a, b, v, t in
            zip(plan.start[keep], plan.goal[keep], plan.v0[keep], plan.t1_max[keep])]


def run_jtraj(jtraj, moves):
    for q0, q1, v, t1 in moves:
        jtraj(q0, q1, (np.arange(SLOTS) + 0.5) * t1 / SLOTS, v, v)


def run_ruckig(ruckig, moves, samples: bool):
    dof = len(moves[0][0])
    otg = ruckig.Ruckig(dof)
    inp = ruckig.InputParameter(dof)
    out = ruckig.Trajectory(dof)
    inp.max_velocity = [ml.PAPER.v_max] * dof
    inp.max_acceleration = [2000.0] * dof  # °/s², about what the simulated servo reaches
    inp.max_jerk = [50000.0] * dof
    inp.current_acceleration = [0.0] * dof
    inp.target_acceleration = [0.0] * dof
    for q0, q1, v, _ in moves:
        inp.current_position, inp.target_position = q0, q1
        inp.current_velocity, inp.target_velocity = v, v
        otg.calculate(inp, out)
        if samples:
            step = out.duration / SLOTS
            for k in range(SLOTS):
                out.at_time((k + 0.5) * step)


def measure(name: str, starts, goals, repeat: int, peers: dict) -> tuple[list, dict, dict]:
    """The rows of one workload: (label, seconds) each, and ptp_many's and the peers' times."""
    rows, batch, theirs = [], {}, {}
    refusals = () if name == "filtered" else (ml.MotorLimitError, ml.NoMotionError)
    rows.append(("morolab ptp() + schedule(), per move", best_of(repeat, lambda: run_morolab(starts, goals, refusals))))
    for profile in ("cubic", "quintic"):
        t = best_of(repeat, lambda: ml.ptp_many(starts, goals, profile=profile, slots=SLOTS))
        rows.append((f"morolab ptp_many() {profile}, one call (+ schedule, PWM)", t))
        batch[profile] = t
    if name == "filtered":
        rows.append(("morolab vectorised kernel (coefficients + slot velocities)",
                     best_of(repeat, lambda: run_kernel(starts, goals))))
    moves = peer_moves(starts, goals)
    if "jtraj" in peers:
        t = best_of(repeat, lambda: run_jtraj(peers["jtraj"], moves))
        rows.append(("Robotics Toolbox jtraj(), per move", t))
        theirs["jtraj"] = t
    if "ruckig" in peers:
        t = best_of(repeat, lambda: run_ruckig(peers["ruckig"], moves, samples=False))
        rows.append(("Ruckig calculate(), per move", t))
        theirs["Ruckig calculate()"] = t
        t = best_of(repeat, lambda: run_ruckig(peers["ruckig"], moves, samples=True))
        rows.append((f"Ruckig calculate() + {SLOTS} at_time(), per move", t))
        theirs[f"Ruckig calculate() + {SLOTS} samples"] = t
    return rows, batch, theirs


def report(name: str, starts, goals, rows, batch, theirs, n: int, repeat: int) -> None:
    plan = ml.ptp_many(starts, goals, slots=SLOTS)
    refused = {}
    for error in plan.errors:
        if error is not None:
            refused[error.__name__] = refused.get(error.__name__, 0) + 1
    held = sum(1 for notes in plan.notes if notes)
    print(f"\n{name} workload: {n} synchronised 3-joint segments, {SLOTS} slots each, best of {repeat}; "
          f"cubic: {n - len(plan.refused)} planned, refused {refused or 'none'}, {held} with a joint held")
    print(f"{'':60} {'seconds':>9} {'segments/s':>12} {'µs/segment':>11}")
    for label, seconds in rows:
        print(f"{label:60} {seconds:9.4f} {n / seconds:12,.0f} {seconds / n * 1e6:11.2f}")
    for peer, seconds in theirs.items():
        for profile, mine in batch.items():
            print(f"{name}: ptp_many() {profile} is {seconds / mine:6.1f}x faster per segment than {peer}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=10_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    warnings.simplefilter("ignore", ml.SmallMoveWarning)
    peers = {}
    try:
        from roboticstoolbox import jtraj

        peers["jtraj"] = jtraj
    except ImportError:
        print("Robotics Toolbox for Python: not installed (pip install -e '.[bench]' to compare)")
    try:
        import ruckig

        peers["ruckig"] = ruckig
    except ImportError:
        print("Ruckig: not installed (pip install -e '.[bench]' to compare)")
    n = args.segments
    for name, make in (("filtered", workload), ("unfiltered", unfiltered)):
        starts, goals = make(n)
        rows, batch, theirs = measure(name, starts, goals, args.repeat, peers)
        report(name, starts, goals, rows, batch, theirs, n, args.repeat)


if __name__ == "__main__":
    main()
