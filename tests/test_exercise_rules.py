"""The exercises grade fairly, as rules every exercise keeps, run in-process on the grader's own
cases (graded through the sandbox: tests/test_grading_exercise_attacks.py):

1. every rule a prompt states is one of its exercise's rules, found in the prompt's words, with a
   visible case and a hidden category, and every case checks one of them;
2. no degenerate answer earns anything: a zero, a constant the visible cases show, an input
   echoed back (or its size), and answers made of those, component by component, fail every
   hidden category (and every criterion) at every seed;
3. the grade is no lottery: an answer right but for one rule fails every hidden category of that
   rule at every seed, and the right answers pass every category at every seed.

The hidden categories are drawn as the grader draws them; the draws of one seed are kept for the
answers graded after the first (their inputs do not depend on the answer), so many answers and
seeds cost little.
"""

import itertools
import json
import re
from pathlib import Path

import nbformat
import numpy as np
import pytest

from exercise_answers import BREAKS_ONE_RULE, RIGHT
from morolab.grading import ASSIGNMENTS, EXERCISES, kit, sets_design
from morolab.grading.cases import Report, _local_call, case_generators, run_case, run_cases
from morolab.grading.runner import plain

ROOT = Path(__file__).resolve().parents[1]
GRADED = [key for key, ex in EXERCISES.items() if ex.kind == "function" and key != "stepping"]


# ---- 1. every rule a prompt states has a visible case and a hidden category -------------------
def _notebook_of(key: str, folder: str) -> Path:
    name = next(a.name for a in ASSIGNMENTS.values() if key in a.keys)
    return next((ROOT / folder).glob(f"{name}_*.ipynb"))


def _words(text: str) -> str:
    return " ".join(text.split())


def _prompt(key: str, folder: str) -> tuple[str, list[str]]:
    """The exercise's prompt in its notebook (the set's opening cell and the markdown cell before
    its function), and the items of that cell's list of rules."""
    cells = nbformat.read(_notebook_of(key, folder), as_version=4).cells
    function = EXERCISES[key].function
    at = next(i for i, c in enumerate(cells) if c.cell_type == "code" and f"def {function}(" in c.source)
    section = next(c.source for c in reversed(cells[:at]) if c.cell_type == "markdown")
    items = re.findall(r"^- (.*(?:\n  .*)*)", section, flags=re.M)
    return _words(cells[0].source + "\n" + section), [_words(item) for item in items]


@pytest.mark.parametrize("key", [k for k, ex in EXERCISES.items() if ex.kind == "function"])
def test_every_rule_the_prompt_states_has_a_visible_case_and_a_hidden_category(key):
    ex = EXERCISES[key]
    names = [r.name for r in ex.rules]
    assert names and len(set(names)) == len(names), f"{key}: its rules are {names}"
    for case in ex.cases:
        assert case.rule in names, f"{key}: the case {case.name!r} checks no rule of the prompt ({case.rule!r})"
    for rule in names:
        assert any(c.rule == rule and not c.hidden for c in ex.cases), f"{key}: no visible case checks {rule!r}"
        assert any(c.rule == rule and c.hidden for c in ex.cases), f"{key}: no hidden category checks {rule!r}"
    for folder in ("solutions", "exercises"):
        prompt, items = _prompt(key, folder)
        for rule in ex.rules:
            assert _words(rule.said) in prompt, f"{key}: the prompt ({folder}) does not state {rule.name!r}"
        for item in items:  # a rule in the prompt's list that the exercise does not know fails here
            assert any(_words(r.said) in item for r in ex.rules), f"{key}: the prompt's rule {item!r} has no cases"
    names = [c.name for c in ex.cases]
    assert len(names) == len(set(names)), f"{key}: two cases share a name, so a category is ambiguous"


