"""Grading a class: the submissions graded N at a time, each CSV row written as its notebook
finishes, a progress line per notebook. A broken notebook, or one that is not read, is a row with
0 and a reason; a row that cannot be written is written with the reason instead; the batch always
finishes."""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from .assignments import Assignment, load_assignment
from .builds import build_package
from .exercises import EXERCISES
from .grader import grade_notebook, resolve_assignment
from .hand_ins import HandInError, Submission, printable, read_hand_in
from .manual import apply_manual
from .reading import read
from .reports import csv_row, open_csv, totals, unwritten_row

__all__ = ["grade_class", "assignments_of"]


def _failed_row(sub: Submission, problem: str) -> dict:
    return {"notebook": printable(sub.path), "student": sub.student,
            "assignment": printable(sub.hint) if sub.hint else None, "score": 0.0, "possible": 0.0, "manual": 0.0,
            "exercises": [], "flags": list(sub.flags), "hashes": {}, "answers": {}, "protections_off": [],
            "problems": [printable(problem)[:300]], "hidden_problems": [], "notes": []}


def _grade_one(sub: Submission, options: dict) -> dict:
    if sub.problem:
        return _failed_row(sub, sub.problem)
    try:
        result = grade_notebook(sub.path, student=sub.student, hint=sub.hint, **options)
    except Exception as err:  # the grader's own failure: still a row, with the reason
        return _failed_row(sub, f"the grader failed on this notebook: {type(err).__name__}: {err}")
    result["flags"] = list(sub.flags) + result["flags"]
    return result


def assignments_of(subs, chosen=None, assignments=None, timeout: float = 300.0, jobs: int = 1) -> list:
    """The assignment each readable submission is graded as (None where none fits): ``chosen``
    (the instructor's), else its nbgrader folder's without reading it, else the one
    :func:`~morolab.grading.grader.resolve_assignment` finds, each hand-in read in the grader's
    reading process (never parsed here), ``jobs`` at a time, each within ``timeout``."""
    if chosen is not None:
        return [chosen if isinstance(chosen, Assignment) else load_assignment(chosen)] * len(subs)

    def one(sub):
        a, _ = resolve_assignment({}, sub.path, hint=sub.hint, assignments=assignments)
        if sub.hint is not None and a is not None:
            return a
        got: dict = {}
        try:
            if not sub.problem:
                got = read(read_hand_in(sub.path), seconds=min(30.0, timeout))
        except HandInError:  # unreadable: its own row says why
            pass
        return resolve_assignment(got if not got.get("problem") else {}, sub.path, hint=sub.hint,
                                  assignments=assignments)[0]

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:  # each read is a process of its own
        return list(pool.map(one, subs))


def _columns(assignments) -> list[str]:
    keys: list[str] = []
    for a in assignments:
        keys += [k for k in (a.keys if a else []) if k not in keys]
    return keys or list(EXERCISES)


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


def _progress_line(result: dict, done: int, total: int, elapsed: float) -> str:
    """One line of the progress bar: counts, time spent and left, and the notebook's score."""
    left = elapsed / done * (total - done)
    width = 20
    bar = "#" * round(width * done / total)
    problems = result["problems"] + result.get("hidden_problems", [])
    score, possible = totals(result)
    trouble = f"  ({len(problems)} problem{'s' * (len(problems) != 1)})" if problems else ""
    return printable(f"[{bar:<{width}}] {done}/{total}  {_clock(elapsed)} elapsed, ~{_clock(left)} left  "
                     f"{result['student']} ({result.get('assignment') or '?'}): "
                     f"{score:g} / {possible:g}{trouble}")


def _longest_first(assignments) -> list[int]:
    """The order to start the hand-ins in: the longest expected first (by the time their
    exercises may take), so that no long one starts last while the other processes sit idle."""
    def may_take(i: int) -> float:
        a = assignments[i]
        return 0.0 if a is None else sum(item.exercise.timeout for item in a.items)

    return sorted(range(len(assignments)), key=lambda i: -may_take(i))


def _run_pool(subs, jobs: int, options: dict, finished, order=None) -> None:
    """Grade ``subs`` in ``jobs`` processes (started in ``order``, default: as given), calling
    ``finished(i, result)`` as each is done; a grading process that died (the machine's OOM
    killer) has its notebooks graded again here."""
    if jobs == 1 or len(subs) == 1:
        for i, sub in enumerate(subs):
            finished(i, _grade_one(sub, options))
        return
    lost = []
    with ProcessPoolExecutor(max_workers=min(jobs, len(subs))) as pool:
        futures = {pool.submit(_grade_one, subs[i], options): i for i in (order or range(len(subs)))}
        for future in as_completed(futures):
            i = futures[future]
            try:
                result = future.result()
            except BrokenProcessPool:
                lost.append(i)
                continue
            except Exception as err:
                result = _failed_row(subs[i], f"the grader failed on this notebook: {type(err).__name__}: {err}")
            finished(i, result)
    for i in sorted(lost):
        finished(i, _grade_one(subs[i], options))


def grade_class(subs, *, jobs: int | None = None, csv_path=None, progress=sys.stderr, missing=(), manual=None,
                **options) -> list[dict]:
    """Grade ``subs`` with ``jobs`` notebooks at a time (default: the cores), writing each CSV
    row as it finishes and a progress line per notebook to ``progress``; returns the results in
    the order given. ``manual`` holds the points given by hand (from
    :func:`~morolab.grading.manual.read_manual`, checked), added to each result as it finishes.
    ``options`` go to :func:`~morolab.grading.grader.grade_notebook`."""
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    assignments = assignments_of(subs, options.get("assignment"), options.get("assignments"),
                                 options.get("timeout", 300.0), jobs)
    keys = _columns(assignments)
    results: list[dict | None] = [None] * len(subs)
    builds = Path(tempfile.mkdtemp(prefix="morolab-builds-"))
    os.chmod(builds, 0o755)
    options = {**options, "builds": builds}
    out, writer = None, None
    started, done = time.monotonic(), [0]

    def finished(i: int, result: dict) -> None:
        if manual:
            apply_manual([result], manual)
        results[i] = result
        done[0] += 1
        if writer is not None:
            try:
                writer.writerow(csv_row(result, keys))
            except Exception as err:  # this row's own trouble: its place says why, the batch goes on
                writer.writerow(unwritten_row(subs[i], keys, err))
            out.flush()
        if progress is not None:
            try:
                line = _progress_line(result, done[0], len(subs), time.monotonic() - started)
            except Exception as err:
                line = printable(f"{done[0]}/{len(subs)}  {subs[i].student}: its line could not be shown ({err})")
            print(line, file=progress, flush=True)

    try:
        out, writer = open_csv(csv_path, keys, options.get("assignment"), missing)
        for a in {a.name: a for a in assignments if a is not None}.values():  # each build once, before the pool
            build_package([i.exercise for i in a.items], builds)
        _run_pool(subs, jobs, options, finished, _longest_first(assignments))
    finally:
        if out is not None:
            out.close()
        shutil.rmtree(builds, ignore_errors=True)
    return results  # type: ignore[return-value]
