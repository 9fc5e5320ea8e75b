"""ptp_many: the same rules and the same results as N single ptp + schedule calls, refusals per
move, and bad input refused for the whole batch with a clear message."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import event, example, given, settings
from hypothesis import strategies as st

import morolab as ml


def _single(start, goal, slots, **kw):
    """What one ptp + schedule call gives: (trajectory, schedule) or the error it raises."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.SmallMoveWarning)
        try:
            move = ml.ptp(start, goal, **kw)
            return move, ml.schedule(move, slots)
        except ml.MorolabError as err:
            return err, None


def assert_same_bits(mine, theirs, what: str) -> None:
    """Equal to the last bit: the same dtype, shape and bytes (so -0.0 is not 0.0, and NaN is NaN)."""
    a, b = np.asarray(mine), np.asarray(theirs)
    assert (a.dtype, a.shape) == (b.dtype, b.shape), f"{what}: {a.dtype} {a.shape} against {b.dtype} {b.shape}"
    assert np.ascontiguousarray(a).tobytes() == np.ascontiguousarray(b).tobytes(), f"{what}: {a!r} against {b!r}"


SEGMENT_FIELDS = ("t1", "q0", "q1", "v0", "v1", "a0", "a1")
SCHEDULE_ARRAYS = ("t", "sample_t", "planned", "velocity", "pwm", "raised", "segment", "start", "goal")


def assert_rows_match(batch, starts, goals, slots=10, **kw):
    """Every row of the batch is the single ptp + schedule call's result to the last bit, or its
    refusal: the same error class and the same sentence."""
    starts = np.broadcast_to(np.asarray(starts, dtype=float), np.shape(goals))
    for i, (a, b) in enumerate(zip(starts, np.asarray(goals, dtype=float))):
        move, sched = _single(a, b, slots, **kw)
        if isinstance(move, ml.MorolabError):
            assert not batch.ok[i], f"move {i}: the single call refused ({move}) but the batch planned it"
            assert batch.errors[i] is type(move) and batch.reasons[i] == str(move), (i, batch.reasons[i], str(move))
            with pytest.raises(type(move)) as raised:
                batch.trajectory(i)
            assert str(raised.value) == str(move)
            continue
        assert batch.ok[i], f"move {i}: the batch refused ({batch.reasons[i]}) what the single call planned"
        assert batch.errors[i] is None and batch.reasons[i] == ""
        got = batch.trajectory(i)
        for name in SEGMENT_FIELDS:
            assert_same_bits(getattr(got.segments[0], name), getattr(move.segments[0], name), f"move {i}: {name}")
        for name in ("breaks", "coefficients"):
            assert_same_bits(getattr(got.segments[0].pieces, name), getattr(move.segments[0].pieces, name),
                             f"move {i}: the pieces' {name}")
        for name in ("moving", "t1_max", "poses"):
            assert_same_bits(getattr(got, name), getattr(move, name), f"move {i}: {name}")
        assert got.notes == move.notes and repr(got) == repr(move) and got.robot is move.robot
        mine = batch.schedule(i)
        for name in SCHEDULE_ARRAYS:
            assert_same_bits(getattr(mine, name), getattr(sched, name), f"move {i}: schedule's {name}")
        assert (mine.duration, mine.slots, mine.sampling, mine.servos) == (sched.duration, sched.slots, sched.sampling,
                                                                         sched.servos)
        assert repr(mine) == repr(sched)


joint_moves = st.lists(
    st.tuples(*[st.one_of(st.floats(-100, 100), st.sampled_from([0.0, 0.4, -0.9, 1.0, 150.0]))] * 6),
    min_size=1, max_size=12,
)


@settings(max_examples=60, deadline=None)
@given(joint_moves, st.sampled_from(sorted(ml.profiles.PROFILES)), st.sampled_from([None, 0.05, 0.3, 1.0]),
       st.sampled_from(["paper", "morobot"]), st.integers(1, 12))
# ptp once took t1 as t1,max * (t1 / t1,max), an ulp off the batch's t1: this peak printed 2670.3, not 2670.2
@example([(72.79, 0.0, 0.0, 1.0, 0.0, 0.0)], "quintic", 0.05, "paper", 1)
def test_a_batch_equals_its_single_moves(rows, profile, t1, servo, slots):
    rows = np.array(rows)
    starts, goals = rows[:, :3], rows[:, 3:]
    batch = ml.ptp_many(starts, goals, profile=profile, t1=t1, servo=servo, slots=slots)
    assert len(batch) == len(rows)
    assert_rows_match(batch, starts, goals, slots, profile=profile, t1=t1, servo=servo)


