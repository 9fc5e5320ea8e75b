"""Ruckig on the same motors (ml.peers): its time-optimal jerk-limited move becomes a Trajectory
whose pieces are Ruckig's own phases, scheduled through the same floor and PWM and played on the
simulator. Skipped, with the reason, where ruckig is not installed."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import morolab as ml

ruckig = pytest.importorskip("ruckig",
                             reason="ruckig is not installed: pip install -e '.[peers]' (the test extra has it)")


def _theirs(q0, q1, v, accel=ml.peers.RUCKIG_ACCEL, jerk=ml.peers.RUCKIG_JERK):
    n = len(q0)
    inp = ruckig.InputParameter(n)
    inp.current_position, inp.target_position = list(q0), list(q1)
    inp.current_velocity = inp.target_velocity = list(v)
    inp.current_acceleration = inp.target_acceleration = [0.0] * n
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [ml.PAPER.v_max] * n, [accel] * n, [jerk] * n
    out = ruckig.Trajectory(n)
    ruckig.Ruckig(n).calculate(inp, out)
    return out


@pytest.mark.parametrize("goal", [[53, 18, 30], [-90, 40, 5], [10, -10, 170]])
def test_the_pieces_are_ruckigs_own_motion(goal):
    move = ml.peers.ruckig_ptp([0, 0, 0], goal)
    rest = np.sign(goal) * (ml.PAPER.v_min - ml.BOUNDARY_MARGIN)
    theirs = _theirs([0, 0, 0], goal, rest)
    assert move.duration == theirs.duration and move.profile == "ruckig"
    for t in np.linspace(0, theirs.duration, 41):
        q, v, a = theirs.at_time(t)
        state = move.at(t)
        np.testing.assert_allclose(state.q, q, atol=1e-9)
        np.testing.assert_allclose(state.v, v, atol=1e-7)
        np.testing.assert_allclose(state.a, a, atol=1e-4)
    np.testing.assert_allclose(move.at(0.0).v, rest)
    np.testing.assert_allclose(move.at(move.duration).q, goal, atol=1e-9)


def test_it_keeps_the_limits_it_was_given_but_not_the_floor():
    move = ml.peers.ruckig_ptp([0, 0, 0], [80, 3, 30], accel=1500, jerk=20000)
    state = move.sample(4001)
    assert np.abs(state.a).max() <= 1500 * (1 + 1e-9) and np.abs(state.jerk).max() <= 20000 * (1 + 1e-9)
    assert (move.peak_velocity() <= ml.PAPER.v_max).all()
    sched = ml.schedule(move, 10)
    moving = move.moving[sched.segment]
    assert (np.abs(sched.velocity[moving]) >= ml.PAPER.v_min).all()  # the same floor as every plan
    assert sched.raised[:, 1].sum() > 0  # joint 2's 3° at Ruckig's pace is below v_min: the floor raises it


def test_a_move_longer_than_eq_16_allows_is_noted():
    move = ml.peers.ruckig_ptp([0, 0], [3, 100], accel=200, jerk=2000)
    assert move.duration > move.t1_max[0]
    assert move.notes and "longer than eq 16's t1,max" in move.notes[0]


def test_it_plays_on_the_simulated_motors_from_poses():
    move = ml.peers.ruckig_ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara")
    assert move.robot is not None and move.poses is not None
    sched = ml.schedule(move, 10)
    many = ml.simulate_many(sched, "rrr-scara", seeds=np.arange(8))
    assert np.isfinite(many.final_tcp_error_mm).all()


def test_without_ruckig_it_says_how_to_get_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ruckig", None)  # import ruckig now fails, as where it is not installed
    assert not ml.peers.ruckig_available()
    with pytest.raises(ml.InvalidInputError, match=r"needs the ruckig package, an optional extra: pip install ruckig"):
        ml.peers.ruckig_ptp([0], [10])
