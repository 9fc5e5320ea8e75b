"""Grading a class: 40 submissions graded by the real ``morolab grade`` command with ``-j 1`` and
``-j 2``; prints the wall time, seconds per notebook and the speed-up.

The class cycles through every exercise set (or those of ``--sets``): each set's solution, its
blank student copy, and (for E1) a notebook with an endless loop and one that kills its own
process, so the figures include the sandbox restarts an instructor meets in a real batch.

Run: python benchmarks/bench_grade.py [--count 40] [--jobs 1 2] [--sets E1 E2 ...]
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]


def write_class(folder: Path, count: int, sets=None) -> list[Path]:
    """``count`` submissions in ``folder``, cycling through solutions, blanks and troublemakers
    (of the exercise sets named in ``sets``, or all)."""
    kinds = []
    for solution in sorted((ROOT / "solutions").glob("*.ipynb")):
        if sets and solution.stem.split("_")[0] not in sets:
            continue
        kinds.append(nbformat.read(solution, as_version=4))
        kinds.append(nbformat.read(ROOT / "exercises" / solution.name, as_version=4))
    for trouble in ("while True:\n    pass", "import os\nos._exit(0)"):
        nb = nbformat.read(ROOT / "solutions" / "E1_profiles_and_time.ipynb", as_version=4)
        nb.cells.insert(2, nbformat.v4.new_code_cell(trouble))
        kinds.append(nb)
    paths = []
    for i in range(count):
        path = folder / f"student{i:03d}.ipynb"
        nbformat.write(kinds[i % len(kinds)], path)
        paths.append(path)
    return paths


def grade(folder: Path, jobs: int, out: Path) -> float:
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "morolab", "grade", str(folder), "--csv", str(out), "-j", str(jobs), "--quiet",
         "--seed", "1", "--cell-timeout", "3"],
        capture_output=True, text=True,
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"morolab grade failed:\n{proc.stderr}")
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--sets", nargs="+", default=None, metavar="E1", help="only these exercise sets")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "submissions"
        folder.mkdir()
        write_class(folder, args.count, args.sets)
        which = ", ".join(args.sets) if args.sets else "every set"
        print(f"{args.count} submissions of {which} (solutions, blanks, a loop, a self-kill), morolab grade -j N:")
        print(f"{'jobs':>5} {'wall s':>8} {'s / notebook':>13} {'speed-up':>9}")
        first = None
        for jobs in args.jobs:
            out = Path(tmp) / f"grades-{jobs}.csv"
            wall = grade(folder, jobs, out)
            rows = list(csv.DictReader(out.open(encoding="utf-8")))
            assert len(rows) == args.count, f"{len(rows)} rows for {args.count} notebooks"
            first = first or wall
            print(f"{jobs:>5} {wall:>8.1f} {wall / args.count:>13.2f} {first / wall:>8.2f}x")


if __name__ == "__main__":
    main()
