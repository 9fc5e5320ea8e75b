"""Grading a class: 40 submissions graded by the real ``morolab grade`` command with ``-j 1`` and
``-j 2``; prints the wall time, seconds per notebook and the speed-up.

The class cycles through every exercise set (or those of ``--sets``): each set's solution, its
blank student copy, and (for E1) a notebook with an endless loop and one that kills its own
process, so the figures include the sandbox restarts an instructor meets in a real batch.

Run: python benchmarks/bench_grade.py [--count 40] [--jobs 1 2] [--sets E1 E2 ...] [--repeat 5]
                                      [--against DIR]

``--repeat N`` grades the class N times per ``-j`` and prints the median and the fastest wall time
(one run on a shared machine varies by 10 % or more). ``--against DIR`` grades the same kind of
class with another copy of the project (a checkout of an earlier commit with its own ``.venv``),
its runs taking turns with ours so that the machine's drift falls on both, and prints how much
slower or faster this copy is.
"""

from __future__ import annotations

import argparse
import csv
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parents[1]


def write_class(folder: Path, count: int, sets=None, root: Path = ROOT) -> list[Path]:
    """``count`` submissions in ``folder``, cycling through solutions, blanks and troublemakers
    (of the exercise sets named in ``sets``, or all) of the project at ``root``."""
    kinds = []
    for solution in sorted((root / "solutions").glob("*.ipynb")):
        if sets and solution.stem.split("_")[0] not in sets:
            continue
        kinds.append(nbformat.read(solution, as_version=4))
        kinds.append(nbformat.read(root / "exercises" / solution.name, as_version=4))
    for trouble in ("while True:\n    pass", "import os\nos._exit(0)"):
        nb = nbformat.read(root / "solutions" / "E1_profiles_and_time.ipynb", as_version=4)
        nb.cells.insert(2, nbformat.v4.new_code_cell(trouble))
        kinds.append(nb)
    paths = []
    for i in range(count):
        path = folder / f"student{i:03d}.ipynb"
        nbformat.write(kinds[i % len(kinds)], path)
        paths.append(path)
    return paths


def grade(folder: Path, jobs: int, out: Path, python: str = sys.executable, root: Path = ROOT) -> float:
    start = time.perf_counter()
    proc = subprocess.run(
        [python, "-m", "morolab", "grade", str(folder), "--csv", str(out), "-j", str(jobs), "--quiet",
         "--seed", "1", "--cell-timeout", "3"],
        capture_output=True, text=True, cwd=root,
    )
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise SystemExit(f"morolab grade failed:\n{proc.stderr}")
    return wall


def graded(folder: Path, count: int, jobs: int, out: Path, python: str, root: Path) -> float:
    wall = grade(folder, jobs, out, python, root)
    rows = list(csv.DictReader(out.open(encoding="utf-8")))
    assert len(rows) == count, f"{len(rows)} rows for {count} notebooks"
    return wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--count", type=int, default=40)
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--sets", nargs="+", default=None, metavar="E1", help="only these exercise sets")
    parser.add_argument("--repeat", type=int, default=1, help="runs per -j (the median and the fastest are printed)")
    parser.add_argument("--against", type=Path, default=None, metavar="DIR",
                        help="another copy of the project (with its .venv) graded in turn with this one")
    args = parser.parse_args()
    if args.repeat < 1:
        parser.error("--repeat takes a number of runs, 1 or more")
    copies = [("this copy", sys.executable, ROOT)]
    if args.against is not None:
        other = args.against.resolve()
        python = other / ".venv" / "bin" / "python"
        if not (other / "solutions").is_dir() or not python.exists():
            parser.error(f"--against {args.against}: expected a copy of the project with solutions/ and .venv/bin/python")
        copies.append((f"{other.name}", str(python), other))
    with tempfile.TemporaryDirectory() as tmp:
        folders = []
        for n, (_, _, root) in enumerate(copies):
            folder = Path(tmp) / f"submissions-{n}"
            folder.mkdir()
            write_class(folder, args.count, args.sets, root)
            folders.append(folder)
        which = ", ".join(args.sets) if args.sets else "every set"
        print(f"{args.count} submissions of {which} (solutions, blanks, a loop, a self-kill), morolab grade -j N, "
              f"{args.repeat} run(s) each, load average {os.getloadavg()[0]:.1f} at the start:")
        print(f"{'copy':>12} {'jobs':>5} {'median s':>9} {'fastest s':>10} {'s / notebook':>13} {'speed-up':>9}")
        walls = {}
        for jobs in args.jobs:
            for _ in range(args.repeat):  # the copies take turns, so that drift falls on each
                for n, (_, python, root) in enumerate(copies):
                    out = Path(tmp) / f"grades-{n}-{jobs}.csv"
                    walls.setdefault((n, jobs), []).append(graded(folders[n], args.count, jobs, out, python, root))
        for n, (name, _, _) in enumerate(copies):
            first = statistics.median(walls[(n, args.jobs[0])])
            for jobs in args.jobs:
                median = statistics.median(walls[(n, jobs)])
                print(f"{name:>12} {jobs:>5} {median:>9.1f} {min(walls[(n, jobs)]):>10.1f} "
                      f"{median / args.count:>13.2f} {first / median:>8.2f}x")
        if len(copies) == 2:
            for jobs in args.jobs:
                ratio = statistics.median(walls[(0, jobs)]) / statistics.median(walls[(1, jobs)])
                print(f"-j {jobs}: this copy takes {ratio:.2f}x the time of {copies[1][0]} (median against median)")
        print(f"load average {os.getloadavg()[0]:.1f} at the end")


if __name__ == "__main__":
    main()
