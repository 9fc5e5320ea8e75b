import os
import shutil
import subprocess
from pathlib import Path

import matplotlib
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


# ---- markers: which tests need what (script/test --quick runs the rest) ----------------------
# A test is marked by what it needs, found from the test itself, so a new test is marked too:
# firmware (the relay firmware in simavr: it asks for the ``firmware`` fixture), browser
# (chromium), grading (the sandboxed grader), notebooks (nbval), slow (pure Python, but more than
# a few seconds: listed here by name, each with what makes it slow).
MARKERS = {
    "firmware": "runs the relay firmware in simavr (needs the AVR toolchain and simavr)",
    "browser": "drives JupyterLab in chromium",
    "grading": "grades notebooks in the grader's sandbox",
    "notebooks": "executes a notebook under nbval",
    "slow": "pure Python, but takes more than a few seconds",
}
#: Slow pure-Python tests: those that ask for one of these fixtures (the closed loop measured over
#: the motor ensemble)...
SLOW_FIXTURES = {"measured"}
#: ...and these, by file and name, each with what makes it slow.
SLOW = {
    "test_robots.py": {"test_ik_of_fk_returns_q_or_the_documented_other_branch"},  # 100,000s of poses
    "test_profiles.py": {"test_peak_velocity_is_exact"},  # peaks of many random segments by root finding
    "test_sim.py": {"test_table2_ordering_holds_for_most_motor_sets"},  # 100 motor sets played
    # every exercise's hidden categories drawn at 40 seeds, each answer graded at each
    "test_exercise_rules.py": {"test_no_degenerate_answer_earns_anything_from_any_hidden_category",
                               "test_a_right_answer_passes_every_hidden_category_at_every_seed",
                               "test_an_answer_without_one_rule_fails_its_hidden_categories_at_every_seed"},
}


def pytest_configure(config):
    for name, meaning in MARKERS.items():
        config.addinivalue_line("markers", f"{name}: {meaning}")


def _kind(item) -> str | None:
    """The marker a test gets from what it needs (None: a quick pure-Python test)."""
    path = Path(str(item.fspath))
    fixtures = set(getattr(item, "fixturenames", ()))
    if path.suffix == ".ipynb":
        return "notebooks"
    if "firmware" in fixtures:
        return "firmware"
    if path.name == "test_browser.py":
        return "browser"
    if path.name.startswith("test_grading"):
        return "grading"
    if fixtures & SLOW_FIXTURES or getattr(item, "originalname", None) in SLOW.get(path.name, ()):
        return "slow"
    return None


def _shares_a_module(item) -> bool:
    """Whether the test shares state with the others of its file: a notebook's cells run in one
    kernel, in order; a module-scoped fixture (a graded class, a lab server) is made once."""
    if Path(str(item.fspath)).suffix == ".ipynb":
        return True
    info = getattr(item, "_fixtureinfo", None)
    defs = info.name2fixturedefs.values() if info is not None else ()
    return any(d[-1].scope in ("module", "package", "class") for d in defs if d)


def pytest_collection_modifyitems(config, items):
    counts: dict[str, int] = {}
    for item in items:
        kind = _kind(item)
        if kind is not None:
            item.add_marker(kind)
        counts[kind or "quick"] = counts.get(kind or "quick", 0) + 1
        # a parallel run (pytest-xdist, --dist loadgroup) keeps a file together where its tests
        # share state, and spreads the others one by one
        if _shares_a_module(item):
            item.add_marker(pytest.mark.xdist_group(Path(str(item.fspath)).name))
    config.stash[_COUNTS] = counts


_COUNTS = pytest.StashKey[dict]()


def pytest_report_collectionfinish(config, start_path, items):
    counts = config.stash.get(_COUNTS, {})
    return "tests by kind: " + ", ".join(f"{n} {kind}" for kind, n in sorted(counts.items()))


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    import matplotlib.pyplot as plt

    plt.close("all")


# ---- the relay firmware, built from source for simavr (tests/test_firmware.py, test_onboard.py) ----
ROOT = Path(__file__).resolve().parents[1]
PACKAGES = "gcc-avr avr-libc arduino-core-avr simavr libsimavr2 libsimavr-dev libsimavr-examples libelf-dev g++"


def _tools_missing() -> list[str]:
    missing = []
    if not shutil.which("avr-gcc"):
        missing.append("avr-gcc")
    if not Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino").is_dir():
        missing.append("the Arduino AVR core")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        missing.append("libsimavr headers")
    if not shutil.which("c++"):
        missing.append("a C++ compiler (the tracking controller's replay build)")
    return missing


@pytest.fixture(scope="session")
def firmware(request):
    missing = _tools_missing()
    if missing:
        message = f"needs {', '.join(missing)}: install the Debian packages {PACKAGES} (script/bootstrap does, as root)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    from morolab.relay.simavr import FIRMWARE_ELF, HARNESS

    output = _build_once(request.config)
    assert FIRMWARE_ELF.exists() and HARNESS.exists()
    return output


def _build_once(config) -> str:
    """script/firmware's output, built once per test run: the test processes of a parallel run
    (pytest-xdist) take turns on a lock, and the first builds while the others wait, so no board
    boots from a half-written firmware."""
    import fcntl

    run = getattr(config, "workerinput", {}).get("testrunuid", str(os.getpid()))
    build = ROOT / "build"
    build.mkdir(exist_ok=True)
    done = build / "firmware-built-for-run"
    with open(build / "firmware.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if done.exists() and done.read_text().splitlines()[0] == run:
            return done.read_text().split("\n", 1)[1]
        made = subprocess.run(["bash", str(ROOT / "script" / "firmware")], capture_output=True, text=True, timeout=300)
        assert made.returncode == 0, made.stdout + made.stderr
        done.write_text(f"{run}\n{made.stdout}")
        return made.stdout




@pytest.fixture(scope="session")
def booted(firmware):
    """One booted Mega (the relay firmware in simavr) shared by the tests that need no servo set of
    their own: tests/test_firmware*.py, test_onboard.py. Use it through ``relay``, which starts it
    afresh for each test."""
    from morolab.relay.simavr import SimulatedMega

    mega = SimulatedMega()
    yield mega
    mega.close()


@pytest.fixture
def relay(booted):
    """The shared Mega started afresh: no fault injected, the servos still at 0 deg, '!' sent, the
    log emptied; the test's HELLO (``relay.backend()``, ``relay.configure()``) does the rest."""
    booted.reset(start=(0, 0, 0), robot="rrr-scara")
    return booted