# ---- the hidden categories, drawn once per seed -------------------------------------------------
class _Draws:
    """``drawn_set`` as the grader calls it, keeping each draw by its generator's state: a hidden
    category's inputs depend only on its generator, so the next answer graded at the same seed
    gets the same cases without drawing them again."""

    def __init__(self, real):
        self.real, self.kept, self.exercise = real, {}, None

    def __call__(self, one, count, needs, rng, valid=None):
        key = (self.exercise, json.dumps(rng.bit_generator.state, sort_keys=True, default=str), count, len(needs))
        if key not in self.kept:
            self.kept[key] = self.real(one, count, needs, rng, valid)
        return self.kept[key]


@pytest.fixture(scope="module")
def kept_draws():
    real = kit.drawn_set
    draws = _Draws(real)
    kit.drawn_set = sets_design.drawn_set = draws
    yield draws
    kit.drawn_set = sets_design.drawn_set = real


def _graded(key, function, params, seed) -> Report:
    """The exercise's hidden categories graded as the grader grades them at ``seed`` (the visible
    cases, which count nothing, left out)."""
    ex = EXERCISES[key]
    if isinstance(kit.drawn_set, _Draws):
        kit.drawn_set.exercise = key
    report, call = Report(ex.key, ex.title, ex.points), _local_call(function, ex)
    criteria = tuple(ex.criteria)
    for case, rng in zip(ex.cases, case_generators(ex, np.random.default_rng(seed))):
        if case.hidden:
            report.cases.append(run_case(case, call, rng, case.weight, params, criteria))
    return report


# ---- 2. no degenerate answer earns anything ------------------------------------------------------
SEEDS = range(6)


def _visible_answers(key) -> list:
    """What the right answer returns on the exercise's visible cases (the constants a student sees)."""
    ex = EXERCISES[key]
    right, params = RIGHT[key]
    seen = []

    def call(*args, backend=None):
        seen.append(plain(right(*args)))
        return seen[-1]

    run_cases(ex, call, np.random.default_rng(0), hidden=False, params=params)
    return seen


def _sources(args, width: int | None) -> list:
    """The scalar things a degenerate answer can say: 0, each argument that is a number, and its size."""
    out = [("zero", lambda a: 0.0)]
    for i, x in enumerate(args):
        if isinstance(x, (int, float)) and not isinstance(x, bool):
            out += [(f"argument {i + 1}", lambda a, i=i: a[i]), (f"|argument {i + 1}|", lambda a, i=i: abs(a[i]))]
    return out


def _degenerate(key):
    """Degenerate answers to exercise ``key``, by name: each constant the visible cases show, each
    argument echoed (a whole list too, where it has the answer's shape), and for an answer of up
    to three numbers every combination of a zero, a number argument, its size and the visible
    answers' numbers, component by component (for criteria, aligned: each criterion is judged on
    its own)."""
    visible = _visible_answers(key)
    right, _ = RIGHT[key]
    ex = EXERCISES[key]
    example = next(iter(_visible_args(key)))
    shape = np.shape(visible[0])
    answers = {f"the constant {json.dumps(v)[:40]}": (lambda v: lambda *a: v)(v) for v in visible}
    for i, x in enumerate(example):
        answers[f"argument {i + 1} echoed"] = (lambda i: lambda *a: a[i])(i)
        shape_of = (lambda i: lambda *a: np.broadcast_to(np.abs(a[i]) if np.ndim(a[i]) else abs(a[i]),
                                                         np.shape(plain(right(*a)))).tolist())(i)
        answers[f"|argument {i + 1}| in the answer's shape"] = shape_of
    answers["zeros of the answer's shape"] = lambda *a: np.zeros(np.shape(plain(right(*a)))).tolist()
    if len(shape) == 1 and shape[0] <= 3:
        per = []
        for j in range(shape[0]):
            seen = sorted({float(v[j]) for v in visible})
            per.append([(f"{s}", (lambda f: lambda a: f(a))(f)) for s, f in _sources(example, shape[0])]
                       + [(f"{c:g}", (lambda c: lambda a: c)(c)) for c in seen])
        combos = (zip(*[itertools.islice(itertools.cycle(p), max(map(len, per))) for p in per])
                  if ex.criteria else itertools.product(*per))
        for combo in combos:
            name = "[" + ", ".join(n for n, _ in combo) + "]"
            answers[name] = (lambda combo: lambda *a: [f(a) for _, f in combo])(combo)
    return answers


