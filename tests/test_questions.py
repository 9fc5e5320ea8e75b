"""The lessons' checked questions (``ml.question``): strict about what counts as an answer, right
within the tolerance, wrong with a reason, a hint after two wrong tries, and a bank whose every
question can be answered."""

from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

import morolab as ml
from morolab.errors import InvalidInputError
from morolab.grading import question_bank  # noqa: F401  (fills the bank)
from morolab.grading.questions import QUESTIONS, check_quotes, question, reset_tries, tries


@pytest.fixture(autouse=True)
def _fresh():
    reset_tries()
    yield
    reset_tries()


def test_the_stub_is_not_yet_answered_and_costs_no_try():
    for stub in (..., None):
        verdict = question("L0.1", stub)
        assert verdict.status == "not yet answered" and "Replace the ..." in str(verdict)
    assert question("L0.1").status == "not yet answered"
    assert tries("L0.1") == 0


@pytest.mark.parametrize("answer", [0.6524, np.float64(0.6524), np.array(0.6524), [0.6524], (0.652,),
                                    sp.Float(0.6524), sp.Rational(18, 1) / sp.Float(27.59)])
def test_numbers_in_any_plain_form_count(answer):
    assert question("L0.1", answer).right


@pytest.mark.parametrize("answer, said", [
    ("0.652", "text"), (True, "True and False"), (np.bool_(True), "True and False"), (float("nan"), "finite"),
    (math.inf, "finite"), ([0.6, 0.7], "one number"), ([[[0.6]]], "nested"), (sp.Symbol("t1"), "cannot be turned"),
    (1 + 2j, "complex"), ({"t1": 0.65}, "xpected a number"), (np.array(["a"]), "array of"),
])
def test_what_is_not_a_number_is_said_and_does_not_count(answer, said):
    verdict = question("L0.1", answer)
    assert verdict.status == "not a number" and said in verdict.message and "does not count" in verdict.message
    assert tries("L0.1") == 0


def test_a_wrong_answer_says_why_and_the_hint_comes_after_two_tries():
    first = question("L0.1", 53 / 27.59)                     # a known mistake: joint 1's way
    assert first.status == "wrong" and "shortest way" in first.message and not first.details
    second = question("L0.1", 0.9)
    assert second.status == "wrong" and "too large" in second.message and "Hint" in str(second)
    assert tries("L0.1") == 2
    right = question("L0.1", 0.6524)
    assert right.right and "18 / 27.59" in right.message and "(try" not in str(right)


def test_a_choice_outside_the_options_is_not_a_try():
    verdict = question("L4.3", 5)
    assert verdict.status == "not a number" and "1: joint 1" in verdict.message and tries("L4.3") == 0
    assert question("L4.3", 2.5).status == "not a number"
    wrong = question("L4.3", 1)
    assert wrong.status == "wrong" and "longest way" in wrong.message


def test_an_unknown_question_names_the_questions():
    with pytest.raises(InvalidInputError, match="L0.1"):
        question("L99.1", 1.0)


def test_a_vector_answer_says_which_joint_is_off():
    want = ml.robot("rrr-scara").ik((161.37, -113.63, 0), branch="negative")
    off = want + [0, 0, 5]
    verdict = question("L1a.3", off)
    assert verdict.status == "wrong" and "joint 3 is off" in verdict.message


@pytest.mark.parametrize("key", sorted(QUESTIONS))
def test_every_question_in_the_bank_can_be_answered(key):
    q = QUESTIONS[key]
    want = q.value()
    assert len(want) == q.size
    assert question(key, list(want) if q.size > 1 else want[0]).right, key
    assert q.reasoning().strip() and q.hint.strip() and q.ask.strip()
    if q.choices:
        other = next(n for n in range(1, len(q.choices) + 1) if n != want[0])
        assert question(key, other).status == "wrong"
    else:
        off = [w + 10 * max(q.tol, q.rel * abs(w)) + 1.0 for w in want]
        assert question(key, off if q.size > 1 else off[0]).status == "wrong"
    for m in q.mistakes:  # a "mistake" that is the right answer would never be said
        value = m.value(want if q.size > 1 else want[0]) if callable(m.value) else m.value
        got = np.atleast_1d(np.asarray(value, float))
        assert not q.close(got, want), f"{key}: the mistake {value} is the right answer"


