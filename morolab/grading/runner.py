"""The program that runs inside a submission's sandbox: it executes the notebook's cells and
answers the grader's calls, speaking one JSON object per line over its stdin and stdout.

It imports only the standard library at start (numpy when a value needs converting), so a
student's cell cannot change how it starts. Nothing it sends is trusted: the grader accepts only
a well-formed reply to the request it is waiting for (each request carries a fresh random id),
ends the sandbox on any other line, and reads a returned value as numbers of the shape it asked
for. The student's own output goes to a file in the scratch folder, never to the channel.

Requests (grader -> runner)::

    {"op": "cell", "id": ..., "code": "...", "timeout": 30}
    {"op": "call", "id": ..., "name": "cubic_coefficients", "args": [...], "timeout": 2}
    {"op": "backend", "id": ..., "value": ...}       # the reply to a backend request
    {"op": "backend", "id": ..., "error": "..."}     # a backend request refused

Replies (runner -> grader)::

    {"id": ..., "ok": true, "value": ...}
    {"id": ..., "ok": false, "error": "ZeroDivisionError: division by zero"}
    {"id": ..., "ok": false, "answer": "expected numbers, got the text '1.5'"}   # not an answer
    {"id": ..., "backend": "send", "args": [[8, 0, -8]]}   # a Backend call, answered by the grader
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys

__all__ = ["plain", "BACKEND", "strip_magics"]

#: Stands for "the simulated robot the grader holds" among a call's arguments.
BACKEND = {"$backend": True}


class _Timeout(BaseException):
    """Raised by the runner's alarm; a BaseException so a student's ``except Exception`` does not
    swallow it."""


#: What a case's answer may hold: lists nested this deep, and this many numbers in all.
MAX_DEPTH, MAX_NUMBERS = 4, 100_000


def plain(value):
    """``value`` as plain JSON numbers: an int (not a bool) within float range, a finite float, or
    lists (tuples, numpy arrays) of them nested at most 4 deep, which become lists of floats.
    Anything else (text, bools, None, NaN, an int beyond float range, sympy numbers, other
    objects) raises TypeError saying what it met. Walks without recursion, so no nesting breaks it.

    >>> plain(3), plain(2.5), plain([1, 2])
    (3, 2.5, [1.0, 2.0])
    >>> plain(["1.5"])
    Traceback (most recent call last):
      ...
    TypeError: expected numbers, got the text '1.5' (a string is not a number)
    """
    if not _is_sequence(value):
        return _number(value)
    out: list = []
    stack, count = [(value, out, 1)], 0
    while stack:
        seq, into, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise TypeError(f"expected numbers, got lists nested deeper than {MAX_DEPTH}")
        for item in _items(seq):
            if _is_sequence(item):
                child: list = []
                into.append(child)
                stack.append((item, child, depth + 1))
                continue
            into.append(float(_number(item)))
            count += 1
            if count > MAX_NUMBERS:
                raise TypeError(f"the value holds more than {MAX_NUMBERS} numbers, more than a case ever needs")
    return out


def _numpy():
    return sys.modules.get("numpy")  # numpy values exist only where numpy was imported


def _is_sequence(value) -> bool:
    np = _numpy()
    return isinstance(value, (list, tuple)) or (np is not None and isinstance(value, np.ndarray) and value.ndim > 0)


def _items(seq):
    np = _numpy()
    if np is not None and isinstance(seq, np.ndarray):
        if seq.size > MAX_NUMBERS:
            raise TypeError(f"the value holds {seq.size} numbers, more than a case ever needs")
        if seq.dtype.kind not in "iufO":
            raise TypeError(f"expected numbers, got an array of {seq.dtype}")
        return seq.tolist() if seq.dtype.kind != "O" else list(seq)
    return seq


def _number(x):
    """One number, checked: an int within float range or a finite float (numpy's too)."""
    np = _numpy()
    if np is not None and isinstance(x, np.ndarray) and x.ndim == 0:
        x = x[()]
    if isinstance(x, bool) or (np is not None and isinstance(x, np.bool_)):
        raise TypeError(f"expected numbers, got the bool {x!r}")
    if isinstance(x, int) or (np is not None and isinstance(x, np.integer)):
        v = int.__int__(x) if isinstance(x, int) else int(x)  # int's own value, whatever a subclass says
        if abs(v) > sys.float_info.max:
            raise TypeError("expected numbers, got an int beyond the range of a float")
        return v
    if isinstance(x, float) or (np is not None and isinstance(x, np.floating)):
        v = float.__float__(x) if isinstance(x, float) else float(x)
        if not math.isfinite(v):
            raise TypeError(f"expected finite numbers, got {v!r}")
        return v
    if isinstance(x, (str, bytes)):
        raise TypeError(f"expected numbers, got the text {x[:40]!r} (a string is not a number)")
    if x is None:
        raise TypeError("expected numbers, got None (did the function return its result?)")
    raise TypeError(f"expected numbers, got {type(x).__name__} {repr(x)[:40]} (convert it with float(...))")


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
    grader answers by running its own simulator (the sandbox never holds the simulator). The
    grader sets the start; a student's code sends PWM, waits and reads the angles."""

    def __init__(self, channel, request_id):
        self._channel, self._id = channel, request_id

    def _ask(self, method, *args):
        self._channel.send({"id": self._id, "backend": method, "args": [plain(a) for a in args]})
        reply = self._channel.receive()
        if reply.get("error"):
            raise RuntimeError(reply["error"])
        return reply.get("value")

    def reset(self, q):
        raise RuntimeError("the grader puts the robot at the line's start (targets[0]) before it calls your "
                           "function: your code sends PWM, waits and reads angles, and cannot move the robot otherwise")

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
    # without bubblewrap the package build is found first on the path (with it, the build is
    # mounted where the package is, and nothing else of morolab is in view)
    build = os.environ.pop("MOROLAB_PACKAGE_BUILD", "")
    if build:
        sys.path.insert(0, build)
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
                try:
                    value = None if value is None else plain(value)
                except TypeError as err:  # what the function returned is not an answer
                    channel.send({"id": rid, "ok": False, "answer": str(err)[:300]})
                    continue
                channel.send({"id": rid, "ok": True, "value": value})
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