@st.composite
def ordinary_moves(draw):
    """Moves as an ordinary workload has them, unfiltered: start and goal uniform in [-90, 90]°
    per joint, so some are too fast for the servo; a joint may also move less than a degree
    (held) or not at all, and a move may have no joint that moves a whole degree."""
    n = draw(st.integers(1, 40))
    angle = st.floats(-90, 90, allow_nan=False)
    twitch = st.one_of(st.just(0.0), st.floats(-0.999, 0.999, allow_nan=False))
    starts = np.array(draw(st.lists(st.tuples(angle, angle, angle), min_size=n, max_size=n)))
    goals = starts.copy()
    for i in range(n):
        for j in range(3):
            small = draw(st.integers(0, 5)) == 0  # one joint in six twitches or holds
            goals[i, j] = starts[i, j] + draw(twitch) if small else draw(angle)
    return starts, goals


@settings(max_examples=60, deadline=None)
@given(ordinary_moves(), st.sampled_from(["cubic", "quintic"]))
# refused for speed, a joint held, and no joint moving a whole degree, in one batch
@example((np.array([[-90.0, 0, 90], [10, 20, 30], [5, 5, 5]]),
          np.array([[90.0, 1, -90], [10.4, 60, -30], [5.5, 5, 4.2]])), "cubic")
def test_an_ordinary_workload_equals_its_single_moves(moves, profile):
    """ptp_many on unfiltered moves: row i is ml.schedule(ml.ptp(starts[i], goals[i]), 10) to the
    last bit, and a refused row carries the single call's error class and sentence."""
    starts, goals = moves
    batch = ml.ptp_many(starts, goals, profile=profile)
    np.testing.assert_array_equal(batch.reasons.codes != 0, ~batch.ok)
    for name in sorted({e.__name__ for e in batch.errors if e is not None} | ({"held"} if any(batch.notes) else set())):
        event(name)  # --hypothesis-show-statistics: how many examples had each
    assert_rows_match(batch, starts, goals, 10, profile=profile)


def test_the_reasons_are_worded_only_when_read(monkeypatch):
    """A batch keeps a code and numbers per refused move; the sentence is made when read, once."""
    worded = []

    def counted(*args, **kwargs):
        worded.append(args)
        return ml.planner.moves.speed_words(*args, **kwargs)

    monkeypatch.setattr(ml.planner.batch_plan, "speed_words", counted)
    batch = ml.ptp_many([0, 0, 0], [[90, 1, 1], [53, 18, 30], [-90, -2, 1]])
    assert list(batch.ok) == [False, True, False] and worded == []
    assert batch.reasons.codes[0] == batch.reasons.codes[2] != 0
    kind = batch.reasons.kinds[batch.reasons.codes[2] - 1]
    assert kind.error is ml.MotorLimitError and list(kind.rows) == [0, 2] and kind.numbers["joint"].tolist() == [0, 0]
    first = batch.reasons[2]
    assert first.startswith("joint 1 would need") and len(worded) == 1
    assert batch.reasons[-1] is first and len(worded) == 1  # kept, not worded again
    assert batch.reasons[:2] == [batch.reasons[0], ""] and len(worded) == 2
    assert repr(batch.reasons) == "Reasons(3 moves, 2 refused)"
    assert list(batch.errors) == [ml.MotorLimitError, None, ml.MotorLimitError]
    assert batch.errors[1:] == [None, ml.MotorLimitError]
    assert repr(batch.notes) == "Notes(3 moves, 0 with held joints)" and batch.notes[1] == ()
    with pytest.raises(IndexError, match="move 3 is not in this batch of 3"):
        batch.reasons[3]


def test_every_kind_of_refusal_is_reported_per_move():
    goals = np.array([[53, 18, 30], [0.5, 0.2, 0], [200, 1, 1], [90, 90, 90], [30, 10, 5]], dtype=float)
    # one t1 per move: fits; nothing moves; longer than t1,max (1° at v_min); too fast; fits
    per_move = ml.ptp_many([0, 0, 0], goals, t1=[0.6524, 0.1, 0.2, 0.05, 0.18])
    assert {i: name for i, name, _ in per_move.refused} == {1: "NoMotionError", 2: "TravelTimeError", 3: "MotorLimitError"}
    for i, t1 in enumerate([0.6524, 0.1, 0.2, 0.05, 0.18]):
        alone = ml.ptp_many([0, 0, 0], goals[i : i + 1], t1=t1)
        assert (alone.reasons[0], alone.ok[0]) == (per_move.reasons[i], per_move.ok[i])
        assert_rows_match(alone, [0, 0, 0], goals[i : i + 1], t1=t1)


