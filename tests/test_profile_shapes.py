"""Property tests of the profiles beyond the paper (trapezoid, S-curve, spline) on random moves:
each joint's pieces meet the boundary positions and speeds and join without a jump; the peak
and lowest speeds the profile gives in closed form are the motion's; the acceleration and jerk
stay within what was asked; planned moves keep the floor in every command; and a batch is its
single calls to the last bit.

Every test is derandomised (the same examples on every run, no example database); hypothesis
prints the failing input when a property breaks."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import assume, given, note, settings
from hypothesis import strategies as st

import morolab as ml
from test_batch import assert_rows_match, ordinary_moves

REPEATABLE = settings(derandomize=True, database=None, deadline=None, max_examples=150)

#: The new profiles, with their parameters as a lesson would vary them.
SHAPES = {
    "trapezoid": ml.profile("trapezoid"),
    "trapezoid, cruise 1.1": ml.profile("trapezoid", cruise=1.1),
    "trapezoid, triangle": ml.profile("trapezoid", cruise=2.0),
    "trapezoid, accel 1500": ml.profile("trapezoid", accel=1500),
    "scurve": ml.profile("scurve"),
    "scurve, low limits": ml.profile("scurve", accel=600, jerk=6000),
    "spline": ml.profile("spline"),
}
SHAPE = st.sampled_from(sorted(SHAPES))


def finite(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


@st.composite
def boundaries(draw):
    """S segments of J joints: q0, q1 (°), v0, v1 (°/s, either sign), t1 (s)."""
    s, j = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    def values(kind):
        return np.array(draw(st.lists(kind, min_size=s * j, max_size=s * j))).reshape(s, j)

    q0 = values(finite(-180, 180))
    q1 = q0 + values(finite(-120, 120)) * values(st.booleans())  # some joints do not move
    t1 = np.array(draw(st.lists(finite(0.05, 3.0), min_size=s, max_size=s)))
    return q0, q1, values(finite(-80, 80)), values(finite(-80, 80)), t1


def dense(pieces: ml.profiles.Pieces, t1: np.ndarray, points: int = 4001):
    """q, v, a and jerk of every joint on a fine grid with every break on it: (times, S, J)."""
    grid = np.linspace(0.0, 1.0, points)[:, None] * t1[None, :]
    t = np.concatenate([grid[:, :, None] + 0 * pieces.breaks[None, :, :, 0],
                        np.moveaxis(pieces.breaks, -1, 0)], axis=0)  # (times, S, J)
    return t, [pieces.at(t, d) for d in range(4)]


def usable(profile, ends):
    """The joints the profile shapes (not those it refuses), (S, J)."""
    problems = profile.problems(*ends)
    return np.ones(ends[0].shape, dtype=bool) if problems is None else ~problems.joints


@REPEATABLE
@given(SHAPE, boundaries())
def test_pieces_meet_the_boundary_values_and_join(name, ends):
    """q and v at 0 and t1 are the boundary values; the breaks run from 0 to t1; every piece starts
    where the one before ends (position and speed; the acceleration too for the S-curve)."""
    profile = SHAPES[name]
    q0, q1, v0, v1, t1 = ends
    p = profile.pieces(*ends)
    ok = usable(profile, ends)
    assume(ok.any())
    scale = 1.0 + np.abs(q0) + np.abs(q1) + (np.abs(v0) + np.abs(v1)) * t1[:, None]
    np.testing.assert_array_equal(p.breaks[..., 0], 0.0)
    np.testing.assert_array_equal(p.breaks[..., -1], np.broadcast_to(t1[:, None], q0.shape))
    assert (np.diff(p.breaks, axis=-1) >= 0).all(), p.breaks
    start, end = p.at(0.0), p.at(t1[:, None])
    np.testing.assert_allclose(start[ok], q0[ok], atol=1e-9 * scale.max(), err_msg="q0")
    np.testing.assert_allclose(end[ok], q1[ok], atol=1e-9 * scale.max(), err_msg="q1")
    np.testing.assert_allclose(p.at(0.0, 1)[ok], v0[ok], atol=1e-9 * scale.max(), err_msg="v0")
    np.testing.assert_allclose(p.at(t1[:, None], 1)[ok], v1[ok], atol=1e-9 * scale.max(), err_msg="v1")
    for d in range(3 if profile.name == "scurve" else 2):
        tol = 1e-7 * scale.max() / t1.min() ** d
        for k in range(p.count - 1):  # piece k at its end against piece k + 1 at its start
            left = ml.evaluate(p.coefficients[..., k, :], p.lengths[..., k], d, outer=False)
            right = p.coefficients[..., k + 1, d] * math.factorial(d)
            np.testing.assert_allclose(left[ok], right[ok], atol=tol, err_msg=f"derivative {d} jumps at break {k + 1}")


@REPEATABLE
@given(SHAPE, boundaries())
def test_peak_and_lowest_speeds_are_the_motions(name, ends):
    """The profile's peak speed (closed form for the trapezoid and the S-curve) and lowest speed
    along the way are the extremes of its velocity, sampled densely with every break."""
    profile = SHAPES[name]
    p = profile.pieces(*ends)
    ok = usable(profile, ends)
    assume(ok.any())
    _, (q, v, a, j) = dense(p, ends[4])
    way = np.where(ends[1] < ends[0], -1.0, 1.0)
    peak, lowest = profile.peak_speed(*ends), profile.lowest_speed(*ends)
    sampled_peak, sampled_low = np.abs(v).max(axis=0), (v * way).min(axis=0)
    scale = 1e-6 * (1 + np.abs(v).max())
    np.testing.assert_allclose(peak[ok], sampled_peak[ok], atol=scale, err_msg="peak speed")
    np.testing.assert_allclose(lowest[ok], sampled_low[ok], atol=scale, err_msg="lowest speed")
    assert (peak[ok] >= sampled_peak[ok] - 1e-9 * (1 + sampled_peak[ok])).all()


@REPEATABLE
@given(SHAPE, boundaries())
def test_acceleration_and_jerk_stay_within_what_was_asked(name, ends):
    """An S-curve's acceleration and jerk, and an accelerating trapezoid's acceleration, stay
    within their limits; a cruising trapezoid ramps for 1 - 1/cruise of t1 at each end."""
    profile = SHAPES[name]
    p = profile.pieces(*ends)
    ok = usable(profile, ends)
    assume(ok.any())
    _, (q, v, a, j) = dense(p, ends[4])
    a_max, j_max = np.abs(a).max(axis=0), np.abs(j).max(axis=0)
    if profile.name == "scurve":
        assert (a_max[ok] <= profile.accel * (1 + 1e-9)).all(), (a_max, profile.accel)
        assert (j_max[ok] <= profile.jerk * (1 + 1e-9)).all(), (j_max, profile.jerk)
        np.testing.assert_allclose(p.at(0.0, 2)[ok], 0.0, atol=1e-9 * profile.accel)
        np.testing.assert_allclose(p.at(ends[4][:, None], 2)[ok], 0.0, atol=1e-6 * profile.accel)
    elif profile.name == "trapezoid" and profile.accel is not None:
        assert (a_max[ok] <= profile.accel * (1 + 1e-9)).all(), (a_max, profile.accel)
    elif profile.name == "trapezoid":
        share = 1 - 1 / profile.cruise
        t1 = ends[4][:, None]
        np.testing.assert_allclose(p.breaks[..., 1], share * t1 + 0 * ends[0])
        np.testing.assert_allclose(p.breaks[..., 2], (1 - share) * t1 + 0 * ends[0], rtol=1e-12)
    else:
        assert profile.name == "spline" and p.count == 1  # a cubic per segment: no limits of its own to keep


@settings(REPEATABLE, max_examples=100)
@given(SHAPE, st.lists(st.tuples(*[finite(-100, 100)] * 3), min_size=3, max_size=6), st.integers(1, 20),
       st.sampled_from(["paper", "morobot"]))
def test_every_command_keeps_the_floor(name, points, slots, servo):
    """A continuous move of each profile through random points: every slot of a moving joint is
    commanded at least v_min in its direction of travel, out of the dead band, and a joint that
    does not move gets PWM 0."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ml.MorolabWarning)
        try:
            move = ml.continuous_ptp(points, profile=SHAPES[name], servo=servo)
        except (ml.MotorLimitError, ml.NoMotionError) as err:
            note(f"refused: {err}")
            assume(False)
    sched = ml.schedule(move, slots)
    moving = move.moving[sched.segment]
    way = np.stack([np.sign(s.q1 - s.q0) for s in move.segments])[sched.segment]
    v_min = move.servos[0].v_min
    assert (np.abs(sched.velocity[moving]) >= v_min).all()
    assert (np.sign(sched.velocity[moving]) == way[moving]).all()
    assert (np.abs(sched.pwm[moving]) >= move.servos[0].pwm_min).all()
    assert (sched.pwm[~moving] == 0).all()


