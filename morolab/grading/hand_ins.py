"""Who handed in what: the submissions under a folder (nbgrader's exchange layout, or a flat
folder with a roster), each read safely, and the id each is graded under.

The hand-in folder is the students' and is read as hostile. Only regular files are read: never a
symbolic link, a FIFO or a device (``lstat`` first, then ``O_NOFOLLOW`` and a check that the file
opened is the one looked at); folders are walked without following links; a notebook may hold
at most :data:`MAX_NOTEBOOK_MB`. The instructor decides the layout: with a roster the folder is
flat, and the roster, not the file name, decides who is who; a file the roster does not list,
and any notebook in a subfolder of a flat folder, is graded under its own flagged id, never a
classmate's. nbgrader's layout (``submitted/<student>/<assignment>/``) is read only without a
roster, and only where it holds notebooks. A hand-in that is not read still gets its row, with
the reason.

Every name from the folder is hostile text too: a file name need not be UTF-8, and may hold
newlines, markdown or a terminal's control sequences. The id a hand-in is graded under is
:func:`printable`: each character a terminal, a line-based report or a file name could read as
more than text is written as an escape (``\\xff`` for an undecodable byte, ``\\n``, ``\\x1b``).
A name that looks like another in a different script (a Cyrillic "а" for a Latin "a") is a
different id: with a roster it is unlisted and flagged.
"""

from __future__ import annotations

import csv
import os
import stat
import unicodedata
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

from ..errors import InvalidInputError

__all__ = ["Submission", "HandInError", "MAX_NOTEBOOK_MB", "find_submissions", "read_hand_in", "read_roster",
           "read_students", "printable"]

#: The largest notebook the grader reads (a notebook with its outputs cleared is far smaller).
MAX_NOTEBOOK_MB = 32
#: How deep below a flat folder notebooks are looked for, and how many entries are looked at.
_DEPTH, _ENTRIES = 4, 20_000
#: The most notebooks (or assignment folders) one student's folder may hold in nbgrader's layout:
#: a folder holding more is one row saying so, not thousands of gradings.
MAX_PER_FOLDER = 100
#: Character classes shown as escapes: controls, formats (bidi overrides, zero widths), surrogates,
#: private and unassigned code points, line and paragraph separators.
_UNPRINTABLE = frozenset({"Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"})


def printable(text) -> str:
    r"""``text`` as plain printable text: every character a terminal, a report line or a file name
    could take for more than text is written as an escape: an undecodable byte of a file name
    (Python's surrogate escape) as ``\xff``, a newline as ``\n``, other controls, format
    characters and separators as ``\x1b`` or ``\u202e``. What it returns it keeps as it is, so
    every medium can apply it again.

    >>> print(printable("mallory\udcff\n- alice.ipynb"))
    mallory\xff\n- alice.ipynb
    """
    out = []
    for ch in str(text):
        code = ord(ch)
        if 0xDC80 <= code <= 0xDCFF:  # a byte that was not UTF-8
            out.append(f"\\x{code - 0xDC00:02x}")
        elif ch == "\n":
            out.append("\\n")
        elif unicodedata.category(ch) in _UNPRINTABLE:
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}")
        else:
            out.append(ch)
    return "".join(out)


def _key(name: str) -> str:
    """A file name as the roster is matched against it: as it is, byte for byte (a name equal to a
    roster name only once Unicode normalises both is another file, unlisted)."""
    return name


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


