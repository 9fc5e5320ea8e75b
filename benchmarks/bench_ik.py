"""Inverse kinematics throughput of every morobot, vectorised over many poses.

For each robot: 100,000 random in-limit joint configurations, their poses by FK, then one
robot.ik(poses) call (with the library's branch choice and the limit checks). Prints poses per
second, and the worst round-trip error fk(ik(p)) - p as a sanity check.

Run: python benchmarks/bench_ik.py [--poses N] [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import morolab as ml


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--poses", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    print(f"IK of {args.poses:,} poses per robot in one call, best of {args.repeat}")
    print(f"{'robot':12} {'seconds':>9} {'poses/s':>12} {'max |fk(ik(p)) - p| [mm]':>26}")
    for name in ml.ROBOTS:
        robot = ml.robot(name)
        poses = robot.fk(robot.sample_joints(args.poses, seed=7))
        best = np.inf
        for _ in range(args.repeat):
            t = time.perf_counter()
            q = robot.ik(poses)
            best = min(best, time.perf_counter() - t)
        err = np.abs(robot.fk(q) - poses)
        if robot.pose_units[-1] == "°":
            err[:, -1] = 0.0  # a rotation, compared in degrees elsewhere
        print(f"{name:12} {best:9.4f} {args.poses / best:12,.0f} {err.max():26.2e}")


if __name__ == "__main__":
    main()
