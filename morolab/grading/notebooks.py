"""Exercise notebooks: generated from the solutions, and graded by executing them.

Solutions mark what students write between ``### BEGIN SOLUTION`` and ``### END SOLUTION``;
a ``### STUB: <code>`` line after the block gives what the student's copy keeps instead (a value
of the right type, so the checks fail cleanly rather than crash). A notebook's metadata
``{"morolab": {"exercises": [...]}}`` names the exercises it holds.
"""

from __future__ import annotations

import copy
import json
import os
import re
import threading
from pathlib import Path

from ..errors import InvalidInputError

__all__ = ["to_exercise", "generate", "grade_notebook", "BEGIN", "END", "STUB"]

BEGIN, END, STUB = "### BEGIN SOLUTION", "### END SOLUTION", "### STUB:"
_MARK = "MOROLAB-GRADES "


def _strip_solution(source: str) -> str:
    out, inside, indent = [], False, ""
    for line in source.splitlines():
        stripped = line.strip()
        if stripped == BEGIN:
            inside, indent = True, line[: len(line) - len(line.lstrip())]
            out.append(f"{indent}# YOUR CODE HERE")
            continue
        if stripped == END:
            inside = False
            continue
        if inside:
            continue
        if stripped.startswith(STUB):
            pad = line[: len(line) - len(line.lstrip())]
            out.append(pad + stripped[len(STUB):].strip())
            continue
        out.append(line)
    if inside:
        raise InvalidInputError(f"a cell opens {BEGIN!r} without closing it with {END!r}.")
    return "\n".join(out)


def to_exercise(solution):
    """The student's copy of a solution notebook (an nbformat node): solutions stripped, stubs in,
    outputs cleared."""
    nb = copy.deepcopy(solution)
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.source = _strip_solution(cell.source)
            cell.outputs = []
            cell.execution_count = None
        elif BEGIN in cell.source:
            cell.source = re.sub(r"<!-- BEGIN SOLUTION -->.*?<!-- END SOLUTION -->", "", cell.source, flags=re.S)
    return nb


def generate(solutions: str | Path = "solutions", exercises: str | Path = "exercises", *, check: bool = False) -> list[Path]:
    """Write ``exercises/X.ipynb`` for every ``solutions/X.ipynb``; with ``check``, write nothing
    and return the exercises that are missing or out of date."""
    import nbformat

    src, dst = Path(solutions), Path(exercises)
    if not src.is_dir():
        raise InvalidInputError(f"no solutions folder {src}.")
    stale = []
    for path in sorted(src.glob("*.ipynb")):
        exercise = to_exercise(nbformat.read(path, as_version=4))
        text = nbformat.writes(exercise) + "\n"
        target = dst / path.name
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            stale.append(target)
            if not check:
                dst.mkdir(parents=True, exist_ok=True)
                target.write_text(text, encoding="utf-8")
    return stale


def grade_notebook(path: str | Path, *, cell_timeout: float = 30.0, timeout: float = 300.0, keys=None) -> dict:
    """Execute a student's notebook in a fresh kernel and grade its functions (hidden cases
    too, whatever the student's check cells say). A cell that errors or runs too long is
    interrupted and noted; the grading still runs on what was defined. Returns a dict with
    ``score``, ``possible``, ``exercises`` (each with its cases) and ``problems``."""
    import nbformat
    from nbclient import NotebookClient

    path = Path(path)
    try:
        nb = nbformat.read(path, as_version=4)
    except Exception as err:  # unreadable JSON, not a notebook
        raise InvalidInputError(f"cannot read {path} as a notebook: {err}") from None
    from .exercises import EXERCISES

    keys = list(keys or nb.metadata.get("morolab", {}).get("exercises") or EXERCISES)
    unknown = [k for k in keys if k not in EXERCISES]
    if unknown:
        raise InvalidInputError(f"{path} names unknown exercises {unknown}: the exercises are {', '.join(EXERCISES)}.")
    code = (
        "import json as _json, morolab.grading as _grading\n"
        f"print({_MARK!r} + _json.dumps([r.to_dict() for r in _grading.grade_namespace(globals(), {keys!r})]))"
    )
    grading_cell = nbformat.v4.new_code_cell(code)
    nb.cells.append(grading_cell)
    # the grading cell may take every case's time limit in turn; the student's cells get cell_timeout
    grading_time = 30.0 + sum(EXERCISES[k].timeout * len(EXERCISES[k].cases) for k in keys)

    def cell_time(cell):
        return grading_time if cell is grading_cell else cell_timeout

    client = NotebookClient(
        nb, timeout_func=cell_time, allow_errors=True, interrupt_on_timeout=True, kernel_name="python3",
        resources={"metadata": {"path": str(path.parent)}},
    )
    problems: list[str] = []
    saved = {k: os.environ.get(k) for k in ("MOROLAB_GRADING", "MOROLAB_TEST", "MPLBACKEND")}
    os.environ.update({"MOROLAB_GRADING": "1", "MOROLAB_TEST": "1", "MPLBACKEND": "Agg"})
    failure: list[BaseException] = []

    def run():
        try:
            client.execute()
        except BaseException as err:  # a dead or stuck kernel: keep what we have
            failure.append(err)

    try:
        worker = threading.Thread(target=run, daemon=True)
        worker.start()
        worker.join(timeout)
        if worker.is_alive():
            problems.append(f"the notebook did not finish within {timeout:g} s: its kernel was stopped")
            km = getattr(client, "km", None)
            if km is not None:
                try:
                    km.shutdown_kernel(now=True)
                except Exception:  # pragma: no cover - the kernel is already gone
                    pass
            worker.join(10)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    for err in failure:
        problems.append(f"the notebook stopped: {type(err).__name__}: {str(err).splitlines()[0] if str(err) else ''}")
    reports = None
    for i, cell in enumerate(nb.cells):
        for out in cell.get("outputs", []):
            if out.get("output_type") == "error":
                if i < len(nb.cells) - 1:
                    problems.append(f"cell {i + 1} raised {out.get('ename')}: {out.get('evalue', '')}"[:200])
            elif out.get("output_type") == "stream" and _MARK in out.get("text", ""):
                line = [x for x in out["text"].splitlines() if x.startswith(_MARK)][-1]
                reports = json.loads(line[len(_MARK):])
    if reports is None:
        reports = [
            {"key": k, "title": EXERCISES[k].title, "points": EXERCISES[k].points, "earned": 0.0,
             "note": "not graded: the notebook did not get that far", "cases": []}
            for k in keys
        ]
    return {
        "notebook": str(path),
        "score": round(sum(r["earned"] for r in reports), 3),
        "possible": sum(r["points"] for r in reports),
        "exercises": reports,
        "problems": problems,
    }
