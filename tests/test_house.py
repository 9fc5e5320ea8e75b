"""What the house's design promises, as behaviour: one planner whose formulas the public functions
share, an options object, pure results, one word for one thing, backends from URLs behind an
interface every backend meets, and robots that say how they are drawn."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import morolab as ml
from morolab.backend import Backend


# ---- one planner, one formula ---------------------------------------------------------------
def test_the_planner_passes_via_points_with_the_public_eq_18_19():
    """Where a joint keeps its direction, the robot's via velocity is ml.via_velocities's."""
    rng = np.random.default_rng(4)
    for _ in range(20):
        points = np.cumsum(rng.uniform(-40, 40, (5, 3)), axis=0)
        points[np.abs(np.diff(points, axis=0, prepend=points[:1] - 10)) < 1.5] += 3.0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ml.SmallMoveWarning)
            move = ml.continuous_ptp(points, t1=None)
        heuristic = ml.via_velocities(move.waypoints, move.breaks)
        planned = np.array([seg.v1 for seg in move.segments[:-1]])
        through = heuristic[1:-1] != 0
        np.testing.assert_allclose(planned[through], heuristic[1:-1][through], err_msg="eq 18-19 differ")
        rest = move.servos[0].v_min - move.boundary_margin
        np.testing.assert_allclose(np.abs(planned[~through & move.moving[:-1]]), rest)


def test_options_and_keywords_plan_the_same_move():
    options = ml.PlanOptions(profile="quintic", servo="morobot", t1=0.4, boundary_margin=1.0)
    a = ml.ptp([0, 0], [30, 12], options=options)
    b = ml.ptp([0, 0], [30, 12], profile="quintic", servo="morobot", t1=0.4, boundary_margin=1.0)
    np.testing.assert_array_equal(a.segments[0].coefficients, b.segments[0].coefficients)
    assert ml.continuous_ptp([[0], [20], [40]], options=options, t1=None).profile == "quintic"
    assert ml.ptp([0], [30], options=options, profile="cubic").profile == "cubic"  # keyword wins


def test_an_unknown_planning_keyword_names_the_known_ones():
    with pytest.raises(ml.InvalidInputError, match=r"ptp\(\) has no option 'profle'.*profile, servo, t1"):
        ml.ptp([0], [30], profle="quintic")
    with pytest.raises(ml.InvalidInputError, match="options must be a PlanOptions"):
        ml.ptp([0], [30], options={"profile": "quintic"})


def test_profile_names_are_checked_everywhere():
    with pytest.raises(ml.InvalidInputError, match="profile must be one of 'cubic', 'quintic', 'trapezoid', 'scurve', "
                                                   "'spline'.*got 'Quintic'"):
        ml.profile("Quintic")
    with pytest.raises(ml.InvalidInputError, match="profile must be one of"):
        ml.PlanOptions(profile="septic").resolve(1)
    with pytest.raises(ml.InvalidInputError, match="profile must be one of"):
        ml.ptp_many([0], [[10]], profile="septic")


def test_linear_takes_a_resolution_or_a_count_not_both():
    start, goal = [188.92, -3.77, 0], [137.38, 67.23, 0]
    assert ml.linear(start, goal, robot="rrr-scara", n=8).path.n == 8
    assert ml.linear(start, goal, robot="rrr-scara").path.resolution == 5.0  # the paper's default
    with pytest.raises(ml.InvalidInputError, match="exactly one of resolution"):
        ml.linear(start, goal, robot="rrr-scara", n=8, resolution=10)


# ---- pure results, one word for one thing ---------------------------------------------------
def test_a_trajectory_is_scheduled_by_the_planner_and_says_so():
    move = ml.ptp([0], [10])
    with pytest.raises(AttributeError, match=r"ml.schedule\(trajectory, slots=10\)"):
        move.schedule(10)
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        move.nonsense  # noqa: B018


def test_slots_are_per_segment_and_rows_count_them_all():
    move = ml.continuous_ptp([[0, 0], [30, 20], [60, 10]])
    sched = ml.schedule(move, slots=4)
    assert sched.slots == 4 and sched.segments == 2 and sched.rows == 8 == len(sched.t)
    assert repr(sched).startswith("Schedule(2 segments x 4 slots, 2 joints")


def test_a_schedule_with_its_own_sampling_name_still_has_a_repr():
    # the closed loop's calibration pattern is a Schedule sampled at none of the standard instants
    sched = ml.schedule(ml.ptp([0], [10]), slots=2)
    fields = {name: getattr(sched, name) for name in sched.__dataclass_fields__}
    pattern = type(sched)(**dict(fields, sampling="calibration pattern"))
    assert "sampling at 'calibration pattern'" in repr(pattern)
    assert "sampling at slot midpoints" in repr(sched)


def test_t1_max_is_always_one_segments_longest_time():
    move = ml.continuous_ptp([[0, 0], [30, 20], [60, 10]])
    for (a, b), limit in zip(zip(move.waypoints[:-1], move.waypoints[1:]), move.t1_max):
        assert ml.t1_max(a, b) == pytest.approx(limit)
    assert "t1,max per segment 0.7249, 0.3625 s" in repr(move)


def test_stops_mean_stop_and_go_in_the_repr_and_the_metrics():
    sim = ml.SimBackend("rrr-scara", seed=0)
    clean = sim.run(ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30]), 10))
    assert clean.metrics()["stops"] == 0 and repr(clean).endswith("0 stops)")
    stepping = ml.linear_stepping(sim, [161.37, -113.63, 0], [161.37, -73.63, 0])
    n = stepping.metrics()["stops"]
    assert n > 3 and repr(stepping).endswith(f"{n} stops)")


# ---- backends: one interface, built from URLs ------------------------------------------------
def test_a_backend_must_implement_the_whole_interface():
    class Half(Backend):
        def reset(self, q): ...
        def send(self, pwm): ...
        def move_to(self, q, speed_rpm=25.0): ...
        def wait(self, seconds): ...
        def angles(self): ...
        def now(self): ...
        def recording(self, **extra): ...

    with pytest.raises(TypeError, match="close.*is_still|is_still.*close"):
        Half()


def test_a_backend_closes_on_leaving_its_with_block():
    with ml.open_backend("sim:rrr-scara") as sim:
        sim.reset([0, 0, 0])
        sim.send([40, 40, 40])
        sim.wait(0.1)
        assert not sim.is_still()
    sim.wait(0.5)  # closing sent PWM 0: the joints coast to a stop
    assert sim.is_still() and sim.recording().pwm[-1].tolist() == [0, 0, 0]


def test_urls_build_the_same_backend_as_the_constructor():
    a = ml.open_backend("sim:palletiser?seed=7&dt=0.0005")
    b = ml.SimBackend("palletiser", seed=7, dt=0.0005)
    assert repr(a) == repr(b) and a.servos == b.servos
    assert ml.open_backend("sim", robot="delta-2d").robot.name == "delta-2d"
    assert ml.open_backend("sim:rrr-scara?seed=none").servos != ml.open_backend("sim:rrr-scara?seed=none").servos


@pytest.mark.parametrize(
    "url, message",
    [
        ("usb:/dev/ttyACM0", "unknown backend 'usb'.*sim:..., serial:..., simavr:..."),
        ("sim:rrr-scara?seed=x", "seed='x' is not a valid seed"),
        ("sim:rrr-scara?speed=3", "has no parameter 'speed': a sim backend takes dt, robot, seed"),
        ("", "a backend URL is text"),
        ("sim:hexapod", "hexapod"),
    ],
)
def test_a_bad_url_says_what_is_wrong(url, message):
    with pytest.raises(ml.MorolabError, match=message):
        ml.open_backend(url)


def test_a_real_port_is_never_opened_under_test(monkeypatch):
    monkeypatch.setenv("MOROLAB_TEST", "1")
    with pytest.raises(ml.relay.RelayError, match="off limits while the test suite runs"):
        ml.open_backend("serial:/dev/ttyACM0")


def test_the_environment_picks_the_lessons_backend(monkeypatch):
    monkeypatch.setenv("MOROLAB_BACKEND", "sim:?seed=5")
    backend = ml.default_backend("palletiser", seed=0)
    assert backend.robot.name == "palletiser"
    assert backend.servos == ml.SimBackend("palletiser", seed=5).servos  # the URL's seed wins
    monkeypatch.setenv("MOROLAB_BACKEND", "serial")
    monkeypatch.setenv("MOROLAB_TEST", "1")
    with pytest.raises(ml.relay.RelayError, match="off limits"):
        ml.default_backend("rrr-scara")


def test_a_new_backend_is_one_registration(monkeypatch):
    made = []

    def factory(path, params):
        made.append((path, params))
        return ml.SimBackend(path or "rrr-scara", seed=params.get("seed", 0))

    monkeypatch.setitem(ml.urls.BACKENDS, "lab", ml.urls.BACKENDS["sim"])
    ml.register_backend("lab", factory, {"seed": int})
    assert ml.open_backend("lab:rrp-scara?seed=3").robot.name == "rrp-scara"
    assert made == [("rrp-scara", {"seed": 3})]


# ---- one shape for playing: every controller meets one interface ----------------------------
CONTROLLERS = {
    "open loop": lambda: ml.OpenLoop(slots=10),
    "stepping": lambda: ml.Stepping(),
    "closed loop": lambda: ml.ClosedLoop(calibrate=False),
    "on-board loop": lambda: ml.OnBoardLoop(calibrate=False),
}
TRACED = {"open loop": False, "stepping": False, "closed loop": True, "on-board loop": True}


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_every_controller_plays_the_same_move_through_the_same_call(name):
    """run(backend, trajectory) and linear(backend, start, goal) on every controller; each
    hands back a Recording of the move, with a trace where the controller closes the loop."""
    controller = CONTROLLERS[name]()
    assert isinstance(controller, ml.Controller)
    sim = ml.SimBackend("rrr-scara", seed=1)
    move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara")
    line = ([161.37, -113.63, 0], [161.37, -43.63, 0])
    played = {}
    for call, play in (("run", lambda: controller.run(sim, move)), ("linear", lambda: controller.linear(sim, *line))):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ml.SmallMoveWarning)
            rec = played[call] = play()
        assert isinstance(rec, ml.Recording), f"{name}.{call}"
        assert (rec.trace is not None) == TRACED[name], f"{name}.{call}: trace {rec.trace!r}"
        if rec.trace is not None:
            assert isinstance(rec.trace, ml.Trace) and rec.trace is controller.trace
            assert rec.trace.q_hat.shape[1] == 3 and isinstance(rec.trace.plot(), ml.viz.Plot)
    np.testing.assert_allclose(played["run"].goal, move.waypoints[-1], atol=1e-3)
    assert played["run"].metrics()["final_tcp_error_mm"] < 10.0
    assert played["linear"].line is not None and played["linear"].metrics()["max_line_deviation_mm"] < 30.0


def test_the_paper_s_calls_are_thin_calls_of_the_controllers():
    """backend.run(schedule) is what OpenLoop plays; ml.linear_stepping is Stepping().linear."""
    move = ml.ptp([0, 0, 0], [53, 18, 30])
    by_backend = ml.SimBackend("rrr-scara", seed=3).run(ml.schedule(move, 7))
    by_controller = ml.OpenLoop(slots=7).run(ml.SimBackend("rrr-scara", seed=3), move)
    np.testing.assert_array_equal(by_backend.q, by_controller.q)
    line = ([161.37, -113.63, 0], [161.37, -73.63, 0])
    a = ml.linear_stepping(ml.SimBackend("rrr-scara", seed=3), *line, resolution=8, lead=1.0)
    b = ml.Stepping(resolution=8, lead=1.0).linear(ml.SimBackend("rrr-scara", seed=3), *line)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.mode == b.mode == "min-velocity stepping"


def test_stepping_runs_a_trajectory_stopping_at_each_waypoint():
    points = [[0, 0, 0], [30, -20, 10], [10, 10, 40]]
    move = ml.continuous_ptp(points)
    rec = ml.Stepping().run(ml.SimBackend("rrr-scara", seed=0), move)
    assert rec.mode == "min-velocity stepping" and rec.trace is None
    np.testing.assert_allclose(rec.q[-1], points[-1], atol=2.0)
    # joint 3 keeps its direction through the via point (0 -> 10 -> 40): stepping stops it there
    at_via = np.abs(rec.q[:, 2] - 10.0) < 1.5
    assert at_via.any() and (np.abs(rec.v[at_via, 2]) < 2.0).any()
    assert rec.metrics()["stops"] >= 1
    played = ml.OpenLoop().run(ml.SimBackend("rrr-scara", seed=0), move)  # the plan itself passes through
    assert (np.abs(played.v[np.abs(played.q[:, 2] - 10.0) < 1.5, 2]) > 2.0).all()


def test_a_controller_must_implement_both_moves_and_refuses_what_it_cannot_play():
    class RunOnly(ml.Controller):
        def run(self, backend, trajectory): ...

    with pytest.raises(TypeError, match="linear"):
        RunOnly()
    sim = ml.SimBackend("rrr-scara")
    move = ml.ptp([0, 0, 0], [20, 10, 5])
    for name, make in CONTROLLERS.items():
        with pytest.raises(ml.InvalidInputError, match="run\\(\\) plays a Trajectory.*backend.run\\(schedule\\)"):
            make().run(sim, ml.schedule(move, 10))
        with pytest.raises(ml.InvalidInputError, match="needs a backend with a robot"):
            make().linear(ml.SimBackend(None, joints=3), [150, 0, 0], [150, 50, 0])
    with pytest.raises(ml.InvalidInputError, match="OpenLoop.slots must be at least 1"):
        ml.OpenLoop(slots=0)
    with pytest.raises(ml.InvalidInputError, match="OpenLoop.sampling must be one of"):
        ml.OpenLoop(sampling="middle")
    with pytest.raises(ml.InvalidInputError, match="lead must be a positive"):
        ml.Stepping(lead=0)


def test_every_result_plots_to_a_plot():
    """.plot() returns a viz.Plot on every result, the closed loop's Trace, BoardProgram and
    MotorBelief included."""
    sim = ml.SimBackend("rrr-scara", seed=0)
    move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara")
    loop = ml.ClosedLoop(calibrate=False)
    rec = loop.run(sim, move)
    program = ml.OnBoardLoop(calibrate=False).program(move, [ml.control.MotorModel.nominal()] * 3)
    belief = ml.MotorBelief.start([0, 0, 0], v_min=27.59, slope=3.5096, intercept=8.974, particles=20)
    for thing in (move, ml.schedule(move, 10), rec, rec.trace, loop, program, belief):
        assert isinstance(thing.plot(), ml.viz.Plot), type(thing).__name__


# ---- robots say how they are drawn --------------------------------------------------------
class _Pendulum(ml.Robot):
    """A sixth robot, one joint swinging a 100 mm arm in the x-z plane."""

    name = "pendulum"
    title = "pendulum"
    joint_names = ("joint 1",)
    limits = np.array([[-90.0, 90.0]])
    view = "side"
    wraps = (False,)

    def _fk(self, q):
        a = np.radians(q[..., 0])
        return np.stack([100 * np.sin(a), np.zeros_like(a), -100 * np.cos(a)], axis=-1)

    def links(self, q):
        q = self.as_joints(q).reshape(1)
        return [np.vstack([[0.0, 0.0, 0.0], self._fk(q)])]


def test_a_sixth_robot_draws_without_touching_the_plotting_code():
    fig = _Pendulum().draw([30.0])
    ax = fig.axes[0]
    assert ax.get_xlabel() == "x [mm]" and ax.get_ylabel() == "z [mm]"
    x, z = ax.lines[0].get_data()
    np.testing.assert_allclose([x[-1], z[-1]], [50.0, -100 * np.cos(np.radians(30))])


def test_the_palletiser_projects_onto_its_arms_plane():
    robot = ml.robot("palletiser")
    q = np.array([90.0, 75.0, -25.0])
    tcp = robot.fk(q)
    reach, z = robot.project(tcp[None, :], q)
    home_reach, home_z = robot.project(robot.fk(robot.home)[None, :], robot.home)
    np.testing.assert_allclose([reach[0], z[0]], [home_reach[0], home_z[0]])  # turning the base changes nothing
    assert robot.axis_labels() == ("reach along the arm [mm]", "z [mm]")


def test_fk_without_the_check_gives_nan_for_a_linkage_driven_apart():
    delta = ml.robot("delta-3d")
    apart = np.array([49.3, -82.9, -165.2])  # far outside the limits: the arms cannot meet
    with pytest.raises(ml.UnreachableError, match="do not assemble"):
        delta.fk(apart)
    assert np.isnan(delta.fk(apart, check=False)).all()


def test_the_relay_firmware_in_simavr_opens_from_its_url(firmware):
    with ml.open_backend("simavr:rrr-scara?seed=1") as relay:
        assert isinstance(relay, ml.relay.RelayBackend) and relay.joints == 3
        rec = relay.run_group_a(relay.angles(), [20, -10, 15], timeout=10)
        assert relay.is_still()
        assert rec.duration < 5  # is_still() ends the wait, not the 10 s timeout
        np.testing.assert_allclose(relay.angles(), [20, -10, 15], atol=2)
    assert not relay.serial.is_open


def test_every_backend_says_how_long_a_sent_command_holds(firmware):
    assert ml.SimBackend("rrr-scara").max_hold == float("inf")
    with ml.open_backend("simavr:rrr-scara") as relay:
        assert relay.max_hold == 0.1  # the relay's default watchdog period, 100 ms


def test_the_public_names_are_listed_once_in_groups_and_all_exist():
    import ast
    from pathlib import Path

    names = ml.__all__
    assert len(names) == len(set(names)), [n for n in names if names.count(n) > 1]
    assert [n for n in names if not hasattr(ml, n)] == []
    source = (Path(ml.__file__)).read_text()
    comments = [line.strip() for line in source[source.index("__all__ = ["):].splitlines() if line.strip().startswith("#")]
    assert len(comments) >= 6, "the public names are grouped under comments saying what a student does with them"
    # every name the package imports from its rooms for the student is listed
    imported = {alias.asname or alias.name for node in ast.parse(source).body
                if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module for alias in node.names}
    assert imported - {"__version__"} <= set(names), sorted(imported - set(names) - {"__version__"})
