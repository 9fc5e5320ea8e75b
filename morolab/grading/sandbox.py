"""The sandbox a submission runs in, and the narrow channel the grader talks to it through.

Layers, each used where the machine has it (:func:`protections` says which are off):

- bubblewrap (``bwrap``): new PID, network, IPC and UTS namespaces (no network at all, not even
  the host's loopback), a root made of read-only binds of the system, the Python environment
  and the morolab package only (no home folders, no submissions, no course files), and a
  private scratch folder on a size-limited tmpfs holding only the one notebook; and a seccomp
  filter refusing the kernel's keyrings, which no namespace separates (:data:`_SECCOMP_ARCH`);
- an unprivileged user: when the grader runs as root, the runner is started through
  ``setpriv`` as a uid of its own (one per sandbox, :func:`sandbox_uid`) with no capabilities
  and ``no_new_privs``;
- resource limits (CPU seconds, address space, file size, processes) set before the sandbox
  starts, inherited by everything in it;
- the whole process tree in its own session and process group, killed with SIGKILL when a
  cell or call overruns its time (bwrap's ``--die-with-parent`` too).
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import resource
import secrets
import select
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Limits", "Sandbox", "SandboxError", "Violation", "protections", "sandbox_uid", "free_uid", "UID_FIRST",
           "UID_BLOCK", "UID_END"]

_RUNNER = Path(__file__).with_name("runner.py")
_PACKAGE = Path(__file__).resolve().parents[1]  # the morolab package, editable or installed
_MAX_LINE = 4 * 1024 * 1024  # a reply longer than this is junk: the sandbox is stopped
_WRITE_S = 5.0  # a sandbox that takes longer than this to read a request has stopped reading


class SandboxError(Exception):
    """The sandbox was stopped. ``kind`` says why: ``"ended"`` (its process ended),
    ``"timeout"`` (it overran its time), ``"protocol"`` (it broke the channel's protocol) or
    ``"budget"`` (it cost the grader more work than a case may); ``why`` says how, for the last
    two."""

    def __init__(self, kind: str, why: str = ""):
        super().__init__(why or kind)
        self.kind, self.why = kind, why


class Violation(Exception):
    """Raised by a request's backend handler for a rule the sandbox may not go on after (a
    budget spent): the sandbox is stopped and the request fails with this message."""


@dataclass(frozen=True)
class Limits:
    """What one submission may use. Memory and file size in MB, CPU in seconds (for the whole
    run of the notebook), processes counted for the sandbox's own user."""

    cpu_s: int = 600
    memory_mb: int = 2048
    file_mb: int = 64
    processes: int = 64
    scratch_mb: int = 128


@dataclass
class _Layers:
    argv: list[str] = field(default_factory=list)
    off: list[str] = field(default_factory=list)
    uid: int | None = None
    seccomp: bytes | None = None


def _bind_roots() -> list[str]:
    """The folders the runner needs read-only: the interpreter, the environment, and every
    place on sys.path that holds installed packages (including an editable morolab)."""
    roots = {sys.base_prefix, sys.prefix, str(_PACKAGE)}
    exe = Path(sys.executable).resolve()
    roots.add(str(exe.parent.parent))
    for entry in sys.path:
        p = Path(entry or ".").resolve()
        if p.is_dir() and ("site-packages" in p.parts or "dist-packages" in p.parts):
            roots.add(str(p))
    # only outermost folders, and never the system ones bound anyway
    system = ("/usr", "/etc")
    keep = sorted(r for r in roots if not r.startswith(system))
    return [r for r in keep if not any(r != o and r.startswith(o.rstrip("/") + "/") for o in keep)]


def _parents(path: str) -> list[str]:
    parts = Path(path).parts
    return [str(Path(*parts[: i + 1])) for i in range(1, len(parts) - 1)]


#: The kernel's keyrings are not namespaced: a key a sandbox adds outlives it and, with "view"
#: for others, shows in every process's /proc/keys. The sandbox's seccomp filter refuses the three
#: keyring calls (EPERM) and every call made through another architecture's entry (x32, i386),
#: whose numbers would slip past it. Per machine: its audit architecture, the x32 bit (or 0) and
#: the numbers of add_key, request_key and keyctl.
_SECCOMP_ARCH = {"x86_64": (0xC000003E, 0x40000000, (248, 249, 250)), "aarch64": (0xC00000B7, 0, (217, 218, 219))}