@settings(max_examples=40, deadline=None, derandomize=True, database=None)
@given(ordinary_moves(), SHAPE, st.sampled_from([None, 0.3]))
def test_a_batch_equals_its_single_moves_for_every_profile(moves, name, t1):
    """ptp_many with each new profile: row i is ml.schedule(ml.ptp(...), 10) to the last bit, and
    a refused row carries the single call's error class and sentence (a profile's own limits
    among them)."""
    starts, goals = moves
    batch = ml.ptp_many(starts, goals, profile=SHAPES[name], t1=t1)
    assert_rows_match(batch, starts, goals, 10, profile=SHAPES[name], t1=t1)


def test_a_batch_refuses_what_a_profile_cannot_shape_with_its_words():
    """Moves an S-curve of low limits cannot make in t1 are refused in the batch as ptp refuses
    them, with a ProfileLimitError; the others are planned."""
    tight = ml.profile("scurve", accel=300, jerk=3000)
    starts, goals = np.zeros((3, 2)), np.array([[90.0, 10.0], [30.0, 25.0], [60.0, 60.0]])
    batch = ml.ptp_many(starts, goals, profile=tight)
    assert batch.errors[0] is ml.ProfileLimitError and "cannot move 90°" in batch.reasons[0], batch.reasons[0]
    assert batch.ok[1]
    assert_rows_match(batch, starts, goals, 10, profile=tight)


