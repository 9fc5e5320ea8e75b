"""A profile added from one file outside the package (tests/toy_profile.py) goes through the
whole house as the package's own do: the planner, ptp_many, the schedule's floor and PWM, the
simulator, the relay firmware in simavr and the command line."""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import morolab as ml
from morolab import cli
from import_contract import check_package

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True, scope="module")
def toy():
    """tests/toy_profile.py, imported (which registers it) for these tests only: the rest of the
    suite sees the package's profiles alone."""
    module = importlib.import_module("toy_profile")
    ml.register_profile(module.Toy)  # again, where an earlier import was unregistered
    yield module
    ml.profiles.unregister_profile("toy")


def test_the_toy_profile_is_registered_and_planned(toy):
    assert "toy" in ml.profiles.PROFILES and ml.profiles.PROFILES["toy"] is toy.Toy
    move = ml.ptp([0, 0, 0], [53, 18, 30], profile="toy")
    assert move.profile == "toy" and move.segments[0].pieces.count == 2
    np.testing.assert_allclose(move.at(move.duration).q, [53, 18, 30], rtol=1e-12)
    np.testing.assert_allclose(move.at(move.duration / 2).v, 1.25 * np.array([53, 18, 30]) / move.duration)
    through = ml.continuous_ptp([[0, 0], [30, 20], [60, 10]], profile=ml.profile("toy", boost=1.1))
    assert through.profile == "toy(boost=1.1)" and len(through.segments) == 2


def test_the_batch_plans_it_as_single_calls_do():
    from test_batch import assert_rows_match

    starts, goals = np.zeros((4, 3)), np.array([[53, 18, 30], [90, 1, 1], [10, -20, 40], [0.2, 0, 0]])
    batch = ml.ptp_many(starts, goals, profile="toy")
    assert batch.pieces.count == 2
    assert_rows_match(batch, starts, goals, 10, profile="toy")


def test_its_schedule_keeps_the_floor_and_the_simulator_plays_it():
    move = ml.ptp([209, 0, 0], [150, -100, 0], robot="rrr-scara", profile="toy")
    sched = ml.schedule(move, 10)
    assert (np.abs(sched.velocity) >= ml.PAPER.v_min).all() and (np.abs(sched.pwm) >= ml.PAPER.pwm_min).all()
    recording = ml.SimBackend("rrr-scara", seed=1).run(sched)
    assert recording.metrics()["final_tcp_error_mm"] < 15
    many = ml.simulate_many(sched, "rrr-scara", seeds=np.arange(10))
    assert len(many) == 10 and np.isfinite(many.final_tcp_error_mm).all()


def test_the_relay_firmware_plays_it_in_simavr(firmware):
    from morolab.relay.simavr import SimulatedMega

    sched = ml.schedule(ml.ptp([0, 0, 0], [53, 18, 30], profile="toy"), 10)
    alone = ml.SimBackend("rrr-scara")
    with SimulatedMega(servos=alone.servos) as relay:
        relay.log_frames()
        relay.backend().run(sched, settle=0.4)
        played = {(dev, p) for dev, p in relay.bus.pwm_frames()}
        truth = relay.bus.recording()
    assert {(j + 1, int(p)) for row in sched.pwm for j, p in enumerate(row)} <= played  # every command went out
    np.testing.assert_allclose(truth.q[-1], alone.run(sched, settle=0.4).q[-1], atol=2.0)


def test_the_command_line_plans_and_runs_it(capsys):
    move_args = ["--joints", "--from", "0,0,0", "--to", "53,18,30"]
    assert cli.main(["plan", *move_args, "--profile", "toy:boost=1.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    move = ml.ptp([0, 0, 0], [53, 18, 30], profile=ml.profile("toy", boost=1.2))
    assert out["profile"] == "toy(boost=1.2)"
    np.testing.assert_allclose(out["segments"][0]["pieces"], move.segments[0].pieces.coefficients)
    assert out["schedule"]["pwm"] == ml.schedule(move, 10).pwm.tolist()
    assert cli.main(["run", "--robot", "rrr-scara", *move_args, "--profile", "toy", "--control", "open", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["metrics"]["final_tcp_error_mm"] < 15
    assert cli.main(["plan", "--joints", "--from", "0,0", "--to", "5,5", "--profile", "toy:boots=2"]) == 2
    assert capsys.readouterr().err.strip().endswith("its parameters are boost (see morolab plan --help)")


def test_a_profile_added_to_the_package_is_one_file(tmp_path):
    """The same file copied into morolab/profiles/ of a copy of the package, and nothing else
    changed: the copy keeps the house's rules, registers it, plans with it and offers it on the
    command line."""
    copy = tmp_path / "morolab"
    shutil.copytree(ROOT / "morolab", copy, ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "tests" / "toy_profile.py", copy / "profiles" / "toy.py")
    assert check_package(copy) == check_package(ROOT / "morolab")  # no rule broken by the new file
    # the copy first on the path, and no editable install's finder to send `import morolab` back here
    prelude = ("import sys; sys.path.insert(0, %r); "
               "sys.meta_path[:] = [f for f in sys.meta_path if not type(f).__module__.startswith('__editable__')]; "
               % str(tmp_path))
    script = prelude + ("import morolab as ml; assert ml.__file__.startswith(%r), ml.__file__; "
                        "print(list(ml.profiles.PROFILES)[-1], ml.ptp([0, 0], [30, 10], profile='toy').segments[0]"
                        ".pieces.count)" % str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.split() == ["toy", "2"], proc.stderr
    command = ["plan", "--joints", "--from", "0,0", "--to", "30,10", "--profile", "toy:boost=1.1", "--json"]
    script = prelude + f"sys.argv = ['morolab', *{command!r}]; import runpy; "
    script += "runpy.run_module('morolab', run_name='__main__')"
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["profile"] == "toy(boost=1.1)"