def _seccomp_program() -> bytes | None:
    """The classic-BPF filter (see :data:`_SECCOMP_ARCH`) for bubblewrap's ``--seccomp``, or None
    on a machine it does not know."""
    import platform
    import struct

    known = _SECCOMP_ARCH.get(platform.machine())
    if known is None:
        return None
    arch, x32, calls = known
    allow, refuse = 0x7FFF0000, 0x00050000 | 1  # SECCOMP_RET_ALLOW, SECCOMP_RET_ERRNO | EPERM
    ld, jeq, jge, ret = 0x20, 0x15, 0x35, 0x06
    code = [(ld, 0, 0, 4), (jeq, 1, 0, arch), (ret, 0, 0, refuse), (ld, 0, 0, 0)]
    if x32:
        code += [(jge, 0, 1, x32), (ret, 0, 0, refuse)]
    for nr in calls:
        code += [(jeq, 0, 1, nr), (ret, 0, 0, refuse)]
    code.append((ret, 0, 0, allow))
    return b"".join(struct.pack("=HBBI", *op) for op in code)


def _bwrap_argv(bwrap: str, scratch_mb: int, root: bool) -> list[str]:
    """bubblewrap's command line for a sandbox (see the module's docstring), up to the command."""
    argv = [bwrap, "--die-with-parent", "--new-session", "--unshare-pid", "--unshare-net",
            "--unshare-ipc", "--unshare-uts", "--unshare-cgroup-try"]
    if not root:
        argv.append("--unshare-user")
    argv += ["--ro-bind", "/usr", "/usr", "--ro-bind", "/etc", "/etc", "--dev", "/dev", "--proc", "/proc"]
    for listing in ("/proc/keys", "/proc/key-users"):  # the keyrings of everyone else: not the sandbox's to read
        argv += ["--ro-bind-try", "/dev/null", listing]
    for link in ("bin", "lib", "lib64", "sbin"):
        target = Path("/") / link
        if target.is_symlink():
            argv += ["--symlink", os.readlink(target), str(target)]
        elif target.is_dir():
            argv += ["--ro-bind", str(target), str(target)]
    # the private /tmp first: an environment that lives under /tmp is bound onto it afterwards,
    # instead of being hidden by it
    size = str(scratch_mb * 1024 * 1024)
    for scratch in ("/tmp", "/scratch"):
        argv += ["--size", size, "--perms", "01777", "--tmpfs", scratch]
    made = set()
    for bind in _bind_roots():
        for parent in _parents(bind):
            if parent not in made and parent not in ("/usr", "/etc", "/tmp"):
                argv += ["--perms", "0755", "--dir", parent]
                made.add(parent)
        argv += ["--ro-bind", bind, bind]
    return argv


def _layers(scratch_mb: int, uid: int) -> _Layers:
    layers = _Layers()
    bwrap = shutil.which("bwrap")
    root = os.geteuid() == 0
    setpriv = shutil.which("setpriv")
    if bwrap:
        argv = _bwrap_argv(bwrap, scratch_mb, root)
        problem = _bwrap_problem(tuple(argv))
        if problem:
            layers.off.append(f"bubblewrap cannot make its sandbox here ({problem}): notebooks can read the files "
                              "your user can read and reach the network")
        else:
            layers.argv = argv
            _filter(layers)
    else:
        layers.off.append("no bubblewrap (apt-get install bubblewrap): notebooks can read the files "
                          "your user can read and reach the network")
    if root and setpriv and not layers.argv and _setpriv_problem(setpriv, uid):
        layers.off.append(f"notebooks run as root: without bubblewrap, another user cannot run this Python "
                          f"({_setpriv_problem(setpriv, uid)})")
    elif root and setpriv:
        layers.uid = uid
    elif root:
        layers.off.append("no setpriv: notebooks run as root")
    else:
        layers.off.append("the grader is not root, so notebooks run as your own user")
    return layers


def _bwrap_problem(argv: tuple) -> str:
    """Why bubblewrap fails on this machine (its complaint), or "" when it works."""
    return _run_problem((*argv, "--", "/usr/bin/true"))


def _filter(layers: _Layers) -> None:
    """The seccomp filter for ``layers`` (bubblewrap's, working), or a protection off saying why not."""
    program = _seccomp_program()
    problem = _run_problem((*layers.argv, "--", "/usr/bin/true"), program) if program else "not known for this machine"
    if problem:
        layers.off.append(f"no seccomp filter ({problem}): a notebook can leave data in the kernel's keyrings "
                          "for a later one")
    else:
        layers.seccomp = program