@pytest.mark.parametrize("name", sorted(SHAPES))
def test_a_point_to_point_move_of_each_profile_starts_and_stops_at_the_rest_speed(name):
    move = ml.ptp([0, 0, 0], [53, 18, 30], profile=SHAPES[name])
    rest = ml.PAPER.v_min - ml.BOUNDARY_MARGIN
    np.testing.assert_allclose(move.at(0.0).v, rest, rtol=1e-12)
    np.testing.assert_allclose(move.at(move.duration).v, rest, rtol=1e-9)
    np.testing.assert_allclose(move.at(move.duration).q, [53, 18, 30], rtol=1e-12)
    assert move.profile == str(SHAPES[name])


def test_the_spline_is_c2_where_a_joint_keeps_its_direction():
    """Through via points a joint passes in the same direction, the spline's acceleration is
    continuous; eq 18-19's cubic jumps there."""
    points = [[0, 0], [40, 10], [50, 40], [90, 50], [120, 80]]
    for name, smooth in (("spline", True), ("cubic", False)):
        move = ml.continuous_ptp(points, profile=name)
        ends = np.array([s.at(s.t1).a for s in move.segments[:-1]])
        starts = np.array([s.at(0.0).a for s in move.segments[1:]])
        assert np.allclose(ends, starts, rtol=1e-9, atol=1e-6) == smooth, (name, ends, starts)


def test_a_trapezoid_given_too_little_acceleration_is_refused_naming_what_it_needs():
    with pytest.raises(ml.ProfileLimitError, match=r"joint 1 cannot move 60° in 0.7249 s .* at least 318.8 °/s²"):
        ml.ptp([0, 0], [60, 20], profile=ml.profile("trapezoid", accel=300))
    enough = ml.ptp([0, 0], [60, 20], profile=ml.profile("trapezoid", accel=320))
    assert enough.duration == pytest.approx(0.7249, abs=1e-4)


@pytest.mark.parametrize("make, words", [
    (lambda: ml.profile("trapezoid", cruise=1.0), r"the trapezoid profile's cruise must be a number more than 1 and"),
    (lambda: ml.profile("trapezoid", cruise=2.5), r"cruise must be a number more than 1 and at most 2"),
    (lambda: ml.profile("trapezoid", cruise=1.5, accel=800), r"takes a cruise or an accel, not both"),
    (lambda: ml.profile("trapezoid", accel=-5), r"the trapezoid profile's accel must be a number more than 0"),
    (lambda: ml.profile("scurve", jerk=float("nan")), r"the scurve profile's jerk must be a number more than 0"),
    (lambda: ml.profile("scurve", accel="fast"), r"accel must be a number more than 0 \(°/s²\), got 'fast'"),
    (lambda: ml.profile("scurve", speed=100), r"the scurve profile has no parameter 'speed': its parameters are accel"),
    (lambda: ml.profile("spline", knots=3), r"the spline profile has no parameter 'knots': its parameters are none"),
    (lambda: ml.profile(ml.profile("spline"), knots=3), r"give a profile's parameters by name"),
    (lambda: ml.profile(3), r"profile must be one of 'cubic', 'quintic', 'trapezoid', 'scurve', 'spline'"),
])
def test_bad_profile_parameters_are_refused_in_one_line(make, words):
    with pytest.raises(ml.InvalidInputError, match=words) as raised:
        make()
    assert "\n" not in str(raised.value)