def test_poses_are_solved_as_ptp_solves_them():
    robot = ml.robot("rrr-scara")
    rng = np.random.default_rng(3)
    targets = np.column_stack([rng.uniform(-250, 250, 60), rng.uniform(-250, 250, 60), np.zeros(60)])
    start = [209.0, 0.0, 0.0]
    batch = ml.ptp_many(start, targets, robot=robot, profile="quintic")
    assert 0 < batch.ok.sum() < len(targets)  # some targets are out of reach
    assert {name for _, name, _ in batch.refused} <= {"UnreachableError", "NoMotionError", "MotorLimitError"}
    assert_rows_match(batch, start, targets, robot=robot, profile="quintic")
    assert batch.trajectory(int(np.argmax(batch.ok))).robot is robot


@pytest.mark.parametrize("name", sorted(ml.ROBOTS))
def test_every_robots_poses_are_planned_as_ptp_plans_them(name):
    """Poses of every robot, some moves with a joint that moves less than a degree (held) or
    goals out of reach: row for row the single calls' results or refusals."""
    robot = ml.robot(name)
    rng = np.random.default_rng(5)
    q0 = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (80, robot.joints))
    q1 = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (80, robot.joints))
    twitch = rng.random(q1.shape) < 0.2
    q1 = np.where(twitch, q0 + rng.uniform(-0.9, 0.9, q1.shape), q1)
    keep = robot.within_limits(q0) & robot.within_limits(q1)
    starts, goals = robot.fk(q0[keep]), robot.fk(q1[keep])
    goals[::9] *= 3  # far out of reach
    batch = ml.ptp_many(starts, goals, robot=robot)
    assert batch.ok.any() and not batch.ok.all() and any(batch.notes)
    assert_rows_match(batch, starts, goals, robot=robot)


class DiscScara(type(ml.robot("rrr-scara"))):
    """The RRR SCARA with one more rule, not linear in the joints: q1 and q2 within a disc."""

    name = "disc-scara"

    def _extra_ok(self, q):
        return q[..., 0] ** 2 + q[..., 1] ** 2 <= 80.0**2

    def _extra_problem(self, q):
        return f"q1² + q2² would be {q[0] ** 2 + q[1] ** 2:.5g}, beyond 80²"


@pytest.mark.parametrize("robot, forbidden, words", [
    # joint 2 moves less than a degree and holds, which leaves the goal's elbow (90 - q2 - q3) at 19.74°
    ("palletiser", [[79.86000334687385, 222.2922266508021, 98.86293475883298],
                    [60.3061948620629, 19.624529692053994, 24.8372435691397]],
     "the waypoints (row 1) (21.3108, 52.1632, 18.0939)° is not allowed on the palletiser"),
    # both ends inside the disc, the motion between them not: the joints' profiles differ
    (DiscScara(), [[87.76849239205964, -157.73372758122156, -6.54824485781532],
                   [136.66028304020674, -126.37330756990565, -129.97912137428742]],
     "the planned motion breaks the disc-scara's limits at t = 0.2767 s although every waypoint is inside"),
])
def test_a_move_the_robots_rules_forbid_is_refused_as_ptp_refuses_it(robot, forbidden, words):
    """A robot's rule beyond its joint ranges can break at a goal whose held joint keeps its
    start, or on the way between allowed ends: such a move is refused with ptp's words (its
    waypoint check, then its motion check), the others are planned as ptp plans them."""
    robot = ml.robot(robot)
    rng = np.random.default_rng(0)
    q = rng.uniform(robot.limits[:, 0], robot.limits[:, 1], (400, robot.joints))
    poses = robot.fk(q[robot.within_limits(q)])
    half = len(poses) // 2
    starts, goals = np.vstack([poses[:half], forbidden[:1]]), np.vstack([poses[half : 2 * half], forbidden[1:]])
    batch = ml.ptp_many(starts, goals, robot=robot)
    assert batch.errors[-1] is ml.UnreachableError and batch.reasons[-1].startswith(words)
    assert batch.ok.any() and "MotorLimitError" in {name for _, name, _ in batch.refused}
    assert_rows_match(batch, starts, goals, robot=robot)