def _setpriv_problem(setpriv: str, uid: int) -> str:
    """Why a process switched to another user cannot run this Python and import morolab ("" if it
    can; any uid but root's has the same rights on these files, so nobody's stands for them)."""
    return _run_problem((setpriv, "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable, "-I", "-c",
                         "import morolab"))


@functools.lru_cache(maxsize=8)
def _run_problem(argv: tuple, seccomp: bytes = b"") -> str:
    """Why ``argv`` fails (its last line on stderr), or ""; with ``seccomp``, that filter is given
    to bubblewrap (``--seccomp`` before the command)."""
    try:
        with _filter_file(seccomp) as fds:
            if fds:
                cut = argv.index("--")
                argv = (*argv[:cut], "--seccomp", str(fds[0]), *argv[cut:])
            proc = subprocess.run(list(argv), capture_output=True, text=True, timeout=60, cwd="/", pass_fds=fds)
    except (OSError, subprocess.TimeoutExpired) as err:
        return str(err)[:160]
    if proc.returncode == 0:
        return ""
    return (proc.stderr.strip().splitlines() or [f"exit status {proc.returncode}"])[-1][:160]


#: Where the sandboxes' uids come from: far above any user's (Linux's uids run to 2**32 - 2). A
#: grading process of pid p owns the block of :data:`UID_BLOCK` uids from ``UID_FIRST + p *
#: UID_BLOCK`` (pids are below 2**22), so no two grading processes share one, and each sandbox it
#: starts takes the next uid of its block that no one holds: a uid per notebook.
UID_FIRST, UID_BLOCK = 2_100_000_000, 512
UID_END = UID_FIRST + 2**22 * UID_BLOCK  # below 2**32 - 1, which is no uid
_NEXT: dict[int, int] = {}


def _held_ids() -> set[int]:
    """Every uid and gid a process on this machine holds now (real, effective, saved, file system)."""
    held = set()
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            for line in status.read_text().splitlines():
                if line.startswith(("Uid:", "Gid:")):
                    held.update(int(x) for x in line.split()[1:])
        except (OSError, ValueError):
            continue
    return held


def _subordinate() -> list[tuple[int, int]]:
    """The uid and gid ranges given to users for their own namespaces (/etc/subuid, /etc/subgid)."""
    ranges = []
    for name in ("/etc/subuid", "/etc/subgid"):
        try:
            lines = Path(name).read_text().splitlines()
        except OSError:
            continue
        for line in lines:
            parts = line.strip().split(":")
            if len(parts) == 3 and parts[1].isdigit() and parts[2].isdigit():
                ranges.append((int(parts[1]), int(parts[1]) + int(parts[2])))
    return ranges


def free_uid(candidates) -> int | None:
    """The first of ``candidates`` that no user, group, subordinate range or running process
    holds (as a uid or a gid), or None."""
    import grp
    import pwd

    held, ranges = _held_ids(), _subordinate()
    for uid in candidates:
        if uid in held or any(lo <= uid < hi for lo, hi in ranges):
            continue
        try:
            pwd.getpwuid(uid)
            continue
        except KeyError:
            pass
        try:
            grp.getgrgid(uid)
            continue
        except KeyError:
            return uid
    return None


def sandbox_uid() -> int:
    """A uid (and gid) for one sandbox of this grading process: the next of its block (see
    :data:`UID_FIRST`) that nobody holds (:func:`free_uid`), so no state a sandbox leaves with its
    uid reaches the next notebook."""
    pid = os.getpid()
    first, start = UID_FIRST + pid * UID_BLOCK, _NEXT.get(pid, 0)
    uid = free_uid(first + (start + k) % UID_BLOCK for k in range(UID_BLOCK))
    if uid is None:
        raise SandboxError("ended", "no uid is free for the sandbox")
    _NEXT[pid] = uid - first + 1
    return uid


def _start_ticks(pid: int) -> int | None:
    """When process ``pid`` started (clock ticks since boot), or None when it is gone."""
    try:
        stat_line = Path(f"/proc/{pid}/stat").read_text()
        return int(stat_line.rsplit(")", 1)[1].split()[19])
    except (OSError, ValueError, IndexError):
        return None