def test_the_text_agrees_with_the_computation_or_the_check_says_so():
    check_quotes({"0.652": 0.65241, "-25": -25.0, "37.05": 37.0508})
    with pytest.raises(AssertionError, match="the text says 0.650, the computation gives 0.65241"):
        check_quotes({"0.650": 0.65241})
    with pytest.raises(InvalidInputError):
        check_quotes({"1": "one"})


def test_a_verdict_reads_as_its_sentences():
    verdict = question("L2.2", 37.5)
    assert repr(verdict) == "Verdict('L2.2', 'right')"
    assert str(verdict).startswith("L2.2: right. 1.5 · 10 / 0.3")


def test_an_answer_rounded_to_the_digits_typed_is_right_and_a_coarser_one_is_not():
    reset_tries()
    for key, typed in (("L1.1", 27.6), ("L2.1", 83.3), ("L6.1", 36.7), ("L0.1", 0.65)):
        verdict = question(key, typed)
        assert verdict.right and "To the digits you gave" in verdict.message, (key, str(verdict))
    for key, typed in (("L1.1", 28), ("L0.1", 0.6), ("L6.1", 37)):  # rounded, but more than 0.5 % off
        assert question(key, typed).status == "wrong", (key, typed)


def test_known_mistakes_the_lessons_provoke_are_named():
    reset_tries()
    assert "the paper's 139" in str(question("L7.3", 139))
    assert "before rounding" in str(question("L5.1", round(float(QUESTIONS["L5.1"].value()[0]) + 0.13, 2)))
    assert "motor 2" in str(question("L1.1", 27.37))


def test_the_table_2_and_via_point_questions_name_the_answers_the_paper_suggests():
    reset_tries()
    # lesson 5: joint 3 peaks as fast in move 4, but does not move the tool centre point
    assert question("L5.4", 6).right and "only turns the tool" in str(question("L5.4", 4))
    # lesson 6: the paper's reversals were more accurate; the simulated run's are not
    assert question("L6.5", 2).right and "what the paper measured" in str(question("L6.5", 1))


def test_via_point_errors_read_the_run_at_the_planned_time_and_where_it_turned():
    # a recording made up by hand (one module's unit test): joint 1 turns back at the via point,
    # 1° past it; joint 2 passes through half a degree late
    from types import SimpleNamespace

    from morolab.recording import Recording

    t = np.linspace(0.0, 2.0, 2001)
    q = np.column_stack([11.0 * np.sin(np.pi * t / 2), 5.0 * t - 0.5])
    rec = Recording(t=t, pwm=np.zeros_like(q), q=q, readout=np.round(q), v=np.gradient(q, t, axis=0), tcp=None,
                    events=())
    move = SimpleNamespace(waypoints=np.array([[0.0, 0.0], [10.0, 5.0], [0.0, 10.0]]), breaks=np.array([0, 1, 2.0]))
    turn, through = rec.via_point_errors(move)
    assert (turn["kind"], through["kind"]) == ("reversal", "pass-through") and through["turned"] is None
    assert turn["at_time"] == pytest.approx(1.0) and turn["turned"] == pytest.approx(1.0, abs=1e-6)
    assert through["at_time"] == pytest.approx(-0.5)


def test_a_coordinate_answer_names_its_coordinates_not_joints():
    reset_tries()
    assert str(question("L1a.1", [139.9, 60])).endswith("y is off.")
    assert "z is off" in str(question("L7.1", [6.25, 10.625, 3]))
    assert "joint 1" in str(question("L1a.3", [0, 0, 0]))                      # servo angles are joints


def test_a_lesson_checks_its_quotes_in_a_fresh_interpreter():
    # a lesson that asks no question still reaches ml.check_quotes (the grading room is loaded on demand)
    import subprocess
    import sys

    code = "import morolab as ml; ml.check_quotes({'36': 36.2}); print(ml.question)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and "1 numbers its text quotes agree" in out.stdout, out.stderr
