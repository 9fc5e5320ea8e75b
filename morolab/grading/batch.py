"""Grading a class: find the submissions (nbgrader's exchange layout or a flat folder with a
roster), grade them N at a time, write each CSV row as it finishes, then feedback files and a
class summary. A broken notebook is a row with 0 and a reason; the batch always finishes."""

from __future__ import annotations

import csv
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path

from ..errors import InvalidInputError
from .assignments import ASSIGNMENTS
from .exercises import EXERCISES
from .grader import grade_notebook, resolve_assignment

__all__ = ["Submission", "find_submissions", "grade_class", "write_feedback", "write_summary", "identical_answers"]


@dataclass(frozen=True)
class Submission:
    path: Path
    student: str
    hint: str | None = None  # an assignment name from the folder layout


def _notebooks(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)


def read_roster(path) -> dict[str, str]:
    """A roster CSV: a ``student`` (or ``id``) column and a ``notebook`` (or ``file``) column
    giving each student's file name. Returns file name -> student id."""
    path = Path(path)
    try:
        rows = list(csv.DictReader(path.open(encoding="utf-8-sig")))
    except OSError as err:
        raise InvalidInputError(f"cannot read the roster {path}: {err}") from None
    if not rows:
        raise InvalidInputError(f"the roster {path} is empty: give a header row 'student,notebook' and one row per student.")
    cols = {c.strip().lower(): c for c in rows[0] if c}
    sid = cols.get("student") or cols.get("id") or cols.get("student_id")
    nb = cols.get("notebook") or cols.get("file")
    if not sid or not nb:
        raise InvalidInputError(f"the roster {path} needs columns 'student' and 'notebook' (found {', '.join(rows[0])}).")
    return {Path(r[nb].strip()).name: r[sid].strip() for r in rows if r.get(nb) and r.get(sid)}


def find_submissions(paths, *, roster=None) -> tuple[list[Submission], list[str]]:
    """The submissions under ``paths`` (files or folders) and the roster's students who handed
    nothing in. A folder holding ``submitted/`` or ``<student>/<assignment>/*.ipynb`` is read as
    nbgrader's layout (student and assignment from the folders); any other folder is flat (the
    student from the roster, else the file name)."""
    names = read_roster(roster) if roster else {}
    found: list[Submission] = []
    for raw in paths:
        p = Path(raw)
        if p.is_file():
            found.append(Submission(p, names.get(p.name, p.stem)))
            continue
        if not p.is_dir():
            raise InvalidInputError(f"no notebook or folder at {raw}.")
        root = p / "submitted" if (p / "submitted").is_dir() else p
        nested = [q for q in _notebooks(root) if len(q.relative_to(root).parts) == 3]
        if nested:
            for q in nested:
                student, assignment, _ = q.relative_to(root).parts
                found.append(Submission(q, student, assignment))
        else:
            for q in _notebooks(root):
                if q.parent == root:
                    found.append(Submission(q, names.get(q.name, q.stem)))
    seen = {s.path.name for s in found}
    missing = sorted(sid for name, sid in names.items() if name not in seen)
    return found, missing


def _failed_row(sub: Submission, err: BaseException) -> dict:
    return {"notebook": str(sub.path), "student": sub.student, "assignment": sub.hint, "score": 0.0, "possible": 0.0,
            "manual": 0.0, "exercises": [], "flags": [], "hashes": {}, "answers": {}, "protections_off": [],
            "problems": [f"the grader failed on this notebook: {type(err).__name__}: {err}"[:300]]}


def _grade_one(sub: Submission, options: dict) -> dict:
    try:
        return grade_notebook(sub.path, student=sub.student, hint=sub.hint, **options)
    except Exception as err:  # the grader's own failure: still a row, with the reason
        return _failed_row(sub, err)


def _columns(subs, options) -> list[str]:
    keys: list[str] = []
    chosen = options.get("assignment")
    for sub in subs:
        try:
            nb = json.loads(sub.path.read_text(encoding="utf-8"))
            a, _ = resolve_assignment(nb if isinstance(nb, dict) else {}, sub.path, assignment=chosen, hint=sub.hint)
        except Exception:
            a = None
        for key in (a.keys if a else []):
            if key not in keys:
                keys.append(key)
    return keys or list(EXERCISES)