def _uids(pid: int) -> list[int]:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("Uid:"):
                return [int(x) for x in line.split()[1:]]
    except (OSError, ValueError):
        pass
    return []


def _ours(pid: int, uid: int, since: int) -> bool:
    """Process ``pid`` runs as ``uid`` (every one of its uids) and started no earlier than ``since``."""
    ids = _uids(pid)
    if not ids or any(x != uid for x in ids):
        return False
    started = _start_ticks(pid)
    return started is not None and started >= since


def _kill_uid(uid: int, since: int) -> int:
    """SIGKILL every process the sandbox started that slipped out of its process group (by setsid,
    where there is no PID namespace to end with the sandbox): those running as the sandbox's own
    ``uid`` that started no earlier than the sandbox did (``since``, clock ticks since boot).
    Each is checked again through a handle on it before it is signalled, so a pid reused in
    between is never hit; returns how many there were."""
    found = 0
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or not _ours(int(entry.name), uid, since):
            continue
        pid = int(entry.name)
        try:
            handle = os.pidfd_open(pid) if hasattr(os, "pidfd_open") else None
        except OSError:
            continue
        try:
            if not _ours(pid, uid, since):  # the handle holds the process that was checked, or a later one
                continue
            found += 1
            if handle is not None:
                signal.pidfd_send_signal(handle, signal.SIGKILL)
            else:
                os.kill(pid, signal.SIGKILL)
        except OSError:
            continue
        finally:
            if handle is not None:
                os.close(handle)
    return found


@contextlib.contextmanager
def _filter_file(seccomp: bytes | None):
    """A readable file descriptor holding ``seccomp`` (a tuple of it, empty without one), closed after."""
    if not seccomp:
        yield ()
        return
    with tempfile.TemporaryFile() as f:
        f.write(seccomp)
        f.flush()
        f.seek(0)
        yield (f.fileno(),)


def protections() -> list[str]:
    """The protection layers missing on this machine, each as a sentence (empty: all are on)."""
    return _layers(1, 0).off


def _limit(limits: Limits):
    def apply():  # in the child, before bwrap starts
        mb = 1024 * 1024
        for which, value in ((resource.RLIMIT_CPU, limits.cpu_s), (resource.RLIMIT_AS, limits.memory_mb * mb),
                             (resource.RLIMIT_FSIZE, limits.file_mb * mb), (resource.RLIMIT_CORE, 0)):
            resource.setrlimit(which, (value, value))

    return apply


def _environment(scratch: Path | None) -> dict:
    """The runner's whole environment: paths inside the sandbox, or in ``scratch`` without one."""
    env = {
        "PATH": "/usr/bin:/bin", "LANG": "C.UTF-8", "HOME": "/scratch", "TMPDIR": "/tmp",
        "MPLBACKEND": "Agg", "MPLCONFIGDIR": "/tmp/mpl", "IPYTHONDIR": "/tmp/ipython",
        "MOROLAB_GRADING": "1", "MOROLAB_TEST": "1", "MOROLAB_OUTPUT": "/tmp/output.txt",
        "PYTHONDONTWRITEBYTECODE": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
    }
    if scratch is not None:
        env.update(HOME=str(scratch), TMPDIR=str(scratch), MPLCONFIGDIR=str(scratch / ".mpl"),
                   IPYTHONDIR=str(scratch / ".ipython"), MOROLAB_OUTPUT=str(scratch / "output.txt"))
    return env


