"""Who handed in what: the submissions under a folder (nbgrader's exchange layout, or a flat
folder with a roster), each read safely, and the id each is graded under.

The hand-in folder is the students' and is read as hostile. Only regular files are read: never a
symbolic link, a FIFO or a device (``lstat`` first, then ``O_NOFOLLOW`` and a check that the file
opened is the one looked at); folders are walked without following links; a notebook may hold
at most :data:`MAX_NOTEBOOK_MB`. The roster, not the file name, decides who is who: a file the
roster does not list is graded under its own flagged id, never a classmate's. A hand-in that is
not read still gets its row, with the reason.
"""

from __future__ import annotations

import csv
import os
import stat
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import InvalidInputError

__all__ = ["Submission", "HandInError", "MAX_NOTEBOOK_MB", "find_submissions", "read_hand_in", "read_roster"]

#: The largest notebook the grader reads (a notebook with its outputs cleared is far smaller).
MAX_NOTEBOOK_MB = 32


class HandInError(Exception):
    """A hand-in the grader does not read; the message says why, for the student's row."""


@dataclass(frozen=True)
class Submission:
    """One hand-in: its path, the student it is graded as, the assignment its folder names (in
    nbgrader's layout), why it is not read (``problem``) and notes for the instructor (``flags``)."""

    path: Path
    student: str
    hint: str | None = None
    problem: str = ""
    flags: tuple[str, ...] = ()


def _what(mode: int) -> str:
    kinds = ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
             (stat.S_ISSOCK, "a socket"), (stat.S_ISCHR, "a device"), (stat.S_ISBLK, "a device"))
    return next((word for test, word in kinds if test(mode)), "not a file")