def _row(result: dict, keys: list[str]) -> list:
    earned = {e["key"]: ("manual" if e.get("kind") == "manual" else min(e["earned"], e["points"])) for e in result["exercises"]}
    return [result["student"], result.get("assignment") or "", result["score"], result["possible"],
            *(earned.get(k, "") for k in keys), result.get("manual", 0),
            "; ".join(result.get("flags", [])), "; ".join(result.get("problems", [])), result["notebook"]]


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


def _open_csv(csv_path, keys, options: dict, missing):
    """The CSV file and its writer (None, None without a path), with its header and a row for each
    student who handed nothing in."""
    if not csv_path:
        return None, None
    try:
        out = open(csv_path, "w", newline="", encoding="utf-8")
    except OSError as err:
        raise InvalidInputError(f"cannot write {csv_path}: {err}") from None
    writer = csv.writer(out)
    writer.writerow(["student", "assignment", "score", "possible", *keys, "manual_points", "flags", "problems", "notebook"])
    for sid in missing:
        writer.writerow([sid, options.get("assignment") or "", 0.0, "", *([""] * len(keys)), "", "", "no notebook handed in", ""])
    out.flush()
    return out, writer


def _progress_line(result: dict, done: int, total: int, elapsed: float) -> str:
    """One line of the progress bar: counts, time spent and left, and the notebook's score."""
    left = elapsed / done * (total - done)
    width = 20
    bar = "#" * round(width * done / total)
    problems = result["problems"]
    trouble = f"  ({len(problems)} problem{'s' * (len(problems) != 1)})" if problems else ""
    return (f"[{bar:<{width}}] {done}/{total}  {_clock(elapsed)} elapsed, ~{_clock(left)} left  "
            f"{result['student']} ({result.get('assignment') or '?'}): {result['score']:g} / {result['possible']:g}{trouble}")


def grade_class(subs, *, jobs: int | None = None, csv_path=None, progress=sys.stderr, missing=(), **options) -> list[dict]:
    """Grade ``subs`` with ``jobs`` notebooks at a time (default: the cores), writing each CSV
    row as it finishes and a progress line per notebook to ``progress``; returns the results in
    the order given."""
    jobs = max(1, int(jobs or os.cpu_count() or 1))
    keys = _columns(subs, options)
    results: list[dict | None] = [None] * len(subs)
    out, writer = _open_csv(csv_path, keys, options, missing)
    started = time.monotonic()

    def finished(i: int, result: dict, done: int) -> None:
        results[i] = result
        if writer is not None:
            writer.writerow(_row(result, keys))
            out.flush()
        if progress is not None:
            print(_progress_line(result, done, len(subs), time.monotonic() - started), file=progress, flush=True)

    try:
        if jobs == 1 or len(subs) == 1:
            for i, sub in enumerate(subs):
                finished(i, _grade_one(sub, options), i + 1)
        else:
            lost = []  # a grading process that died (the machine's OOM killer): graded again here
            done = 0
            with ProcessPoolExecutor(max_workers=min(jobs, len(subs))) as pool:
                futures = {pool.submit(_grade_one, sub, options): i for i, sub in enumerate(subs)}
                for future in as_completed(futures):
                    i = futures[future]
                    try:
                        result = future.result()
                    except BrokenProcessPool:
                        lost.append(i)
                        continue
                    except Exception as err:
                        result = _failed_row(subs[i], err)
                    done += 1
                    finished(i, result, done)
            for i in sorted(lost):
                done += 1
                finished(i, _grade_one(subs[i], options), done)
    finally:
        if out is not None:
            out.close()
    return results  # type: ignore[return-value]


def identical_answers(results) -> list[str]:
    """Answers (per exercise) that are the same, once normalised, in two or more submissions that
    earned points for them: one line per group, for the instructor to look at."""
    groups: dict[tuple[str, str], list[str]] = {}
    for r in results:
        earned = {e["key"]: e["earned"] for e in r["exercises"]}
        for key, digest in r.get("hashes", {}).items():
            if earned.get(key, 0) > 0:
                groups.setdefault((key, digest), []).append(r["student"])
    return [f"{key}: identical answers from {', '.join(sorted(names))}" for (key, _), names in sorted(groups.items()) if len(names) > 1]


