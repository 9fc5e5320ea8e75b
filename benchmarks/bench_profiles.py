"""The profiles compared on the same motors: lesson 5's nine point-to-point moves of the RRR
SCARA (from its home pose) planned with each profile, scheduled with k = 10 slots under the same
floor and PWM, and played open loop on --seeds sets of simulated motors (100 by default; at
least 10) with ``ml.compare_profiles`` (the batch simulator), and again on --perturbed sets of a
perturbed model (every servo parameter within ±25 %, bench_control.py's); then three
continuous moves through via points, the paper's eq 18-19 against the spline's C2 via
velocities.

Rows: the paper's cubic and quintic, the trapezoid (its textbook cruise of 1.5, and 1.1), the
jerk-limited S-curve, and, when ruckig is installed (pip install -e '.[peers]'), Ruckig's
time-optimal jerk-limited move with the same start, goal, boundary speeds and the servo's top
speed. Columns: the plans' mean duration and peak joint speed, the final TCP error over every
move and motor set (median, 90th percentile, worst), the TCP's peak jerk as played (median),
and the runs with stop-and-go. The same table is lesson 11's; the README quotes it.

Run: python benchmarks/bench_profiles.py [--seeds N] [--slots K] [--perturbed N]
"""

from __future__ import annotations

import argparse
import time

import morolab as ml

import bench_control

#: Lesson 5's nine moves (goals in joint angles, °), each from the RRR SCARA's home pose.
MOVES = [(53, 18, 30), (60, 20, -45), (-70, 25, 40), (45, -15, -60), (-50, -20, 75),
         (80, 30, -20), (-65, 22, -50), (40, -14, 50), (-55, -18, -35)]
#: Continuous moves through via points (joint angles, °), each from home.
VIA_MOVES = [
    [(0, 0, 0), (30, 10, 20), (55, 25, 45), (80, 35, 60)],
    [(0, 0, 0), (-20, 15, 30), (-45, 30, 50), (-60, 40, 80)],
    [(0, 0, 0), (25, -10, -20), (45, -25, -50), (70, -35, -70)],
]
PROFILES = ["cubic", "quintic", "trapezoid", ml.profile("trapezoid", cruise=1.1), "scurve"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=100, help="motor sets each move is played on (at least 10)")
    parser.add_argument("--slots", type=int, default=10, help="commands per segment, k")
    parser.add_argument("--perturbed", type=int, default=20,
                        help="perturbed motor sets (a model with other parameters)")
    args = parser.parse_args()
    if args.seeds < 10:
        parser.error("--seeds must be at least 10: the comparison is over the spread of the motors")
    seeds = range(args.seeds)
    if not ml.peers.ruckig_available():
        print("Ruckig: not installed (pip install -e '.[peers]' to compare)")
    t = time.perf_counter()
    ptp = ml.compare_profiles(MOVES, PROFILES, seeds=seeds, slots=args.slots)
    elapsed = time.perf_counter() - t
    print(f"\n{len(MOVES)} point-to-point moves of the RRR SCARA x {args.seeds} motor sets, k = {args.slots}, "
          f"open loop ({ptp.final_tcp_error_mm.size} runs in {elapsed:.1f} s):")
    print(ptp.table())
    rows = {row["profile"]: row for row in ptp.summary()}
    if "ruckig" in rows:
        print(f"Ruckig's moves take {rows['ruckig']['duration_s']:.2f} s against the planner's "
              f"{rows['cubic']['duration_s']:.2f} s, at {rows['ruckig']['peak_speed']:.0f} °/s peaks")
    best = min(rows.values(), key=lambda r: r["worst_mm"])
    print(f"smallest worst error: {best['profile']} ({best['worst_mm']:.2f} mm, "
          f"the cubic's {rows['cubic']['worst_mm']:.2f} mm)")
    sets = [bench_control.perturbed_servos(i) for i in range(args.perturbed)]
    odd = ml.compare_profiles(MOVES, PROFILES, servo_sets=sets, slots=args.slots)
    print(f"\nthe same on {len(sets)} perturbed motor sets (every servo parameter within ±25 % of the defaults, "
          "bench_control.py):")
    print(odd.table())
    via = ml.compare_profiles(VIA_MOVES, ["cubic", "spline", "scurve"], seeds=seeds, slots=args.slots, ruckig=False)
    print(f"\n{len(VIA_MOVES)} continuous moves through via points x {args.seeds} motor sets, k = {args.slots}:")
    print(via.table())
    for note in ptp.notes + via.notes:
        print(f"note: {note}")


if __name__ == "__main__":
    main()
