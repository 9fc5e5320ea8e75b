"""Exercise notebooks: the student copies, generated from the solutions.

Solutions mark what students write between ``### BEGIN SOLUTION`` and ``### END SOLUTION``
(nbgrader's markers; any number of ``#`` and any case are read the same, so a slip such as
``## BEGIN SOLUTION`` never leaves an answer in the student's copy). In a code cell a
``### STUB: <code>`` line after the block gives what the student's copy keeps instead (a value of
the right type, so the checks fail cleanly rather than crash). In a markdown cell the block (or
``<!-- BEGIN SOLUTION -->`` ... ``<!-- END SOLUTION -->``) becomes "YOUR ANSWER HERE"; a cell
holding only a marker opens or closes a run of whole solution cells. A notebook's metadata
``{"morolab": {"assignment": "E1"}}`` names its assignment, which decides what is graded.
"""

from __future__ import annotations

import copy
import re
from pathlib import Path

from ..errors import InvalidInputError
from .reading import STUB_ANSWER

__all__ = ["to_exercise", "generate", "BEGIN", "END", "STUB"]

BEGIN, END, STUB = "### BEGIN SOLUTION", "### END SOLUTION", "### STUB:"
_MARKER = re.compile(r"^\s*(?:#+|<!--)\s*(BEGIN|END)\s+SOLUTION\s*(?:-->)?\s*$", re.I)
_STUB = re.compile(r"^\s*#+\s*STUB:\s?(.*)$", re.I)
_LEFT = re.compile(r"(BEGIN|END)\s+SOLUTION", re.I)
ANSWER = STUB_ANSWER


def _marker(line: str) -> str | None:
    m = _MARKER.match(line)
    return m.group(1).upper() if m else None


def _toggle(inside: bool, mark: str, opened_twice: str, never_opened: str) -> bool:
    """Whether a solution is open after a BEGIN or END marker; a marker that does not nest is
    refused with the message given for its case."""
    if mark == "BEGIN" and inside:
        raise InvalidInputError(opened_twice)
    if mark == "END" and not inside:
        raise InvalidInputError(never_opened)
    return mark == "BEGIN"


def _strip_solution(source: str, *, markdown: bool = False, where: str = "a cell") -> str:
    out, inside, indent = [], False, ""
    for line in source.splitlines():
        mark = _marker(line)
        if mark in ("BEGIN", "END"):
            inside = _toggle(inside, mark, f"{where} opens a solution inside another: close the first with {END!r}.",
                             f"{where} closes a solution it never opened: add {BEGIN!r} before it.")
            if inside:
                indent = line[: len(line) - len(line.lstrip())]
                out.append(ANSWER if markdown else f"{indent}# YOUR CODE HERE")
            continue
        if inside:
            continue
        stub = None if markdown else _STUB.match(line)
        if stub:
            pad = line[: len(line) - len(line.lstrip())]
            out.append(pad + stub.group(1).strip())
            continue
        out.append(line)
    if inside:
        raise InvalidInputError(f"{where} opens {BEGIN!r} without closing it with {END!r}.")
    return "\n".join(out)


def to_exercise(solution):
    """The student's copy of a solution notebook (an nbformat node): solutions stripped, stubs in,
    outputs cleared. Raises InvalidInputError where a marker is unbalanced, or where anything that
    looks like a marker would be left in the student's copy."""
    nb = copy.deepcopy(solution)
    cells, whole = [], False
    for n, cell in enumerate(nb.cells, start=1):
        lines = [x for x in cell.source.splitlines() if x.strip()]
        only = _marker(lines[0]) if len(lines) == 1 else None
        if only in ("BEGIN", "END"):  # a cell holding only a marker: the cells up to END are solution
            whole = _toggle(whole, only, f"cell {n} opens a run of solution cells inside another.",
                            f"cell {n} closes a run of solution cells it never opened.")
            if whole and cell.cell_type == "markdown":
                cell.source = ANSWER
                cells.append(cell)
            continue
        if whole:
            continue
        where = f"cell {n}"
        if cell.cell_type == "code":
            cell.source = _strip_solution(cell.source, where=where)
            cell.outputs = []
            cell.execution_count = None
        else:
            cell.source = _strip_solution(cell.source, markdown=True, where=where)
        if _LEFT.search(cell.source):
            raise InvalidInputError(f"{where} still mentions a solution marker after stripping: write it on a line of "
                                    f"its own, as {BEGIN!r}.")
        cells.append(cell)
    if whole:
        raise InvalidInputError(f"a cell holding only {BEGIN!r} opens solution cells that no {END!r} cell closes.")
    nb.cells = cells
    return nb


def generate(solutions: str | Path = "solutions", exercises: str | Path = "exercises", *,
             check: bool = False) -> list[Path]:
    """Write ``exercises/X.ipynb`` for every ``solutions/X.ipynb``; with ``check``, write nothing
    and return the exercises that are missing, out of date, or left without a solution (an
    exercise whose solution was renamed or removed)."""
    import nbformat

    src, dst = Path(solutions), Path(exercises)
    if not src.is_dir():
        raise InvalidInputError(f"no solutions folder {src}.")
    stale = []
    names = set()
    for path in sorted(src.glob("*.ipynb")):
        names.add(path.name)
        try:
            exercise = to_exercise(nbformat.read(path, as_version=4))
        except InvalidInputError as err:
            raise InvalidInputError(f"{path}: {err}") from None
        text = nbformat.writes(exercise) + "\n"
        target = dst / path.name
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            stale.append(target)
            if not check:
                dst.mkdir(parents=True, exist_ok=True)
                target.write_text(text, encoding="utf-8")
    if dst.is_dir():
        stale += [p for p in sorted(dst.glob("*.ipynb")) if p.name not in names]
    return stale


