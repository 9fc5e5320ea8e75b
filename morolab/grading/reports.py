"""What grading a class writes: the CSV (a row per notebook), a feedback file per submission and
the class summary (``summary.md``, ``summary.png``).

Every output is the grader's and lies inside the folder it was given: names made from ids are
reduced to letters, digits, ``-`` and ``_`` (never ``.`` or ``..``, never the summary's names),
every path is resolved and checked to lie inside the folder, each is written by one writer only
(two submissions that would share a file get distinct ones), and files are opened without
following links.

Every text that came from a hand-in (ids made from file names, error messages, the source
quoted in flags) is hostile and is escaped for each medium: :func:`~morolab.grading.hand_ins.printable`
everywhere (no newline, no control sequence, no undecodable byte survives), :func:`markdown` in
the feedback and the summary (no HTML, comment, link, image, emphasis or table cell of the
student's making), and CSV cells that a spreadsheet would read as a formula (a leading ``=``,
``+``, ``-``, ``@``, tab or carriage return: OWASP's rule) start with ``'``. A row or a feedback
file that cannot be written is written with the reason instead.

What went wrong while hidden cases ran is the instructor's: the CSV and the summary say it, a
student's feedback says only :data:`HIDDEN_TROUBLE`, the same sentence whatever happened.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import re
import unicodedata
from pathlib import Path

from ..errors import InvalidInputError
from ..viz import plot_class_scores
from .assignments import ASSIGNMENTS
from .exercises import EXERCISES
from .hand_ins import printable

__all__ = ["csv_cell", "open_csv", "csv_row", "unwritten_row", "instructor_problems", "totals", "feedback_text",
           "feedback_paths", "folder_names", "write_feedback", "write_summary", "identical_answers", "markdown",
           "SUMMARY", "HIDDEN_TROUBLE"]

#: The class summary's files, at the top of the feedback folder.
SUMMARY = ("summary.md", "summary.png")
_FORMULA = ("=", "+", "-", "@", "\t", "\r")
#: What a student's feedback says when anything went wrong while the hidden cases ran.
HIDDEN_TROUBLE = ("Something went wrong in your notebook while the grader ran its hidden cases, and the cases it was "
                  "running failed; your instructor's report says what.")
#: Markdown's own characters (an underscore only where it could start or end emphasis), and
#: the starts of addresses a renderer turns into links by itself.
_MARKDOWN = re.compile(r"[\\`*~\[\]$|#]|(?<![0-9A-Za-z])_|_(?![0-9A-Za-z])")
_AUTOLINK = re.compile(r"(?i)(?<=https)(?=://)|(?<=http)(?=://)|(?<=ftp)(?=://)|(?<=www)(?=\.)|(?=@)")
_HTML = str.maketrans({"&": "&amp;", "<": "&lt;", ">": "&gt;"})


def markdown(text) -> str:
    r"""``text`` as plain text inside markdown: printable (one line, no control sequence), HTML's
    ``& < >`` as entities, markdown's own characters escaped, and no address a renderer would
    turn into a link.

    >>> print(markdown("<!-- *x* [y](http://e.org) a_b -->"))
    &lt;!-- \*x\* \[y\](http\://e.org) a_b --&gt;
    """
    text = _MARKDOWN.sub(lambda m: "\\" + m.group(0), printable(text).translate(_HTML))
    return _AUTOLINK.sub("\\\\", text)


def csv_cell(value):
    r"""A CSV cell that no spreadsheet reads as a formula and no terminal as a control sequence:
    text is made :func:`~morolab.grading.hand_ins.printable` (a tab, a carriage return or an
    escape character becomes its escape), and text starting (after any whitespace) with one of
    ``= + - @``, a look-alike of one or another maths sign gets a leading ``'``; numbers stay
    numbers.

    >>> csv_cell("=2+3"), csv_cell("alice"), csv_cell(-1.5), csv_cell("\u00a0\uff1dA1")
    ("'=2+3", 'alice', -1.5, "'\xa0＝A1")
    >>> print(csv_cell("\tx"))
    \x09x
    """
    if isinstance(value, str):
        value = printable(value)
        if _formula_like(value.lstrip()):
            return "'" + value
    return value


def _formula_like(text: str) -> bool:
    """Whether a spreadsheet could read ``text`` (its leading whitespace, no-break spaces too,
    already stripped) as a formula: it starts with one of OWASP's characters, with a form of one
    (a full-width ``＝``, a small ``﹢``), or with any other maths sign or dash (``−``, ``‐``)."""
    first = text[:1]
    return bool(first) and (unicodedata.normalize("NFKC", first).startswith(_FORMULA)
                            or unicodedata.category(first) in ("Sm", "Pd"))


def _writer(out):
    return csv.writer(out, quoting=csv.QUOTE_MINIMAL)


def open_csv(csv_path, keys, assignment, missing):
    """The CSV file and its writer (None, None without a path), with its header and a row for each
    student who handed nothing in."""
    if not csv_path:
        return None, None
    try:
        out = open(csv_path, "w", newline="", encoding="utf-8", errors="backslashreplace")
    except OSError as err:
        raise InvalidInputError(f"cannot write {csv_path}: {err}") from None
    writer = _writer(out)
    header = ["student", "assignment", "score", "possible", *keys, "manual_points", "flags", "problems", "notebook"]
    writer.writerow([csv_cell(c) for c in header])
    name = getattr(assignment, "name", assignment) or ""
    for sid in missing:
        row = [sid, name, 0.0, "", *([""] * len(keys)), "", "", "no notebook handed in", ""]
        writer.writerow([csv_cell(c) for c in row])
    out.flush()
    return out, writer


def totals(result: dict) -> tuple[float, float]:
    """A result's score and points possible, hand-given points included: the automatic score
    plus the points given by hand so far, of every point of the assignment."""
    return (round(result["score"] + (result.get("manual_earned") or 0.0), 3),
            round(result["possible"] + result.get("manual", 0.0), 3))


def _earned_cell(e: dict):
    if e.get("kind") == "manual":
        return e["earned"] if e.get("graded") else ""
    return min(e["earned"], e["points"])


def instructor_problems(result: dict) -> list[str]:
    """Every problem of a result, those met while hidden cases ran included (the instructor's view)."""
    hidden = [f"while hidden cases ran: {p}" for p in result.get("hidden_problems", [])]
    return list(result.get("problems", [])) + hidden


def csv_row(result: dict, keys: list[str]) -> list:
    """One notebook's row, each cell escaped with :func:`csv_cell`: ``score`` and ``possible``
    count the hand-given points (a question not graded by hand yet is an empty cell, and so is
    ``manual_points`` until one is)."""
    earned = {e["key"]: _earned_cell(e) for e in result["exercises"]}
    score, possible = totals(result)
    manual = result.get("manual_earned")
    row = [result["student"], result.get("assignment") or "", score, possible,
           *(earned.get(k, "") for k in keys), "" if manual is None else manual,
           "; ".join(result.get("flags", [])), "; ".join(instructor_problems(result)), result["notebook"]]
    return [csv_cell(c) for c in row]


def unwritten_row(submission, keys: list[str], err: Exception) -> list:
    """The row of a result that could not be written, saying why (for the instructor to look at)."""
    why = f"this row could not be written ({type(err).__name__}: {err}); grade this notebook again on its own"
    row = [getattr(submission, "student", "?"), "", "", "", *([""] * len(keys)), "", "", why,
           getattr(submission, "path", "")]
    return [csv_cell(str(c)) for c in row]


def identical_answers(results) -> list[str]:
    """Answers (per exercise) that are the same, once normalised, in two or more submissions that
    earned points for them: one line per group, for the instructor to look at."""
    groups: dict[tuple[str, str], list[str]] = {}
    for r in results:
        earned = {e["key"]: e["earned"] for e in r["exercises"]}
        for key, digest in r.get("hashes", {}).items():
            if earned.get(key, 0) > 0:
                groups.setdefault((key, digest), []).append(r["student"])
    return [f"{key}: identical answers from {', '.join(sorted(names))}"
            for (key, _), names in sorted(groups.items()) if len(names) > 1]


def _manual_lines(e: dict, answers: dict) -> list[str]:
    """A question graded by hand: its rubric, the answer quoted, the points and comment given."""
    answer = answers.get(e["key"], "")
    given = f"{e['earned']:g} / {e['points']:g}, graded by hand" if e.get("graded") else \
        f"graded by hand ({e['points']:g} points)"
    lines = [f"## {markdown(e['title'])}: {given}", ""]
    if e.get("rubric"):
        lines += ["Rubric:", ""] + [f"- {p:g} point{'s' * (p != 1)} for {markdown(what)}"
                                    for p, what in e["rubric"]] + [""]
    lines += ["Your answer:", ""] + ([f"> {markdown(line)}" for line in answer.splitlines()] if answer
                                     else ["(no answer found)"])
    if e.get("comment"):
        lines += ["", f"Your instructor's comment: {markdown(e['comment'])}"]
    return lines + [""]


def _parts(c: dict) -> str:
    """A case judged on criteria: what each criterion earned, and why not all (for a hidden case
    only the criterion's name and share)."""
    said = []
    for p in c.get("parts", []):
        share = p.get("score", float(p["passed"]))
        mark = "passed" if p["passed"] else ("failed" if share == 0 else f"{share:.0%}")
        why = f" ({markdown(p['message'])})" if not p["passed"] and not c["hidden"] and p["message"] else ""
        said.append(f"{markdown(p['criterion'])} {mark}{why}")
    return "; ".join(said)


def _case_line(c: dict, rules: dict) -> str:
    """One case in the feedback: a visible case (practice) with its message, a hidden one by its
    category and, where it failed, the visible case that checks the same rule."""
    share = c.get("score")
    mark = "passed" if c["passed"] else (f"PARTLY passed ({share:.0%} of it)" if share else "FAILED")
    mark += "" if c["hidden"] else " (practice)"
    name = markdown(c["name"])
    if c.get("parts"):
        return f"- {mark}: {name} — {_parts(c)}"
    if c["hidden"]:
        same = rules.get(c["name"])
        return f"- {mark}: {name}" + (f" (the visible case '{markdown(same)}' checks the same rule)"
                                      if same and not c["passed"] else "")
    return f"- {mark}: {name}" + ("" if c["passed"] else f" — {markdown(c['message'])}")


def _rules(key: str) -> dict:
    """For each hidden case of exercise ``key`` with a rule, the first visible case of that rule."""
    ex = EXERCISES.get(key)
    visible = {} if ex is None else {c.rule: c.name for c in reversed(ex.cases) if not c.hidden and c.rule}
    return {} if ex is None else {c.name: visible.get(c.rule) for c in ex.cases if c.hidden and c.rule}


def _exercise_lines(e: dict, answers: dict) -> list[str]:
    if e.get("kind") == "manual":
        return _manual_lines(e, answers)
    lines = [f"## {markdown(e['title'])}: {e['earned']:g} / {e['points']:g}", ""]
    if e.get("note"):
        lines += [markdown(e["note"]), ""]
    rules = _rules(e["key"])
    lines += [_case_line(c, rules) for c in e["cases"] if not c["hidden"]]
    hidden = [c for c in e["cases"] if c["hidden"]]
    if hidden:  # by category, never their inputs
        passed = sum(c["passed"] for c in hidden)
        advice = "" if passed == len(hidden) else "; make the function right for every input, not only the visible ones"
        lines += ["", f"Hidden cases (the grade), drawn afresh for each grading and never shown, by category "
                      f"({passed} of {len(hidden)} passed{advice}):", ""]
        lines += [_case_line(c, rules) for c in hidden]
    return lines + [""]


def _score_line(r: dict) -> str:
    score, possible = totals(r)
    if not r.get("manual"):
        return f"Score: **{score:g} / {possible:g}**"
    if r.get("manual_earned") is None:
        return (f"Score: **{r['score']:g} / {r['possible']:g}** (plus {r['manual']:g} points your instructor grades "
                "by hand)")
    return f"Score: **{score:g} / {possible:g}** ({r['manual_earned']:g} of {r['manual']:g} given by hand)"


def feedback_text(r: dict) -> str:
    """One submission's feedback in Markdown: per exercise, each visible case's message, the
    hidden cases by category (never their inputs), criteria where a case has several, manual
    answers quoted with their rubric and points, the student's own numbers, and the problems
    (those met while hidden cases ran as :data:`HIDDEN_TROUBLE` only). Every text from the
    hand-in is escaped (:func:`markdown`)."""
    known = ASSIGNMENTS.get(r.get("assignment"))
    title = known.title if known is not None else (r.get("assignment") or "unknown assignment")
    lines = [f"# {markdown(title)}", "", f"Student: {markdown(r['student'])}  ",
             f"Notebook: {markdown(Path(r['notebook']).name)}  ", _score_line(r),
             "", "The score comes from the hidden cases, drawn afresh each time the notebook is graded; the visible "
             "cases are the ones `check()` runs, for practice.", ""]
    if r.get("parameters"):
        lines += ["Graded with these numbers:", ""] + [f"- `{name} = {json.dumps(value)}`"
                                                       for name, value in r["parameters"].items()] + [""]
    for e in r["exercises"]:
        lines += _exercise_lines(e, r.get("answers", {}))
    problems = [markdown(p) for p in r["problems"]] + ([HIDDEN_TROUBLE] if r.get("hidden_problems") else [])
    if problems:
        lines += ["## Problems while running your notebook", ""] + [f"- {p}" for p in problems] + [""]
    return "\n".join(lines)


def _safe(name: str) -> str:
    """A file name from an id: letters, digits, ``-`` and ``_`` only (so never ``.``, ``..`` or a
    name with a suffix), at most 80 characters (a longer id keeps a hash of itself)."""
    safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in str(name)) or "unnamed"
    if len(safe) > 80:
        safe = safe[:67] + "-" + _digest(name)
    return safe


def _digest(name) -> str:
    return hashlib.sha256(str(name).encode("utf-8", "surrogatepass")).hexdigest()[:12]


def _unique(parent: str, name: str, suffix: str, used: dict[str, int]) -> str:
    """``name`` (then ``name-2``, ``name-3`` ...) so that ``parent/name + suffix`` is new in ``used``
    (compared without case, as some file systems do); ``used`` keeps, per name, the next number to
    try, so a thousand twins cost a thousand steps."""
    base = f"{parent}/{name}{suffix}".casefold()
    n, candidate = used.get(base, 1), name
    if n > 1:
        candidate = f"{name}-{n}"
    while f"{parent}/{candidate}{suffix}".casefold() in used:
        n += 1
        candidate = f"{name}-{n}"
    used[f"{parent}/{candidate}{suffix}".casefold()] = 1
    used[base] = n + 1
    return candidate


def _folders(sids) -> dict[str, str]:
    """Each student id's folder name: the id itself where it is a safe name already; an id
    :func:`_safe` has to change gets its safe name and a hash of the id, so it never takes the
    folder that is another id's own (``a.b`` is not ``a_b``)."""
    out = {}
    for sid in sids:
        safe = _safe(sid)
        out[sid] = safe if safe == sid else f"{safe[:67]}-{_digest(sid)}"  # a long id's safe name has it already
    return out


def _owners(students, used: dict[str, int]) -> dict[str, str]:
    """Each student id's own folder name (see :func:`_folders`), distinct from the others and from
    the names in ``used`` (to which they are added); ids that still meet get ``-2`` ..."""
    sids = list(dict.fromkeys(map(str, students)))
    named = _folders(sids)
    return {sid: _unique("", named[sid], "", used) for sid in sids}


def folder_names(students) -> list[str]:
    """A folder name per student id, as the feedback folder names them (see :func:`_owners`)."""
    owners = _owners(students, {f"/{name}".casefold(): 1 for name in SUMMARY})
    return [owners[str(sid)] for sid in students]


def feedback_paths(results, folder) -> list[Path]:
    """Where each result's feedback goes: ``folder/<student>/<assignment>.md``, one file per result
    (a second submission of the same student and assignment gets ``<assignment>-2.md``), every
    name safe (see :func:`_safe`) and distinct from the summary's; an id that is not a safe name
    as it is gets a folder of its own (see :func:`_folders`) and a flag saying where."""
    folder = Path(folder)
    used: dict[str, int] = {f"/{name}".casefold(): 1 for name in SUMMARY}
    owners = _owners([r["student"] for r in results], used)
    paths = []
    for r in results:
        sid = str(r["student"])
        own = owners[sid]
        if own != sid:
            note = f"{sid}'s feedback is in {printable(own)}/: the id is not a file name as it is"
            if note not in r.setdefault("flags", []):
                r["flags"].append(note)
        stem = _safe(r.get("assignment") or Path(r["notebook"]).stem)
        paths.append(folder / own / (_unique(own, stem, ".md", used) + ".md"))
    return paths


def _write_inside(folder: Path, target: Path, data: bytes) -> None:
    """Write ``data`` to ``target``, which must lie inside ``folder`` once resolved; never through
    a link."""
    root = folder.resolve()
    target.parent.mkdir(parents=True, exist_ok=True)
    where = target.parent.resolve() / target.name
    if root not in where.parents:
        raise OSError(f"{target} lies outside {folder}: not written")
    fd = os.open(where, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
    with os.fdopen(fd, "wb") as out:
        out.write(data)


def _encoded(text: str) -> bytes:
    return text.encode("utf-8", "backslashreplace")


def write_feedback(results, folder) -> list[Path]:
    """One Markdown file per submission (:func:`feedback_paths`, :func:`feedback_text`); a
    feedback that cannot be made says why in its place."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for r, target in zip(results, feedback_paths(results, folder)):
        try:
            text = feedback_text(r)
        except Exception as err:  # this file's own trouble: the others are written
            why = markdown(type(err).__name__)
            text = f"# Feedback\n\nThis feedback could not be written ({why}): ask your instructor.\n"
        _write_inside(folder, target, _encoded(text))
        written.append(target)
    return written


def _tally(results):
    """Per exercise the points each submission earned, the points possible, and the failed cases."""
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
                    what = (e["key"], c["name"] + (" (hidden)" if c["hidden"] else ""))
                    failures[what] = failures.get(what, 0) + 1
    return per, points, failures


def write_summary(results, folder, *, seed=None, protections_off=()) -> tuple[Path, Path]:
    """The class summary: ``summary.md`` (scores, most failed cases, integrity flags, identical
    answers, problems) and ``summary.png`` (a histogram of scores per exercise)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    per, points, failures = _tally(results)
    md, png = (folder / name for name in SUMMARY)
    image = io.BytesIO()
    plot_class_scores(per, points).savefig(image, format="png", dpi=80)
    _write_inside(folder, png, image.getvalue())
    drawn = f", hidden cases drawn with seed {seed}" if seed is not None else ""
    lines = ["# Class summary", "", f"{len(results)} submissions graded{drawn}.", ""]
    lines += [f"- protection off: {markdown(note)}" for note in protections_off]
    lines += ["", "| exercise | mean | of | submissions |", "|---|---|---|---|"]
    lines += [f"| {markdown(key)} | {sum(values) / len(values):.2f} | {points[key]:g} | {len(values)} |"
              for key, values in per.items()]
    lines += ["", "![scores per exercise](summary.png)", "", "## Most failed cases", ""]
    lines += [f"- {n} × {markdown(key)}: {markdown(case)}"
              for (key, case), n in sorted(failures.items(), key=lambda kv: -kv[1])[:10]]
    flags = [f"{r['student']}: {f}" for r in results for f in r.get("flags", [])] + identical_answers(results)
    lines += ["", "## Integrity flags (to look at, not verdicts)", ""]
    lines += [f"- {markdown(f)}" for f in flags] or ["none"]
    broken = [f"{r['student']}: {p}" for r in results for p in instructor_problems(r)]
    lines += ["", "## Problems", ""] + ([f"- {markdown(p)}" for p in broken] or ["none"])
    _write_inside(folder, md, _encoded("\n".join(lines) + "\n"))
    return md, png