def _feedback_text(r: dict) -> str:
    title = ASSIGNMENTS[r["assignment"]].title if r.get("assignment") in ASSIGNMENTS else (r.get("assignment") or "unknown assignment")
    lines = [f"# {title}", "", f"Student: {r['student']}  ", f"Notebook: {Path(r['notebook']).name}  ",
             f"Score: **{r['score']:g} / {r['possible']:g}**" + (f" (plus {r['manual']:g} points your instructor grades by hand)" if r.get("manual") else ""), ""]
    for e in r["exercises"]:
        if e.get("kind") == "manual":
            lines += [f"## {e['title']}: graded by hand ({e['points']:g} points)", ""]
            answer = r.get("answers", {}).get(e["key"], "")
            lines += ([f"> {line}" for line in answer.splitlines()] if answer else ["(no answer found)"]) + [""]
            continue
        lines += [f"## {e['title']}: {e['earned']:g} / {e['points']:g}", ""]
        if e.get("note"):
            lines += [e["note"], ""]
        visible = [c for c in e["cases"] if not c["hidden"]]
        hidden = [c for c in e["cases"] if c["hidden"]]
        for c in visible:
            lines.append(f"- {'passed' if c['passed'] else 'FAILED'}: {c['name']}" + ("" if c["passed"] else f" — {c['message']}"))
        if hidden:
            lines.append(f"- hidden cases: {sum(c['passed'] for c in hidden)} of {len(hidden)} passed"
                         + ("" if all(c["passed"] for c in hidden) else " (make the function right for every input, not only the visible ones)"))
        lines.append("")
    if r["problems"]:
        lines += ["## Problems while running your notebook", ""] + [f"- {p}" for p in r["problems"]] + [""]
    return "\n".join(lines)


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(name)) or "unnamed"


def write_feedback(results, folder) -> list[Path]:
    """One Markdown file per submission, ``folder/<student>/<assignment>.md``: each visible case's
    message, pass counts for the hidden ones, manual answers quoted, problems."""
    written = []
    for r in results:
        target = Path(folder) / _safe(r["student"]) / f"{_safe(r.get('assignment') or Path(r['notebook']).stem)}.md"
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(_feedback_text(r), encoding="utf-8")
        written.append(target)
    return written


def write_summary(results, folder, *, seed=None, protections_off=()) -> tuple[Path, Path]:
    """The class summary: ``summary.md`` (scores, most failed cases, integrity flags, identical
    answers) and ``summary.png`` (a histogram of scores per exercise)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    per: dict[str, list[float]] = {}
    points: dict[str, float] = {}
    failures: dict[tuple[str, str], int] = {}
    for r in results:
        for e in r["exercises"]:
            if e.get("kind") == "manual":
                continue
            per.setdefault(e["key"], []).append(e["earned"])
            points[e["key"]] = e["points"]
            for c in e["cases"]:
                if not c["passed"]:
                    failures[(e["key"], c["name"] + (" (hidden)" if c["hidden"] else ""))] = failures.get((e["key"], c["name"] + (" (hidden)" if c["hidden"] else "")), 0) + 1
    keys = list(per) or ["none"]
    fig, axes = plt.subplots(1, len(keys), figsize=(3.2 * len(keys), 2.8), squeeze=False)
    for ax, key in zip(axes[0], keys):
        values = per.get(key, [])
        top = points.get(key, 1.0)
        ax.hist(values, bins=min(10, max(1, len(set(values)))), range=(0, top or 1), color="tab:blue", edgecolor="white")
        ax.set_title(key)
        ax.set_xlabel("points")
        ax.set_ylabel("submissions")
    fig.tight_layout()
    png = folder / "summary.png"
    fig.savefig(png, dpi=80)
    plt.close(fig)
    lines = ["# Class summary", "", f"{len(results)} submissions graded" + (f", hidden cases drawn with seed {seed}" if seed is not None else "") + ".", ""]
    for note in protections_off:
        lines.append(f"- protection off: {note}")
    lines += ["", "| exercise | mean | of | submissions |", "|---|---|---|---|"]
    for key, values in per.items():
        lines.append(f"| {key} | {sum(values) / len(values):.2f} | {points[key]:g} | {len(values)} |")
    lines += ["", "![scores per exercise](summary.png)", "", "## Most failed cases", ""]
    for (key, case), n in sorted(failures.items(), key=lambda kv: -kv[1])[:10]:
        lines.append(f"- {n} × {key}: {case}")
    flags = [f"{r['student']}: {f}" for r in results for f in r.get("flags", [])]
    same = identical_answers(results)
    lines += ["", "## Integrity flags (to look at, not verdicts)", ""] + ([f"- {f}" for f in flags + same] or ["none"])
    broken = [f"{r['student']}: {p}" for r in results for p in r["problems"]]
    lines += ["", "## Problems", ""] + ([f"- {p}" for p in broken] or ["none"])
    md = folder / "summary.md"
    md.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return md, png
