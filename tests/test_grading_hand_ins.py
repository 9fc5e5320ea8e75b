"""The hand-in folder is hostile too: FIFOs, links, folders and oversized files named like
notebooks, ids that collide once made into file names, names a spreadsheet reads as formulas and
hand-ins named after classmates. Each folder is graded by the real ``morolab grade`` command (a
flat folder with a roster, a flat folder without one, and nbgrader's layout): the batch never
hangs, exits 0, gives every hand-in its row under the id the roster or the folders give it,
writes every output inside its folder by one writer each, and escapes every CSV cell."""

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

import morolab as ml

ROOT = Path(__file__).resolve().parents[1]
SOLVED = ROOT / "solutions" / "E1_profiles_and_time.ipynb"
BLANK = ROOT / "exercises" / "E1_profiles_and_time.ipynb"
FULL = f"{ml.grading.load_assignment('E1').possible:.1f}"  # a solved E1's score in the CSV

needs_sandbox = pytest.mark.skipif(
    ml.grading.protections() != [],
    reason="needs every sandbox layer (bubblewrap, root): " + "; ".join(ml.grading.protections()),
)


def _grade(tmp_path, *args, name="out"):
    out, feedback = tmp_path / f"{name}.csv", tmp_path / f"{name}-feedback"
    proc = subprocess.run([sys.executable, "-m", "morolab", "grade", *map(str, args), "--csv", str(out),
                           "--feedback", str(feedback), "--assignment", "E1", "-j", "2", "--quiet", "--seed", "4"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    raw = list(csv.reader(out.open(encoding="utf-8", newline="")))
    rows = [dict(zip(raw[0], r)) for r in raw[1:]]
    return rows, raw, feedback, proc


def _copy(source: Path, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(source.read_bytes())


def _fifo(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    os.mkfifo(path)


def _outputs_are_safe(feedback: Path, results: int) -> None:
    """Every file lies inside the feedback folder, is a regular file, one per result, and the
    summary is whole."""
    files = [p for p in feedback.rglob("*") if not p.is_dir()]
    root = feedback.resolve()
    assert all(root in p.resolve().parents and not p.is_symlink() for p in files), files
    assert (feedback / "summary.md").is_file() and (feedback / "summary.png").is_file()
    assert len([p for p in files if p.suffix == ".md" and p.parent != feedback]) == results


def _no_formulas(raw) -> None:
    for row in raw:
        for cell in row:
            assert not cell.lstrip(" ").startswith(("=", "+", "-", "@", "\t", "\r")), row


@needs_sandbox
def test_a_flat_folder_with_a_roster(tmp_path):
    subs = tmp_path / "hand-ins"
    _copy(SOLVED, subs / "alice_hw.ipynb")
    _copy(BLANK, subs / "bob_hw.ipynb")
    _copy(SOLVED, subs / "Alice_hw.ipynb")  # alice's file name in other letters: not alice's
    _copy(SOLVED, subs / "carl.ipynb")
    _fifo(subs / "dave.ipynb")
    (subs / "erin.ipynb").symlink_to(SOLVED)
    (subs / "fred.ipynb").mkdir()
    (subs / "gina.ipynb").write_bytes(b" " * (33 * 2**20))
    roster = tmp_path / "roster.csv"
    roster.write_text("student,notebook\nalice,alice_hw.ipynb\nbob,bob_hw.ipynb\n@SUM(1+1),carl.ipynb\n"
                      "dave,dave.ipynb\nerin,erin.ipynb\nfred,fred.ipynb\ngina,gina.ipynb\n-hal,hal.ipynb\n",
                      encoding="utf-8")
    rows, raw, feedback, _ = _grade(tmp_path, subs, "--roster", roster)
    by = {r["student"]: r for r in rows}
    assert sorted(by) == sorted(["alice", "bob", "unlisted:Alice_hw.ipynb", "'@SUM(1+1)", "dave", "erin", "fred",
                                 "gina", "'-hal"])
    assert by["alice"]["score"] == FULL and by["bob"]["score"] == "0.0" and by["'@SUM(1+1)"]["score"] == FULL
    assert "not on the roster" in by["unlisted:Alice_hw.ipynb"]["flags"]
    for who, why in (("dave", "a FIFO"), ("erin", "a symbolic link"), ("fred", "a folder"),
                     ("gina", "more than a notebook may")):
        assert by[who]["score"] == "0.0" and why in by[who]["problems"], by[who]
    assert by["'-hal"]["problems"] == "no notebook handed in"
    _no_formulas(raw)
    _outputs_are_safe(feedback, len(rows) - 1)  # hal handed nothing in
    full = f"Score: **{float(FULL):g} / {float(FULL):g}**"
    assert full in (feedback / "alice" / "E1.md").read_text(encoding="utf-8")  # alice's own, not replaced


@needs_sandbox
def test_a_flat_folder_whose_names_collide_or_read_as_formulas(tmp_path):
    subs = tmp_path / "hand-ins"
    for name in (".ipynb", "..ipynb", "summary.png.ipynb", "a b.ipynb", "a_b.ipynb", "+SUM(1).ipynb", "@cmd.ipynb",
                 "\tx.ipynb", "-1+2.ipynb", "A_B.ipynb"):
        _copy(SOLVED if name != "a_b.ipynb" else BLANK, subs / name)
    rows, raw, feedback, proc = _grade(tmp_path, subs)
    assert len(rows) == 10 and len({r["student"] for r in rows}) == 10
    by = {r["student"]: r for r in rows}
    assert by["a b"]["score"] == FULL and by["a_b"]["score"] == "0.0"
    assert {"'+SUM(1)", "'@cmd", "\\x09x", "'-1+2"} <= set(by)  # a tab in a name is shown as its escape
    _no_formulas(raw)
    _outputs_are_safe(feedback, 10)
    scores = sorted(p.read_text(encoding="utf-8").count(f"**0 / {float(FULL):g}**") for p in feedback.glob("*/*.md"))
    assert scores.count(1) == 1  # a_b's feedback is its own, not overwritten by "a b" or "A_B"


@needs_sandbox
def test_nbgraders_layout_with_links_fifos_and_twins(tmp_path):
    course = tmp_path / "course"
    sub = course / "submitted"
    _copy(SOLVED, sub / "alice" / "E1" / "E1.ipynb")
    (sub / "mallory").symlink_to(sub / "alice")  # a student's folder that is someone else's
    (sub / "nina").mkdir(parents=True)
    (sub / "nina" / "E1").symlink_to(ROOT / "solutions")  # an assignment folder that is the solutions
    _fifo(sub / "oscar" / "E1" / "E1.ipynb")
    _copy(SOLVED, sub / "summary.md" / "E1" / "E1.ipynb")
    _copy(SOLVED, sub / "=1+1" / "E1" / "E1.ipynb")
    _copy(SOLVED, sub / "pia" / "E1" / "a.ipynb")
    _copy(BLANK, sub / "pia" / "E1" / "b.ipynb")
    rows, raw, feedback, _ = _grade(tmp_path, course)
    by = {}
    for r in rows:
        by.setdefault(r["student"], []).append(r)
    assert sorted(by) == sorted(["alice", "mallory", "nina", "oscar", "summary.md", "'=1+1", "pia"])
    assert [r["score"] for r in by["alice"]] == [FULL] and by["summary.md"][0]["score"] == FULL
    for who in ("mallory", "nina"):
        assert by[who][0]["score"] == "0.0" and "symbolic link" in by[who][0]["problems"], by[who]
    assert "a FIFO" in by["oscar"][0]["problems"]
    assert sorted(r["score"] for r in by["pia"]) == ["0.0", FULL]
    assert all("2 hand-ins" in r["flags"] for r in by["pia"]), by["pia"]
    _no_formulas(raw)
    _outputs_are_safe(feedback, len(rows))
    assert len(list((feedback / "pia").glob("*.md"))) == 2


def test_reading_a_hand_in_never_follows_a_link_or_waits_on_a_fifo(tmp_path):
    from morolab.grading.hand_ins import HandInError, read_hand_in

    (tmp_path / "real.ipynb").write_text("{}", encoding="utf-8")
    (tmp_path / "link.ipynb").symlink_to(tmp_path / "real.ipynb")
    os.mkfifo(tmp_path / "fifo.ipynb")
    assert read_hand_in(tmp_path / "real.ipynb") == "{}"
    for name, why in (("link.ipynb", "a symbolic link"), ("fifo.ipynb", "a FIFO"), ("none.ipynb", "cannot be read")):
        with pytest.raises(HandInError, match=why):
            read_hand_in(tmp_path / name)


def test_feedback_paths_are_safe_and_one_per_result(tmp_path):
    from morolab.grading.reports import csv_cell, feedback_paths

    results = [{"student": s, "assignment": a, "notebook": "x.ipynb"} for s, a in
               (("..", "E1"), (".", "E1"), ("summary.md", "E1"), ("a/b", "E1"), ("a_b", "E1"), ("A_B", "E1"),
                ("alice", "E1"), ("alice", "E1"), ("alice", "../E1"), ("x" * 300, "E1"))]
    paths = feedback_paths(results, tmp_path)
    assert len({str(p).casefold() for p in paths}) == len(results)
    assert all(tmp_path in p.parents and p.name != "summary.md" and ".." not in p.parts for p in paths), paths
    assert all(len(part) <= 80 for p in paths for part in p.relative_to(tmp_path).parts)
    assert [csv_cell(v) for v in ("=1", "+1", "-1", "@1", "\t1", "\r1", " =1", "1", 2.5, "a\x1b[2Jb")] == [
        "'=1", "'+1", "'-1", "'@1", "\\x091", "\\x0d1", "' =1", "1", 2.5, "a\\x1b[2Jb"]


# ---- several hand-ins read at the same time ------------------------------------------------------
def test_hand_ins_read_at_the_same_time_each_get_their_own_reading(tmp_path):
    """The class's assignments are found by reading the hand-ins several at a time (threads, each
    with a reading process of its own): every set's solution, named so that no name tells its set,
    is found as its own set, as one at a time finds it. With one reading process shared by the
    threads, a thread took whichever reply came first, another hand-in's as often as not."""
    from morolab.grading.classroom import assignments_of
    from morolab.grading.hand_ins import find_submissions

    solutions = sorted((ROOT / "solutions").glob("*.ipynb")) * 3
    for i, path in enumerate(solutions):
        _copy(path, tmp_path / "hand-ins" / f"student{i:02d}.ipynb")
    subs, _ = find_submissions([tmp_path / "hand-ins"])
    subs = sorted(subs, key=lambda s: s.student)
    wanted = [path.stem.split("_")[0] for path in solutions]
    for jobs in (1, 2, 4):
        found = [a.name if a is not None else None for a in assignments_of(subs, jobs=jobs)]
        assert found == [ml.grading.load_assignment(w).name for w in wanted], jobs
