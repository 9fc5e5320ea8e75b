"""The program that runs inside a submission's sandbox: it executes the notebook's cells and
answers the grader's calls, speaking one JSON object per line over its stdin and stdout.

It imports only the standard library at start (numpy when a value needs converting), so a
student's cell cannot change how it starts. Nothing it sends is trusted: the grader accepts a
reply only for the request it is waiting for (each request carries a fresh random id) and checks
that a returned value is plain numbers. The student's own output goes to a file in the scratch
folder, never to the channel.

Requests (grader -> runner)::

    {"op": "cell", "id": ..., "code": "...", "timeout": 30}
    {"op": "call", "id": ..., "name": "cubic_coefficients", "args": [...], "timeout": 2}
    {"op": "backend", "id": ..., "value": ...}       # the reply to a backend request

Replies (runner -> grader)::

    {"id": ..., "ok": true, "value": ...}
    {"id": ..., "ok": false, "error": "ZeroDivisionError: division by zero"}
    {"id": ..., "backend": "send", "args": [[8, 0, -8]]}   # a Backend call, answered by the grader
"""

from __future__ import annotations

import json
import os
import signal
import sys

__all__ = ["plain", "BACKEND", "strip_magics"]

#: Stands for "the simulated robot the grader holds" among a call's arguments.
BACKEND = {"$backend": True}


class _Timeout(BaseException):
    """Raised by the runner's alarm; a BaseException so a student's ``except Exception`` does not
    swallow it."""


def plain(value, _depth: int = 0):
    """``value`` as plain JSON data: an int for a whole number (not a bool), a float, or nested
    lists of floats for anything array-like (numpy arrays, lists, sympy numbers). Raises
    TypeError saying what the value was when it is none of these.

    >>> plain(3), plain(2.5), plain([1, 2])
    (3, 2.5, [1.0, 2.0])
    """
    if _depth > 4:
        raise TypeError("the value is nested too deeply")
    if isinstance(value, bool):
        raise TypeError(f"expected numbers, got the bool {value!r}")
    if isinstance(value, (str, bytes, dict)) or value is None:
        raise TypeError(f"expected numbers, got {type(value).__name__} {str(value)[:40]!r}")
    try:
        import numpy as np
    except ImportError:  # pragma: no cover - numpy is a dependency
        np = None
    if isinstance(value, int) or (np is not None and isinstance(value, np.integer)):
        return int(value)
    if isinstance(value, float) or (np is not None and isinstance(value, np.floating)):
        return float(value)
    if np is None:  # pragma: no cover
        raise TypeError(f"expected numbers, got {type(value).__name__}")
    try:
        arr = np.asarray(value, dtype=float)
    except Exception as err:
        raise TypeError(f"expected numbers, got {type(value).__name__}: {str(err)[:120]}") from None
    if arr.size > 100_000:
        raise TypeError(f"the value holds {arr.size} numbers, more than a case ever needs")
    return arr.tolist()


def strip_magics(code: str) -> str:
    """Notebook magics (``%matplotlib widget``, ``!pip ...``) become ``pass``: the runner is plain
    Python, and nothing a magic does matters for grading."""
    out = []
    for line in code.splitlines():
        stripped = line.lstrip()
        if stripped.startswith(("%", "!")):
            out.append(line[: len(line) - len(stripped)] + "pass")
        else:
            out.append(line)
    return "\n".join(out)


class _GraderGone(BaseException):
    """The grader closed the channel."""


class _Channel:
    def __init__(self, reader, writer):
        self.reader, self.writer = reader, writer

    def send(self, obj) -> None:
        self.writer.write(json.dumps(obj) + "\n")
        self.writer.flush()

    def receive(self):
        line = self.reader.readline()
        if not line:
            raise _GraderGone()
        return json.loads(line)


class _BackendProxy:
    """The grader's simulated robot, seen from inside the sandbox: each method is a request the
    grader answers by running its own simulator (the sandbox never holds the simulator)."""

    def __init__(self, channel, request_id):
        self._channel, self._id = channel, request_id

    def _ask(self, method, *args):
        self._channel.send({"id": self._id, "backend": method, "args": [plain(a) for a in args]})
        reply = self._channel.receive()
        if reply.get("error"):
            raise RuntimeError(reply["error"])
        return reply.get("value")

    def reset(self, q):
        self._ask("reset", q)

    def send(self, pwm):
        self._ask("send", pwm)

    def wait(self, seconds):
        self._ask("wait", seconds)

    def now(self):
        return float(self._ask("now"))

    def angles(self):
        import numpy as np

        return np.array(self._ask("angles"), dtype=float)

    def __repr__(self):
        return "SimBackend(the grader's simulated robot)"


def _alarm(signum, frame):
    raise _Timeout()


def _run(seconds, fn):
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, max(0.01, float(seconds)))
    try:
        return fn()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)


def _error(err: BaseException) -> str:
    if isinstance(err, _Timeout):
        return "timeout"
    text = str(err).splitlines()[0] if str(err) else ""
    return f"{type(err).__name__}: {text}"[:300]


def main() -> None:
    # the channel keeps private copies of the pipes; fds 0-2 then point at a file, so whatever the
    # student's code prints (from Python or from C) cannot reach the grader
    channel = _Channel(os.fdopen(os.dup(0), "r", encoding="utf-8"), os.fdopen(os.dup(1), "w", encoding="utf-8"))
    out = os.open(os.environ.get("MOROLAB_OUTPUT", os.devnull), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    os.dup2(out, 1)
    os.dup2(out, 2)
    sys.stdin = open(os.devnull, encoding="utf-8")
    # display() is a builtin in Jupyter; here it shows nothing
    namespace = {"__name__": "__main__", "__builtins__": __builtins__, "display": lambda *a, **k: None}
    channel.send({"ready": True})
    while True:
        request = channel.receive()
        rid, op = request.get("id"), request.get("op")
        try:
            if op == "cell":
                code = compile(strip_magics(request["code"]), f"<cell {request.get('index', '?')}>", "exec")
                _run(request["timeout"], lambda: exec(code, namespace))
                channel.send({"id": rid, "ok": True})
            elif op == "call":
                function = namespace.get(request["name"])
                if not callable(function):
                    channel.send({"id": rid, "ok": False, "error": "missing"})
                    continue
                args = [_BackendProxy(channel, rid) if a == BACKEND else a for a in request["args"]]
                value = _run(request["timeout"], lambda: function(*args))
                channel.send({"id": rid, "ok": True, "value": None if value is None else plain(value)})
            elif op == "defined":
                channel.send({"id": rid, "ok": True, "value": int(callable(namespace.get(request["name"])))})
            elif op == "quit":
                return
        except _GraderGone:
            return
        except BaseException as err:  # the student's code failed: say how, briefly
            try:
                channel.send({"id": rid, "ok": False, "error": _error(err)})
            except BaseException:
                return


if __name__ == "__main__":
    try:
        main()
    except _GraderGone:
        pass