def _roster_rows(path: Path) -> list[dict]:
    try:
        with path.open(encoding="utf-8-sig") as f:
            rows = list(csv.DictReader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise InvalidInputError(f"cannot read the roster {path}: {err}") from None
    if not rows:
        raise InvalidInputError(f"the roster {path} is empty: give a header row 'student,notebook' and one row per "
                                "student.")
    return rows


def _column(rows: list[dict], *names: str) -> str | None:
    cols = {c.strip().lower(): c for c in rows[0] if c}
    return next((cols[n] for n in names if n in cols), None)


def read_students(path) -> list[str]:
    """The student ids of a roster CSV (its ``student``, ``id`` or ``student_id`` column), in its
    order, each once; the notebook column may be missing."""
    path = Path(path)
    rows = _roster_rows(path)
    sid = _column(rows, "student", "id", "student_id")
    if not sid:
        raise InvalidInputError(f"the roster {path} needs a column 'student' (found {', '.join(rows[0])}).")
    return list(dict.fromkeys(s for s in ((r.get(sid) or "").strip() for r in rows) if s))


def read_roster(path) -> dict[str, str]:
    """A roster CSV: a ``student`` (or ``id``) column and a ``notebook`` (or ``file``) column
    giving each student's file name. Returns file name -> student id; a file name given to two
    students is refused."""
    path = Path(path)
    rows = _roster_rows(path)
    sid, nb = _column(rows, "student", "id", "student_id"), _column(rows, "notebook", "file")
    if not sid or not nb:
        raise InvalidInputError(f"the roster {path} needs columns 'student' and 'notebook' "
                                f"(found {', '.join(rows[0])}).")
    names: dict[str, str] = {}
    for r in rows:
        name, student = _key(Path((r.get(nb) or "").strip()).name), printable((r.get(sid) or "").strip())
        if not name or not student:
            continue
        if names.get(name, student) != student:
            raise InvalidInputError(f"the roster {path} gives the notebook {printable(name)!r} to both {names[name]!r} "
                                    f"and {student!r}: give each student their own file name.")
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


def _crowded(path: Path, student: str, hint: str | None, count: int, what: str) -> Submission:
    return Submission(path, student, hint, f"not graded: the folder holds {count} {what}, more than one student's "
                                           f"hand-in may ({MAX_PER_FOLDER}): keep one notebook per assignment")


def _nbgrader(root: Path) -> list[Submission]:
    """``<student>/<assignment>/*.ipynb`` under ``root``: links to folders are not followed but
    reported, so the student they name still gets a row; a student's or an assignment's folder
    holding more than :data:`MAX_PER_FOLDER` entries is one row saying so."""
    found = []
    for s in _entries(root):
        student = printable(s.name)
        if s.is_symlink():
            found.append(Submission(Path(s.path), student, problem=f"not graded: {_LINKED.format('student')}"))
            continue
        folders = _entries(Path(s.path)) if _real_dir(s) else []
        if len(folders) > MAX_PER_FOLDER:
            found.append(_crowded(Path(s.path), student, None, len(folders), "entries"))
            continue
        for a in folders:
            if a.is_symlink():
                found.append(Submission(Path(a.path), student, a.name, f"not graded: {_LINKED.format('assignment')}"))
                continue
            files = [f for f in (_entries(Path(a.path)) if _real_dir(a) else []) if _is_notebook(f)]
            if len(files) > MAX_PER_FOLDER:
                found.append(_crowded(Path(a.path), student, a.name, len(files), "notebooks"))
                continue
            found += [Submission(Path(f.path), student, a.name, _problem(f)) for f in files]
    return found


_NORMALISED: dict[int, tuple[dict, dict]] = {}


def _normalised(names: dict[str, str]) -> dict[str, str]:
    """The roster's file names in one Unicode form (NFC) -> student, made once per roster."""
    held = _NORMALISED.get(id(names))
    if held is None or held[0] is not names:
        held = _NORMALISED[id(names)] = (names, {unicodedata.normalize("NFC", k): v for k, v in names.items()})
    return held[1]


def _who(name: str, names: dict[str, str]) -> tuple[str, tuple[str, ...]]:
    """The id a file named ``name`` is graded under, and its flags: the roster's student; without
    a roster the file's stem; a file the roster does not list, an id of its own, flagged."""
    if not names:
        return printable(Path(name).stem), ()
    if _key(name) in names:
        return names[_key(name)], ()
    shown = printable(name)
    alike = _normalised(names).get(unicodedata.normalize("NFC", name))
    like = (f" (its name equals {alike}'s only once Unicode normalises both: another file, saved in another "
            "form)") if alike else ""
    return f"unlisted:{shown}", (f"{shown} is not on the roster{like}: it is graded under its own id, not a "
                                 "student's; check who handed it in",)


def _nested(root: Path) -> list[Path]:
    """The notebooks in the subfolders of ``root`` (not following links, at most :data:`_DEPTH`
    deep and :data:`_ENTRIES` entries looked at)."""
    found, todo, seen = [], [(root, 0)], 0
    while todo and seen < _ENTRIES:
        folder, depth = todo.pop()
        for entry in _entries(folder):
            seen += 1
            if _real_dir(entry) and depth < _DEPTH:
                todo.append((Path(entry.path), depth + 1))
            elif depth > 0 and _is_notebook(entry):
                found.append(Path(entry.path))
    return sorted(found)


def _flat(root: Path, names: dict[str, str]) -> list[Submission]:
    """The notebooks in ``root`` itself, each graded as :func:`_who` says, and every notebook in
    its subfolders under an id of its own, flagged: a subfolder never makes a student's row."""
    found = []
    for f in _entries(root):
        if _is_notebook(f):
            student, flags = _who(f.name, names)
            found.append(Submission(Path(f.path), student, problem=_problem(f), flags=flags))
    for path in _nested(root):
        shown = printable(path.relative_to(root))
        flag = (f"{shown} lies in a subfolder: in a flat folder only the notebooks at its top are hand-ins, so it is "
                "graded under its own id, not a student's; check who handed it in")
        found.append(Submission(path, f"unlisted:{shown}", problem=_checked(path), flags=(flag,)))
    return found


def _nbgrader_root(p: Path) -> Path | None:
    """The folder to read in nbgrader's layout (its ``submitted/``, or the folder itself), or
    None: nbgrader's layout is a folder with no notebook at its top (so it holds no flat
    class a student could add a subfolder to) whose ``submitted/``, or itself, holds
    ``<student>/<assignment>/*.ipynb``."""
    def shaped(root: Path) -> bool:
        return any(_is_notebook(f) for s in _entries(root) if _real_dir(s)
                   for a in _entries(Path(s.path)) if _real_dir(a) for f in _entries(Path(a.path)))

    if any(_is_notebook(f) for f in _entries(p)):
        return None
    submitted = p / "submitted"
    if submitted.is_dir() and not submitted.is_symlink() and shaped(submitted):
        return submitted
    return p if shaped(p) else None


def _flag_twins(found: list[Submission]) -> list[Submission]:
    """Hand-ins graded as the same student (and assignment) are each flagged: one row each."""
    counts = Counter((s.student, s.hint) for s in found)
    out = []
    for s in found:
        n = counts[(s.student, s.hint)]
        if n > 1:
            which = f" ({printable(s.hint)})" if s.hint else ""
            s = replace(s, flags=s.flags + (f"{n} hand-ins are graded as {s.student}{which}: check which one counts",))
        out.append(s)
    return out


def find_submissions(paths, *, roster=None) -> tuple[list[Submission], list[str]]:
    """The submissions under ``paths`` (files or folders) and the roster's students who handed
    nothing in. With a roster every folder is flat (the roster says who is who). Without one, a
    folder whose ``submitted/`` holds ``<student>/<assignment>/*.ipynb`` (or that holds only such
    notebooks itself) is read as nbgrader's layout; any other folder is flat (the student from the
    file name). In a flat folder a notebook in a subfolder is graded under its own flagged id.
    Every ``.ipynb`` found is a submission; one that is not a regular file carries the reason it
    is not graded."""
    names = read_roster(roster) if roster else {}
    found: list[Submission] = []
    top: set[str] = set()
    for raw in paths:
        p = Path(raw)
        if p.is_dir():  # the instructor's own folder, which may be a link
            nbgrader = _nbgrader_root(p) if roster is None else None
            found += _nbgrader(nbgrader) if nbgrader is not None else _flat(p, names)
            top |= {_key(f.name) for f in _entries(p) if _is_notebook(f)} if nbgrader is None else set()
        elif os.path.lexists(p):
            student, flags = _who(p.name, names)
            found.append(Submission(p, student, problem=_checked(p), flags=flags))
            top.add(_key(p.name))
        else:
            raise InvalidInputError(f"no notebook or folder at {printable(raw)}.")
    missing = sorted(sid for name, sid in names.items() if name not in top)
    return _flag_twins(found), missing
