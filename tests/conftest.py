import os
import shutil
import subprocess
from pathlib import Path

import matplotlib
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
matplotlib.use("Agg")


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
def firmware():
    missing = _tools_missing()
    if missing:
        message = f"needs {', '.join(missing)}: install the Debian packages {PACKAGES} (script/bootstrap does, as root)"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    build = subprocess.run(["bash", str(ROOT / "script" / "firmware")], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    from morolab.relay.simavr import FIRMWARE_ELF, HARNESS

    assert FIRMWARE_ELF.exists() and HARNESS.exists()
    return build.stdout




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