def test_a_batch_plays_on_the_simulator_like_its_single_moves():
    batch = ml.ptp_many([0, 0, 0], [[53, 18, 30], [-40, 20, 60]])
    sim = ml.SimBackend("rrr-scara", seed=2)
    for i in range(len(batch)):
        a = sim.run(batch.schedule(i)).q
        b = sim.run(ml.schedule(ml.ptp(batch.start[i], batch.goal[i]), 10)).q
        np.testing.assert_array_equal(a, b)


def test_a_batch_reads_well():
    batch = ml.ptp_many([0, 0], [[30, 10], [0.1, 0.1]])
    assert repr(batch) == "MoveBatch(2 cubic PTP moves, 2 joints, k = 10: 1 planned, 1 refused; t1 0.3625 to 0.3625 s)"
    d = batch.to_dict()
    assert d["t1"][1] is None and d["refused"][0]["error"] == "NoMotionError"
    peaks = batch.peak_velocity()
    assert np.isnan(peaks[1]).all() and peaks[0] == pytest.approx(batch.trajectory(0).peak_velocity())
    fig = batch.plot()
    assert len(fig.axes) == 2
    assert len(batch.schedules()) == 1
    with pytest.raises(IndexError, match="move 5 is not in this batch of 2"):
        batch.trajectory(5)


@pytest.mark.parametrize(
    "starts, goals, kw, message",
    [
        ([0, 0], [[1, 2, 3]], {}, "same columns"),
        ([[0, 0]] * 3, [[10, 10]] * 2, {}, "3 moves and goals 2"),
        ([0, 0], [[10, 10]], {"t1": -1}, "t1 must be a positive time"),
        ([0, 0], [[10, 10]], {"slots": 0}, "slots must be at least 1"),
        ([0, 0], [[10, 10]], {"profil": "cubic"}, "has no option 'profil'"),
        ([0, 0], [[10, 10]], {"branch": "left"}, "needs robot"),
        ([150, 0], [[160, 0, 0]], {"robot": "rrr-scara"}, "same columns"),
        ([0, 0], [[np.nan, 10]], {}, "must be finite"),
    ],
)
def test_bad_input_refuses_the_whole_batch_clearly(starts, goals, kw, message):
    with pytest.raises(ml.InvalidInputError, match=message):
        ml.ptp_many(starts, goals, **kw)


def test_the_batch_is_the_same_whatever_its_chunks(monkeypatch):
    rng = np.random.default_rng(8)
    starts = rng.uniform(-90, 90, (50, 3))
    goals = starts + rng.choice([0.3, 2.0, 30.0, 120.0], (50, 3)) * rng.choice([-1, 1], (50, 3))
    whole = ml.ptp_many(starts, goals, t1=0.4)
    assert 0 < whole.ok.sum() < 50
    monkeypatch.setattr(ml.planner.batch_plan, "MOVES_PER_CHUNK", 7)
    parts = ml.ptp_many(starts, goals, t1=0.4)
    assert parts.reasons == whole.reasons and parts.notes == whole.notes
    for name in ("ok", "t1", "t1_max", "coefficients", "pwm", "velocity", "raised", "slot_t", "goal", "moving"):
        np.testing.assert_array_equal(getattr(parts, name), getattr(whole, name), err_msg=name)


@settings(max_examples=40, deadline=None)
@given(joint_moves, st.sampled_from(["cubic", "quintic"]), st.sampled_from(["paper", "morobot", "mixed"]),
       st.sampled_from(["midpoint", "start", "end"]))
def test_the_commands_are_the_servos_own_pwm(rows, profile, servo, sampling):
    """Schedules and batches turn their floored velocities into PWM on the planner's fast path;
    it gives exactly what each joint's Servo.to_pwm gives for those velocities."""
    servos = (ml.PAPER, ml.MOROBOT, ml.Servo.paper(1)) if servo == "mixed" else servo
    rows = np.array(rows)
    batch = ml.ptp_many(rows[:, :3], rows[:, 3:], profile=profile, servo=servos, sampling=sampling)
    for i in np.flatnonzero(batch.ok):
        sched = batch.schedule(int(i))
        for j, s in enumerate(batch.servos):
            own = s.to_pwm(sched.velocity[:, j])
            np.testing.assert_array_equal(sched.pwm[:, j], own, err_msg=f"move {i}, joint {j}")