class Sandbox:
    """One submission's runner, started in the sandbox, with the channel to it.

    :meth:`request` sends a request and waits for the reply with its id; backend requests
    arriving meanwhile go to ``on_backend``. Anything else on the channel (a line that is not a
    well-formed reply to that request) is a protocol violation: the sandbox is stopped. Any
    failure of the sandbox raises :class:`SandboxError` and leaves it stopped. ``package`` is the
    build of morolab the notebook sees instead of the installed package. With
    ``MOROLAB_SANDBOX_DEBUG=1`` in the environment, what bubblewrap or the runner print before the
    runner takes over its output reaches the grader's stderr (to see why a sandbox does not start).
    """

    def __init__(self, notebook_text: str, *, limits: Limits = Limits(), uid: int | None = None,
                 package: Path | None = None):
        self.limits = limits
        self._dir = Path(tempfile.mkdtemp(prefix="morolab-grade-"))
        uid = uid if uid is not None else sandbox_uid()  # one uid per sandbox: never shared, held by no one
        layers = _layers(limits.scratch_mb, uid)
        self.off = layers.off
        self.uid = layers.uid
        inner, runner, env, cwd = self._inside(layers, notebook_text, package)
        if layers.uid is not None:
            inner += [shutil.which("setpriv") or "setpriv", f"--reuid={layers.uid}", f"--regid={layers.uid}",
                      "--clear-groups", "--inh-caps=-all", "--bounding-set=-all", "--no-new-privs"]
        preexec = _limit(limits)
        nproc = limits.processes

        def start():
            preexec()
            if layers.uid is not None:  # counted for the sandbox's own uid, so root is unaffected
                resource.setrlimit(resource.RLIMIT_NPROC, (nproc, nproc))

        debug = os.environ.get("MOROLAB_SANDBOX_DEBUG")
        with _filter_file(layers.seccomp if layers.argv else None) as fds:
            if fds:  # bubblewrap's options end at its first bare "--"
                cut = inner.index("--")
                inner[cut:cut] = ["--seccomp", str(fds[0])]
            self.proc = subprocess.Popen(
                inner + [sys.executable, "-I", "-B", runner], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                stderr=None if debug else subprocess.DEVNULL, env=env, cwd=cwd, preexec_fn=start,
                start_new_session=True, pass_fds=fds,
            )
        self.since = _start_ticks(self.proc.pid) or 0  # what the sandbox starts, it starts after this
        self._buffer = b""
        os.set_blocking(self.proc.stdout.fileno(), False)
        os.set_blocking(self.proc.stdin.fileno(), False)
        ready = self._read_line(time.monotonic() + 30.0)
        if ready != {"ready": True}:
            self._violate("it spoke before the grader asked anything")

    def _inside(self, layers: _Layers, notebook_text: str, package: Path | None):
        """The command line before the interpreter, the runner's path, its environment and working
        folder: bubblewrap's binds (the package build mounted where the package is, the notebook
        the scratch folder's one file), or without bubblewrap a scratch folder of the grader's."""
        if layers.argv:
            nb = self._dir / "notebook.ipynb"
            nb.write_text(notebook_text, encoding="utf-8")
            build = ["--ro-bind", str(package), str(_PACKAGE)] if package is not None else []
            inner = layers.argv + build + ["--ro-bind", str(nb), "/scratch/notebook.ipynb", "--perms", "0755",
                                           "--dir", "/opt", "--ro-bind", str(_RUNNER), "/opt/morolab-runner.py",
                                           "--chdir", "/scratch", "--"]
            return inner, "/opt/morolab-runner.py", _environment(None), "/"
        scratch = self._dir / "scratch"
        scratch.mkdir()
        self._dir.chmod(0o711)  # the sandbox's user may enter, not list
        (scratch / "notebook.ipynb").write_text(notebook_text, encoding="utf-8")
        shutil.copy(_RUNNER, self._dir / "runner.py")
        env = _environment(scratch)
        if package is not None:
            env["MOROLAB_PACKAGE_BUILD"] = str(package.parent)
        if layers.uid is not None:
            os.chown(scratch, layers.uid, layers.uid)
        return [], str(self._dir / "runner.py"), env, str(scratch)

    # ---- the channel -------------------------------------------------------------------------
    def _violate(self, why: str):
        self.stop()
        raise SandboxError("protocol", why)

    def _message(self, line: bytes) -> dict:
        try:
            message = json.loads(line)
        except Exception:  # not JSON, or nested past what the parser takes
            self._violate("it wrote a line that is not a JSON object on the grader's channel")
        if not isinstance(message, dict):
            self._violate("it wrote a line that is not a JSON object on the grader's channel")
        return message

    def _read_line(self, deadline: float) -> dict:
        while True:
            if b"\n" in self._buffer:
                line, self._buffer = self._buffer.split(b"\n", 1)
                return self._message(line)
            if len(self._buffer) > _MAX_LINE:
                self._violate("it flooded the grader's channel")
            left = deadline - time.monotonic()
            if left <= 0:
                self.stop()
                raise SandboxError("timeout")
            ready, _, _ = select.select([self.proc.stdout], [], [], min(left, 1.0))
            if ready:
                chunk = os.read(self.proc.stdout.fileno(), 65536)
                if not chunk:
                    self.stop()
                    raise SandboxError("ended")
                self._buffer += chunk

    def _write(self, message: dict, deadline: float) -> None:
        """Write one line without ever blocking: a sandbox that does not read it by ``deadline``
        has stopped reading the channel (a protocol violation)."""
        data = memoryview((json.dumps(message) + "\n").encode())
        fd = self.proc.stdin.fileno()
        while data:
            left = deadline - time.monotonic()
            if left <= 0:
                self._violate("it stopped reading the grader's replies")
            _, ready, _ = select.select([], [fd], [], min(left, 1.0))
            if not ready:
                continue
            try:
                data = data[os.write(fd, data):]
            except BlockingIOError:
                continue
            except OSError:  # the pipe is closed: the runner ended
                self.stop()
                raise SandboxError("ended") from None

    def request(self, message: dict, seconds: float, *, on_backend=None, until: float | None = None,
                cpu_s: float | None = None) -> dict:
        """Send ``message`` with a fresh id and return the reply carrying that id. ``seconds``
        bounds the runner's own time; the grader waits 3 s more, then stops the sandbox. Time
        spent answering backend requests extends the wait, up to ``until`` (a monotonic
        deadline: the notebook's whole time) and at most by max(3 ``seconds``, 60 s); the grader's
        own CPU time spent on them stops the sandbox past ``cpu_s``."""
        rid = secrets.token_hex(12)
        now, cpu = time.monotonic(), time.process_time()
        deadline, hard = now + seconds + 3.0, now + seconds + 3.0 + max(3 * seconds, 60.0)
        if until is not None:
            deadline, hard = min(deadline, until), min(hard, until)
        self._write({**message, "id": rid, "timeout": seconds}, min(deadline, now + _WRITE_S))
        while True:
            reply = self._read_line(deadline)
            if reply.get("id") != rid:
                self._violate("it wrote a reply to a request the grader did not make")
            if "backend" not in reply:
                return self._checked(reply)
            spent = time.monotonic()
            self._write({**self._answer(reply, on_backend), "id": rid}, spent + _WRITE_S)
            deadline = min(hard, deadline + time.monotonic() - spent)
            if cpu_s is not None and time.process_time() - cpu > cpu_s:
                self.stop()
                raise SandboxError("budget", f"answering its backend requests cost the grader more than {cpu_s:g} s "
                                             "of CPU")

    def _checked(self, reply: dict) -> dict:
        """A reply of the runner's form (ok, and a text where it says why not), or a violation."""
        texts = all(isinstance(reply.get(k, ""), str) for k in ("error", "answer"))
        if not isinstance(reply.get("ok"), bool) or not texts:
            self._violate("it wrote a reply that is not of the runner's form")
        return reply

    def _answer(self, reply: dict, on_backend) -> dict:
        """The grader's answer to one backend request: its value, or the reason it is refused (a
        :class:`Violation` stops the sandbox instead)."""
        method, args = reply.get("backend"), reply.get("args", [])
        if not isinstance(method, str) or not isinstance(args, list):
            self._violate("it wrote a backend request that is not of the runner's form")
        try:
            if on_backend is None:
                raise ValueError("this exercise has no backend")
            return {"op": "backend", "value": on_backend(method, args)}
        except Violation as err:
            self.stop()
            raise SandboxError("budget", str(err)) from None
        except Exception as err:  # a refused backend request fails the student's call, not the grader
            return {"op": "backend", "error": f"{type(err).__name__}: {err}"[:300]}

    # ---- stopping ------------------------------------------------------------------------------
    def stop(self) -> None:
        """Kill the whole process tree (its process group) and remove the scratch files."""
        proc = getattr(self, "proc", None)
        if proc is not None and proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL always lands
                pass
        if getattr(self, "uid", None) is not None:
            end = time.monotonic() + 5.0  # a PID namespace's processes die just after its init
            while _kill_uid(self.uid, getattr(self, "since", 0)) and time.monotonic() < end:
                time.sleep(0.02)
        if proc is not None:
            for stream in (proc.stdin, proc.stdout):
                try:
                    stream.close()
                except Exception:
                    pass
        shutil.rmtree(self._dir, ignore_errors=True)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._write({"op": "quit", "id": "quit", "timeout": 1}, time.monotonic() + 1.0)
                self.proc.wait(2)
            except (SandboxError, subprocess.TimeoutExpired):
                pass
        self.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
