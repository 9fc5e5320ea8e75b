"""One notebook's run under the grader: its sandbox, started again (its cells replayed, the bad
ones left out) when a cell or call kills, hangs or breaks it, and the calls of the student's
functions, each bounded in time and in the grader's own work.

Everything a notebook costs ends by its ``timeout`` (``morolab grade --timeout``): the first run
of its cells, every call, every replay after a restart. A sandbox that breaks the channel's
protocol or spends a call's budget is stopped, its row says why, and the next call gets a fresh one.
"""

from __future__ import annotations

import time

from .cases import NOT_AN_ANSWER
from .exercises import CallFailed
from .sandbox import Limits, Sandbox, SandboxError

__all__ = ["Session", "CALL_CPU_S"]

_RESTARTS = 4
#: The grader's own CPU time one call may cost it (answering backend requests).
CALL_CPU_S = 20.0


class Session:
    """The notebook's sandbox for one grading, with the cells it runs and the problems it met.

    ``timeout`` bounds everything from ``started`` (a monotonic time, by default now) on; a
    replay after a restart gets twice what the first run took plus 10 s (within that); each call
    to a student's function has its own limit too. ``package`` is the morolab build the notebook
    sees; the cells in ``skip`` are never run. While :attr:`hidden` is true (hidden cases are
    running) the problems met go to ``hidden_problems``, the instructor's, instead of
    ``problems``, which the student reads too.
    """

    def __init__(self, text: str, cells: list[str], *, cell_timeout: float, timeout: float, limits: Limits,
                 problems: list, package=None, skip=(), hidden_problems: list | None = None,
                 started: float | None = None):
        self.text, self.cells, self.cell_timeout, self.timeout = text, cells, cell_timeout, timeout
        self.limits, self.problems, self.package = limits, problems, package
        self.hidden_problems = hidden_problems if hidden_problems is not None else []
        self.hidden = False
        self.skipped: set[int] = set(skip)
        self.ran = 0  # cells run (or skipped) in the first run; replays go up to here
        self.restarts = 0
        self.box: Sandbox | None = None
        self.off: list[str] = []
        self.replay_budget = timeout
        self.started = time.monotonic() if started is None else started  # what timeout counts from
        self.until = self.started + timeout

    def _note(self, problem: str) -> None:
        into = self.hidden_problems if self.hidden else self.problems
        if problem not in into:
            into.append(problem)

    def _cell(self, i: int, deadline: float, replay: bool = False) -> None:
        """Run cell ``i``; SandboxError when its sandbox had to be stopped."""
        seconds = min(self.cell_timeout, deadline - time.monotonic())
        if seconds <= 0:
            raise SandboxError("timeout", "out of time")
        try:
            reply = self.box.request({"op": "cell", "code": self.cells[i], "index": i + 1}, seconds,
                                     until=deadline + 3.0)  # the runner's own interrupt comes first
        except SandboxError as err:
            self.skipped.add(i)
            why = {"timeout": f"ran longer than {seconds:.3g} s and did not stop when interrupted, so its sandbox "
                              "was killed",
                   "ended": "ended the notebook's own process (os._exit, a signal, or running out of memory)"}.get(
                err.kind, f"broke the grader's protocol ({err.why}), so its sandbox was stopped")
            self._note(f"code cell {i + 1} {why}; the notebook was run again without it")
            raise
        if not reply.get("ok") and not replay:
            error = str(reply.get("error", "an error"))
            if error == "timeout":
                self._note(f"code cell {i + 1} ran longer than {seconds:.3g} s and was interrupted (an endless loop?)")
            else:
                self._note(f"code cell {i + 1} raised {error}"[:240])

    def _start(self) -> bool:
        """A fresh sandbox with the cells run so far replayed (the skipped ones left out)."""
        while self.restarts <= _RESTARTS and time.monotonic() < self.until:
            self.restarts += 1
            deadline = min(self.until, time.monotonic() + self.replay_budget)
            try:
                self.box = Sandbox(self.text, limits=self.limits, package=self.package)
                self.off = self.box.off
                for i in range(self.ran):
                    if i not in self.skipped:
                        self._cell(i, deadline, replay=True)
                return True
            except SandboxError:
                if self.box is not None:
                    self.box.stop()
        self.box = None
        if time.monotonic() >= self.until:
            self._note(self._out_of_time)
        else:
            self._note("the notebook's process could not be started again: the rest was not graded")
        return False

    @property
    def _out_of_time(self) -> str:
        return f"the notebook used all of its {self.timeout:g} s (--timeout): the rest of its cases failed"

    def run_cells(self) -> None:
        started = time.monotonic()
        self.until = self.started + self.timeout
        if not self._start():
            return
        self.restarts = 0
        while self.ran < len(self.cells):
            if time.monotonic() >= self.until:
                self._note(f"the notebook did not finish within {self.timeout:g} s: code cells "
                           f"{self.ran + 1} to {len(self.cells)} were not run")
                break
            i = self.ran
            if i in self.skipped:
                self.ran += 1
                continue
            try:
                self._cell(i, self.until)
                self.ran += 1
            except SandboxError:
                self.ran += 1
                self.box.stop()
                self.replay_budget = min(self.timeout, 2 * (time.monotonic() - started) + 10.0)
                if not self._start():
                    return
        self.replay_budget = min(self.timeout, 2 * (time.monotonic() - started) + 10.0)

    def _failed(self, err: SandboxError, name: str, seconds: float) -> CallFailed:
        """The case's failure for a sandbox stopped during a call (the row says why, once)."""
        if err.kind in ("protocol", "budget"):
            broke = "broke the grader's protocol" if err.kind == "protocol" else "cost the grader more than a case may"
            self._note(f"while {name} ran, the notebook {broke} ({err.why}): its process was stopped")
            return CallFailed(f"your notebook {broke} ({err.why})"[:300])
        if err.kind == "timeout" and time.monotonic() >= self.until:
            return CallFailed(f"not finished: the notebook used all of its {self.timeout:g} s")
        return CallFailed(f"your function took longer than {seconds:g} s and did not stop, or ended its process")

    def call(self, name: str, args, seconds: float, backend=None):
        """The student's ``name(*args)`` in the sandbox: its plain value, or CallFailed saying why not."""
        if self.box is None:
            raise CallFailed("not run: the notebook's process could not be started again")
        if self.until - time.monotonic() < 0.5:
            self._note(self._out_of_time)
            raise CallFailed(f"not run: the notebook used all of its {self.timeout:g} s")
        try:
            reply = self.box.request({"op": "call", "name": name, "args": list(args)}, seconds, on_backend=backend,
                                     until=self.until, cpu_s=CALL_CPU_S)
        except SandboxError as err:
            self.box.stop()
            failed = self._failed(err, name, seconds)
            self._start()
            raise failed from None
        if reply["ok"]:
            return reply.get("value")
        if "answer" in reply:
            raise CallFailed(f"{NOT_AN_ANSWER}: {reply['answer']}"[:300])
        error = str(reply.get("error", ""))
        if error == "missing":
            raise CallFailed(f"no function named {name} was defined")
        if error == "timeout":
            raise CallFailed(f"took longer than {seconds:g} s (an endless loop?)")
        raise CallFailed(f"your function raised {error}"[:300])

    def defined(self, name: str) -> bool:
        if self.box is None or self.until - time.monotonic() < 0.5:
            return False
        try:
            reply = self.box.request({"op": "defined", "name": name}, 5.0, until=self.until)
        except SandboxError:
            self.box.stop()
            self._start()
            return False
        return reply.get("ok") is True and reply.get("value") == 1

    def close(self) -> None:
        if self.box is not None:
            self.box.close()