def _regular(path: Path) -> os.stat_result:
    """The hand-in's own status (not a link's target), or HandInError when it is no regular file."""
    try:
        st = os.lstat(path)
    except OSError as err:
        raise HandInError(f"cannot be read ({err.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise HandInError(f"is not a regular file but {_what(st.st_mode)}: hand in the notebook file itself")
    if st.st_size > MAX_NOTEBOOK_MB * 2**20:
        raise HandInError(f"holds {st.st_size / 2**20:.0f} MB, more than a notebook may ({MAX_NOTEBOOK_MB} MB): "
                          "clear its outputs and hand it in again")
    return st


def read_hand_in(path) -> str:
    """The text of the hand-in at ``path``, read as a regular file only (see the module's note),
    or HandInError saying why not."""
    path = Path(path)
    looked = _regular(path)
    flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as err:
        raise HandInError(f"cannot be read ({err.strerror})") from None
    try:
        opened = os.fstat(fd)
        if not stat.S_ISREG(opened.st_mode) or (opened.st_dev, opened.st_ino) != (looked.st_dev, looked.st_ino):
            raise HandInError("changed while it was read: hand it in again")
        limit, chunks = MAX_NOTEBOOK_MB * 2**20 + 1, []
        while limit > 0 and (chunk := os.read(fd, min(limit, 1 << 20))):
            chunks.append(chunk)
            limit -= len(chunk)
    finally:
        os.close(fd)
    if limit <= 0:
        raise HandInError(f"holds more than a notebook may ({MAX_NOTEBOOK_MB} MB): clear its outputs and hand it in "
                          "again")
    try:
        return b"".join(chunks).decode("utf-8")
    except UnicodeDecodeError:
        raise HandInError("is not text in UTF-8: re-save it in Jupyter and hand it in again") from None


def read_roster(path) -> dict[str, str]:
    """A roster CSV: a ``student`` (or ``id``) column and a ``notebook`` (or ``file``) column
    giving each student's file name. Returns file name -> student id; a file name given to two
    students is refused."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8-sig") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise InvalidInputError(f"cannot read the roster {path}: {err}") from None
    if not rows:
        raise InvalidInputError(f"the roster {path} is empty: give a header row 'student,notebook' and one row per "
                                "student.")
    cols = {c.strip().lower(): c for c in rows[0] if c}
    sid = cols.get("student") or cols.get("id") or cols.get("student_id")
    nb = cols.get("notebook") or cols.get("file")
    if not sid or not nb:
        raise InvalidInputError(f"the roster {path} needs columns 'student' and 'notebook' "
                                f"(found {', '.join(rows[0])}).")
    names: dict[str, str] = {}
    for r in rows:
        name, student = Path((r.get(nb) or "").strip()).name, (r.get(sid) or "").strip()
        if not name or not student:
            continue
        if names.get(name, student) != student:
            raise InvalidInputError(f"the roster {path} gives the notebook {name!r} to both {names[name]!r} and "
                                    f"{student!r}: give each student their own file name.")
        names[name] = student
    return names


def _entries(folder: Path) -> list[os.DirEntry]:
    try:
        with os.scandir(folder) as it:
            return sorted((e for e in it if e.name != ".ipynb_checkpoints"), key=lambda e: e.name)
    except OSError:
        return []


def _real_dir(entry: os.DirEntry) -> bool:
    return entry.is_dir(follow_symlinks=False)


def _is_notebook(entry: os.DirEntry) -> bool:
    return entry.name.endswith(".ipynb")


def _checked(path: Path) -> str:
    """"" for a regular file, else why it is not read."""
    try:
        _regular(path)
        return ""
    except HandInError as err:
        return f"not graded: the hand-in {err}"


def _problem(entry: os.DirEntry) -> str:
    return _checked(Path(entry.path))


_LINKED = "the {}'s folder is a symbolic link, which the grader does not follow"


def _nbgrader(root: Path) -> list[Submission]:
    """``<student>/<assignment>/*.ipynb`` under ``root``: links to folders are not followed but
    reported, so the student they name still gets a row."""
    found = []
    for s in _entries(root):
        if s.is_symlink():
            found.append(Submission(Path(s.path), s.name, problem=f"not graded: {_LINKED.format('student')}"))
            continue
        for a in (_entries(Path(s.path)) if _real_dir(s) else []):
            if a.is_symlink():
                found.append(Submission(Path(a.path), s.name, a.name, f"not graded: {_LINKED.format('assignment')}"))
                continue
            for f in (_entries(Path(a.path)) if _real_dir(a) else []):
                if _is_notebook(f):
                    found.append(Submission(Path(f.path), s.name, a.name, _problem(f)))
    return found


def _who(name: str, names: dict[str, str]) -> tuple[str, tuple[str, ...]]:
    """The id a file named ``name`` is graded under, and its flags: the roster's student; without
    a roster the file's stem; a file the roster does not list, an id of its own, flagged."""
    if not names:
        return Path(name).stem, ()
    if name in names:
        return names[name], ()
    return f"unlisted:{name}", (f"{name} is not on the roster: it is graded under its own id, not a student's; "
                                "check who handed it in",)


def _flat(root: Path, names: dict[str, str]) -> list[Submission]:
    """The notebooks in ``root`` itself, each graded as :func:`_who` says."""
    found = []
    for f in _entries(root):
        if _is_notebook(f):
            student, flags = _who(f.name, names)
            found.append(Submission(Path(f.path), student, problem=_problem(f), flags=flags))
    return found


def _layout(p: Path) -> tuple[Path, bool]:
    """The folder to read and whether it is in nbgrader's layout (``submitted/`` or notebooks
    three folders deep)."""
    submitted = p / "submitted"
    if submitted.is_dir() and not submitted.is_symlink():
        return submitted, True
    nested = any(_is_notebook(f) for s in _entries(p) if _real_dir(s)
                 for a in _entries(Path(s.path)) if _real_dir(a) for f in _entries(Path(a.path)))
    return p, nested


def _flag_twins(found: list[Submission]) -> list[Submission]:
    """Hand-ins graded as the same student (and assignment) are each flagged: one row each."""
    counts = Counter((s.student, s.hint) for s in found)
    out = []
    for s in found:
        n = counts[(s.student, s.hint)]
        if n > 1:
            s = replace(s, flags=s.flags + (f"{n} hand-ins are graded as {s.student}"
                                            + (f" ({s.hint})" if s.hint else "") + ": check which one counts",))
        out.append(s)
    return out


def find_submissions(paths, *, roster=None) -> tuple[list[Submission], list[str]]:
    """The submissions under ``paths`` (files or folders) and the roster's students who handed
    nothing in. A folder holding ``submitted/`` or ``<student>/<assignment>/*.ipynb`` is read as
    nbgrader's layout (student and assignment from the folders); any other folder is flat (the
    student from the roster, else the file name). Every ``.ipynb`` found is a submission; one
    that is not a regular file carries the reason it is not graded."""
    names = read_roster(roster) if roster else {}
    found: list[Submission] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():  # the instructor's own folder, which may be a link
            root, nested = _layout(p)
            found += _nbgrader(root) if nested else _flat(root, names)
        elif os.path.lexists(p):
            student, flags = _who(p.name, names)
            found.append(Submission(p, student, problem=_checked(p), flags=flags))
        else:
            raise InvalidInputError(f"no notebook or folder at {raw}.")
    seen = {s.path.name for s in found}
    missing = sorted(sid for name, sid in names.items() if name not in seen)
    return _flag_twins(found), missing