def _visible_args(key) -> list:
    ex = EXERCISES[key]
    _, params = RIGHT[key]
    seen = []

    def call(*args, backend=None):
        seen.append(args)
        return plain(RIGHT[key][0](*args))

    run_cases(ex, call, np.random.default_rng(0), hidden=False, params=params)
    return seen


@pytest.mark.parametrize("key", GRADED)
def test_no_degenerate_answer_earns_anything_from_any_hidden_category(key, kept_draws):
    """The red team's constants (E2's via 0, E11's 256, E8's [5, 0, 0]) and copies of an input
    (E1's [|v0|, 0], E3's [|a0|, 0]) earned part of a category whose draws fixed what they echo."""
    _, params = RIGHT[key]
    earned = []
    for name, answer in _degenerate(key).items():
        for seed in SEEDS:
            report = _graded(key, answer, params, seed)
            for c in report.cases:
                if c.hidden and (c.share > 0 or any(p["score"] > 0 for p in c.parts)):
                    earned.append(f"{name} at seed {seed}: {c.name} {c.share:.0%} "
                                  + "; ".join(f"{p['criterion']} {p['score']:.0%}" for p in c.parts if p["score"]))
    assert not earned, f"{key}: degenerate answers earned points:\n" + "\n".join(earned[:20])


# ---- 3. the grade is no lottery -------------------------------------------------------------------
LOTTERY_SEEDS = range(40)


@pytest.mark.parametrize("key", GRADED)
def test_a_right_answer_passes_every_hidden_category_at_every_seed(key, kept_draws):
    answer, params = RIGHT[key]
    for seed in LOTTERY_SEEDS:
        report = _graded(key, answer, params, seed)
        failed = [(c.name, c.message) for c in report.cases if not c.passed or c.uncounted]
        assert report.earned == report.points and not failed, (key, seed, failed)


@pytest.mark.parametrize("key, answer, params, rule", BREAKS_ONE_RULE,
                         ids=[f"{k}-{r}-{i}" for i, (k, _, _, r) in enumerate(BREAKS_ONE_RULE)])
def test_an_answer_without_one_rule_fails_its_hidden_categories_at_every_seed(key, answer, params, rule,
                                                                               kept_draws):
    """E4 without the m3 wrap scored 0/3 at seeds 1-3 and 3/3 at 38; E2 without the floor of 8
    2/2 at seed 1 and 0/2 at seed 4: a category whose draws only sometimes need its rule."""
    ex = EXERCISES[key]
    categories = [c.name for c in ex.cases if c.hidden and c.rule == rule]
    passed = []
    for seed in LOTTERY_SEEDS:
        report = _graded(key, answer, params, seed)
        passed += [f"seed {seed}: {c.name}" for c in report.cases if c.name in categories and c.passed]
    assert not passed, f"{key} without {rule!r} passed its categories: {passed[:10]}"


def test_e8_passes_over_only_slot_counts_that_cannot_draw_the_staircase():
    """E8's check that one k alone explains a schedule plays a slot count only where it has a
    boundary at every step of the staircase: every k that draws the same staircase (the schedule's
    own, and any other) has one, so passing over the rest changes no verdict."""
    rng = np.random.default_rng(25)
    draws = [sets_design._choice_draw(k_range=(1, 61), resting=0.3)(rng) for _ in range(20)]
    played = 0
    for q0, q1, profile, boundary, k, t1 in draws:
        move = sets_design._planned(q0, q1, profile, boundary, t1)
        times = sets_design._instants(move)
        mine = sets_design._staircase(move, k, times)
        steps = np.flatnonzero(np.abs(np.diff(mine)) > 1e-9) + 1
        for j in range(1, 61):
            if np.allclose(mine, sets_design._staircase(move, j, times), rtol=0, atol=1e-9):
                assert sets_design._bounds_every_step(steps, j), (q0, q1, profile, boundary, k, t1, j)
        played += sum(sets_design._bounds_every_step(steps, j) for j in range(1, 61))
    assert played < 20 * 60 / 2  # and it passes over most of them
