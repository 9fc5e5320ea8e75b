"""Backends built from a URL, in one registry above the simulator and the relay (the way
pyserial's ``serial_for_url`` picks a port): lessons, the CLI and ``MOROLAB_BACKEND`` all come
through here.

=============================================  ================================================
URL                                            backend
=============================================  ================================================
``sim``, ``sim:rrr-scara?seed=0&dt=0.001``     the simulated robot (:class:`~morolab.sim.SimBackend`)
``serial``, ``serial:/dev/ttyACM0?robot=...``  a real Arduino Mega relay (found by USB id if no port)
``simavr``, ``simavr:rrr-scara?seed=0``        the relay firmware in simavr with simulated servos
=============================================  ================================================

>>> import morolab as ml
>>> ml.open_backend("sim:palletiser?seed=3")
SimBackend(palletiser, dt = 1 ms, t = 0.000 s)
>>> ml.open_backend("sim:rrr-scara?sede=3")
Traceback (most recent call last):
  ...
morolab.errors.InvalidInputError: backend URL 'sim:rrr-scara?sede=3' has no parameter 'sede': a sim backend takes dt, robot, seed.
"""

from __future__ import annotations

import os
from typing import Callable
from urllib.parse import parse_qsl, urlsplit

from .backend import Backend
from .errors import InvalidInputError

__all__ = ["open_backend", "default_backend", "register_backend", "BACKENDS"]

#: A factory takes the URL's path (the robot, or the serial port) and its parameters as text.
Factory = Callable[[str, dict], Backend]


def _seed(text: str) -> int | None:
    return None if text.lower() == "none" else int(text)


def _open_sim(path: str, params: dict) -> Backend:
    from .sim import SimBackend

    return SimBackend(path or params.pop("robot", "rrr-scara"), **params)


def _open_serial(path: str, params: dict) -> Backend:
    from .relay import RelayBackend

    return RelayBackend(path or None, **params)


def _open_simavr(path: str, params: dict) -> Backend:
    from .relay.simavr import SimulatedMega
    from .robots import robot as get_robot
    from .sim import servo_set

    robot = get_robot(path or params.pop("robot", "rrr-scara"))
    mega = SimulatedMega(robot=robot, servos=servo_set(robot.joints, seed=params.pop("seed", 0)))
    try:
        return mega.backend(owner=mega, **params)
    except BaseException:
        mega.close()
        raise


#: Each scheme: its factory and the parameters it takes, with how to read each from text.
BACKENDS: dict[str, tuple[Factory, dict[str, Callable[[str], object]]]] = {
    "sim": (_open_sim, {"robot": str, "seed": _seed, "dt": float}),
    "serial": (_open_serial, {"robot": str, "baudrate": int, "telemetry_ms": int}),
    "simavr": (_open_simavr, {"robot": str, "seed": _seed}),
}


def register_backend(scheme: str, factory: Factory, parameters: dict[str, Callable[[str], object]]) -> None:
    """Make ``scheme:...`` URLs build a backend with ``factory(path, params)``; ``parameters``
    names the query parameters it takes and how to read each from text."""
    if not scheme.isidentifier():
        raise InvalidInputError(f"a backend scheme is a plain word such as 'sim', got {scheme!r}.")
    BACKENDS[scheme] = (factory, dict(parameters))


def _parse(url: str) -> tuple[str, str, dict]:
    if not isinstance(url, str) or not url.strip():
        raise InvalidInputError(f"a backend URL is text such as 'sim:rrr-scara?seed=0', got {url!r}.")
    url = url.strip()
    scheme, sep, rest = url.partition(":")
    if scheme not in BACKENDS:
        known = ", ".join(f"{s}:..." for s in BACKENDS)
        raise InvalidInputError(f"unknown backend {scheme!r} in {url!r}: use one of {known} (MOROLAB_BACKEND, --backend).")
    parts = urlsplit("x:" + rest if sep else "x:")
    factory_params = BACKENDS[scheme][1]
    params: dict = {}
    for key, value in parse_qsl(parts.query, keep_blank_values=True):
        if key not in factory_params:
            raise InvalidInputError(
                f"backend URL {url!r} has no parameter {key!r}: a {scheme} backend takes "
                f"{', '.join(sorted(factory_params))}."
            )
        try:
            params[key] = factory_params[key](value)
        except ValueError:
            raise InvalidInputError(f"backend URL {url!r}: {key}={value!r} is not a valid {key}.") from None
    return scheme, parts.path, params


def open_backend(url: str, **defaults) -> Backend:
    """The backend a URL names (see the table above). ``defaults`` (robot, seed, ...) fill in
    what the URL leaves out; what the URL says wins. Under the test suite (``MOROLAB_TEST``
    set) a real robot's port is never opened."""
    scheme, path, params = _parse(url)
    factory, known = BACKENDS[scheme]
    for key, value in defaults.items():
        if key in known and key not in params:
            params[key] = value
    if path and "robot" in params and scheme != "serial":
        params.pop("robot")  # the path names the robot
    return factory(path, params)


def default_backend(robot="rrr-scara", backend: str | None = None, *, seed: int | None = 0) -> Backend:
    """The backend a lesson should use: the URL ``backend`` or, when None, the environment
    variable ``MOROLAB_BACKEND`` (default ``sim``), for ``robot`` with motor ``seed`` where the
    URL does not say otherwise.

    While the test suite runs (``MOROLAB_TEST`` set) a real robot is never touched: ``serial``
    raises :class:`~morolab.relay.RelayError` saying so.

    >>> default_backend("rrr-scara", "sim")
    SimBackend(rrr-scara, dt = 1 ms, t = 0.000 s)
    """
    url = backend if backend is not None else os.environ.get("MOROLAB_BACKEND", "sim")
    return open_backend(url, robot=robot, seed=seed)
