"""`dfmt server`: one process that pays the command line's start-up once, and runs each
`dfmt` command of this installation and environment in a fork of itself (relay.py says what
the client sends and when it uses a server).

Start-up is the interpreter, numpy, scipy, typer, numba's own start (its typing and target
contexts) and loading the compiled kernels (numba's cache): ~0.8 s of every command, and
more than the planning itself in a cached solve. The server imports all of it and runs a few
small solves (`_WARM_UP`, on one thread, so no thread exists when it forks), then listens.

Each command runs in a fork, so every command starts from the same state of the server,
which no command can change: the same problem, seed and options give the same files as
without a server (tests/test_server.py). The server's parent process only accepts, forks and
reaps: it reports an exit by signal to the client, stops when told to, after `idle` minutes
with nothing running, or when the installation changes under it (its identity, checked
every few seconds), and removes its socket on the way out.
"""

from __future__ import annotations

import contextlib
import datetime
import os
import selectors
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from . import clock, fork, relay
from .errors import DfmtError

_STALE_CHECK = 5.0  # seconds between the checks of the installation
_READY_TIMEOUT = 600.0  # seconds `start` waits for the warm-up (a fresh install compiles)

# Small problems whose solves load the kernels commands use: the double integrator (τ* and
# fixed τ; DFMT*, DPRM* and BDFMT*; control bounds; shortcut and optimize), a general system
# (Clohessy–Wiltshire) and a neighbour cache.
_DI = {"system": {"preset": "double_integrator", "dim": 2},
       "state_bounds": {"lower": [0, 0, -1, -1], "upper": [1, 1, 1, 1]},
       "workspace": {"position_indices": [0, 1], "obstacles": [{"box": [0.0, 0.45, 0.6, 0.55]}]},
       "start": [0.1, 0.1, 0, 0], "goal": {"center": [0.9, 0.9, 0, 0], "radius": 0.1}}
_WARM_UP: tuple[dict[str, Any], ...] = (
    {**_DI, "planner": {"samples": 300}},
    {**_DI, "planner": {"samples": 300, "connection": "fixed", "algorithm": "dprm"}},
    {**_DI, "planner": {"samples": 300, "algorithm": "bdfmt", "refine": "shortcut"}},
    {**_DI, "planner": {"samples": 300, "refine": "optimize"},
     "control_bounds": {"lower": [-2, -2], "upper": [2, 2]}},
    {"system": {"preset": "clohessy_wiltshire", "dim": 2, "mean_motion": 1.0},
     "state_bounds": {"lower": [-1, -1.5, -0.6, -0.6], "upper": [1, 1.5, 0.6, 0.6]},
     "workspace": {"position_indices": [0, 1],
                   "obstacles": [{"circle": {"center": [0, 0], "radius": 0.25}}]},
     "start": [0.4, -1.2, 0, 0], "goal": {"center": [0, 0.35, 0, 0], "radius": 0.1},
     "planner": {"samples": 200}},
)


@dataclass(frozen=True)
class ServerStatus:
    """A running server, as it describes itself."""

    pid: int
    identity: str
    socket: str
    started: str  # ISO date
    ready_seconds: float  # start-up and warm-up
    idle_minutes: float  # 0: never stops for idleness
    commands: int  # run so far
    running: int  # running now
    current: bool = True  # serves this client's identity

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def status() -> list[ServerStatus]:
    """The servers listening in this user's server directory, this identity's first."""
    directory = Path(relay.server_directory())
    if not relay.private(directory):
        return []
    own = relay.identity()
    found = [s for path in sorted(directory.glob("*.sock")) if (s := _ask(path)) is not None]
    found = [replace(s, current=s.identity == own) for s in found]
    return sorted(found, key=lambda s: not s.current)


def stop(everyone: bool = False) -> list[ServerStatus]:
    """Stop this identity's server (every server of this user with `everyone`); the ones
    stopped. Commands they are running finish."""
    stopped = []
    for server in status():
        if (server.current or everyone) and _ask(Path(server.socket), "stop") is not None:
            stopped.append(server)
    return stopped


def start(idle_minutes: float = 60.0) -> tuple[ServerStatus, bool]:
    """This identity's server, started in the background unless it runs already; whether it
    was started now. Waits until it is ready (warm-up done)."""
    _check_idle(idle_minutes)
    path = Path(relay.socket_path())
    running = _ask(path)
    if running is not None:
        return running, False
    directory = _private_directory()
    log = directory / f"{path.stem}.log"
    # this interpreter, sys.path and environment: the server's identity is this one's
    program = (f"import sys; sys.path[:] = {sys.path!r}; from dfmt_cli.server import serve; "
               f"serve({float(idle_minutes)!r}, expected={path.stem!r})")
    with open(log, "ab") as out:
        process = subprocess.Popen([sys.executable, "-c", program], stdin=subprocess.DEVNULL,
                                   stdout=out, stderr=out, env=relay.ENVIRONMENT,
                                   start_new_session=True)
    deadline = time.monotonic() + _READY_TIMEOUT
    while time.monotonic() < deadline:
        running = _ask(path)
        if running is not None:
            return running, True
        if process.poll() is not None:
            tail = log.read_text(errors="replace").strip().splitlines()[-1:] or ["no output"]
            raise DfmtError(f"the server stopped while starting (exit code "
                            f"{process.returncode}): {tail[0]} (log: {log})")
        time.sleep(0.1)
    process.terminate()
    raise DfmtError(f"the server was not ready after {_READY_TIMEOUT:g} s (log: {log})")


def _check_idle(minutes: float) -> None:
    if not minutes >= 0:  # NaN too
        raise DfmtError(f"must be ≥ 0 minutes (0: never), got {minutes:g}", field="--idle")


def _private_directory() -> Path:
    directory = Path(relay.server_directory())
    directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    if not relay.private(directory):
        raise DfmtError(f"{directory} must be a directory of yours that no one else may enter "
                        "(mode 700), or set DFMT_SERVER_DIR to one", field="DFMT_SERVER_DIR")
    return directory


def _ask(path: Path, control: str = "status") -> ServerStatus | None:
    """The server at `path` answering `control` (status or stop), or None if none answers."""
    sock = relay.connect(path)
    if sock is None:
        return None
    with sock:
        try:
            relay.send(sock, {"control": control})
            reply, _ = relay.receive(sock)
            return ServerStatus(**reply) if reply else None
        except (OSError, ValueError, TypeError):
            return None


def serve(idle_minutes: float = 60.0, expected: str | None = None) -> None:
    """Be this identity's server until stopped (module docstring): warm up, listen, fork.
    `expected`: the identity its starter computed (a server that would not serve its starter
    stops at once)."""
    t0 = clock.start()
    _check_idle(idle_minutes)
    ident = relay.identity()
    if expected is not None and ident != expected:
        raise SystemExit(f"this process's identity {ident} is not its starter's {expected}")
    from .pages import small_pages

    small_pages()
    _warm_up()
    path = Path(relay.socket_path(ident))
    _private_directory()
    listener = _listen(path)
    if listener is None:
        print(f"a server already listens at {path}", flush=True)
        return
    Server(listener, path, ident, idle_minutes, time.monotonic() - t0).run()


def _listen(path: Path) -> socket.socket | None:
    """A listening socket at `path`, replacing a dead server's; None if a live one has it."""
    if _ask(path) is not None:
        return None
    with contextlib.suppress(FileNotFoundError):
        path.unlink()
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        listener.bind(str(path))
    except OSError:  # another server bound it first
        listener.close()
        return None
    os.chmod(path, 0o600)
    listener.listen(64)
    return listener


class Server:
    """The parent's loop: accept, fork, reap (module docstring)."""

    def __init__(self, listener: socket.socket, path: Path, ident: str, idle_minutes: float,
                 ready_seconds: float) -> None:
        self.listener = listener
        self.path = path
        self.inode = os.stat(path).st_ino
        self.ident = ident
        self.idle = idle_minutes * 60.0
        self.ready_seconds = ready_seconds
        self.started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        self.children: dict[int, socket.socket] = {}
        self.commands = 0
        self.stopping = False
        self.last = time.monotonic()

    def describe(self) -> dict[str, Any]:
        return ServerStatus(os.getpid(), self.ident, str(self.path), self.started,
                            round(self.ready_seconds, 3), self.idle / 60.0, self.commands,
                            len(self.children)).to_dict()

    def run(self) -> None:
        wake_r, wake_w = os.pipe()
        for fd in (wake_r, wake_w):
            os.set_blocking(fd, False)
        signal.set_wakeup_fd(wake_w)  # a signal (a child's exit) ends the wait at once
        signal.signal(signal.SIGCHLD, lambda signum, frame: None)
        for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
            signal.signal(signum, self._stop_on_signal)
        selector = selectors.DefaultSelector()
        selector.register(self.listener, selectors.EVENT_READ)
        selector.register(wake_r, selectors.EVENT_READ)
        print(f"dfmt server {os.getpid()} ready in {self.ready_seconds:.2f} s at {self.path}",
              flush=True)
        checked = time.monotonic()
        try:
            while not self.stopping:
                for key, _ in selector.select(timeout=1.0):
                    if key.fileobj is self.listener:
                        self._accept(wake_r, wake_w)
                    else:
                        with contextlib.suppress(OSError):
                            os.read(wake_r, 4096)
                self._reap()
                now = time.monotonic()
                if self.idle and not self.children and now - self.last > self.idle:
                    print("idle: stopping", flush=True)
                    break
                if now - checked > _STALE_CHECK:
                    checked = now
                    if relay.identity() != self.ident:
                        print("the installation or its environment changed: stopping",
                              flush=True)
                        break
                    if not self._socket_is_ours():  # removed (a temporary-file cleaner)
                        print("the socket is gone: stopping", flush=True)
                        break
        finally:
            self._close()

    def _stop_on_signal(self, signum: int, frame: object) -> None:
        self.stopping = True

    def _socket_is_ours(self) -> bool:
        try:
            return os.stat(self.path).st_ino == self.inode
        except OSError:
            return False

    def _close(self) -> None:
        if self._socket_is_ours():  # not a successor's
            with contextlib.suppress(OSError):
                self.path.unlink()
        self.listener.close()

    def _accept(self, *wake: int) -> None:
        try:
            conn, _ = self.listener.accept()
        except OSError:
            return
        fds: list[int] = []
        try:
            conn.settimeout(5.0)
            if hasattr(socket, "SO_PEERCRED"):  # elsewhere the directory's mode 700 alone
                creds = conn.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                        struct.calcsize("3i"))
                if struct.unpack("3i", creds)[1] != os.getuid():
                    raise ValueError("another user")
            message, fds = relay.receive(conn, max_fds=3)
            if message is None:
                raise ValueError("no request")
            if "control" in message:
                self._control(conn, message["control"])
                raise ValueError("done")  # close the connection
            if len(fds) != 3:
                raise ValueError("not three file descriptors")
            pid = os.fork()
        except (OSError, ValueError):
            for fd in fds:
                with contextlib.suppress(OSError):
                    os.close(fd)
            conn.close()
            return
        if pid == 0:
            fork.run_command(conn, self.listener, message, fds, wake)  # never returns
        for fd in fds:
            os.close(fd)
        self.children[pid] = conn
        self.commands += 1
        self.last = time.monotonic()

    def _control(self, conn: socket.socket, what: object) -> None:
        if what == "stop":
            self.stopping = True
        relay.send(conn, self.describe())

    def _reap(self) -> None:
        while self.children:
            try:
                pid, wait_status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            conn = self.children.pop(pid, None)
            if conn is None:
                continue
            code = os.waitstatus_to_exitcode(wait_status)
            reply: dict[str, Any] = {"exit": code}
            if code < 0:  # ended by a signal: the code a shell would show
                reply = {"exit": 128 - code, "signal": -code}
            with contextlib.suppress(OSError):
                relay.send(conn, reply)  # unless the fork sent it first
            conn.close()
            self.last = time.monotonic()


def _warm_up() -> None:
    """Load what commands use by running a few, here, on one thread (no pool thread may exist
    when the server forks): the modules of the command line and of the commands (typer
    imports its option parsing on the first parse), the kernels, matplotlib and its fonts."""
    import yaml

    from . import cli
    from .cli_support import run

    with _one_thread(), tempfile.TemporaryDirectory() as scratch:
        where = Path(scratch)
        commands = []
        for k, spec in enumerate(_WARM_UP):
            problem = where / f"warm_up_{k}.yaml"
            problem.write_text(yaml.safe_dump(spec), encoding="utf-8")
            out = ["--out", str(where / f"out_{k}"), "-q"]
            commands.append(["solve", str(problem), *out, *([] if k == 0 else ["--no-plot"])])
        cache = str(where / "cache.npz")
        commands += [["cache", "build", str(where / "warm_up_0.yaml"), "--out", cache, "-q"],
                     ["solve", str(where / "warm_up_0.yaml"), "--cache", cache, "--no-plot",
                      "--out", str(where / "out_cached"), "-q"]]
        argv = sys.argv
        try:
            for args in commands:
                sys.argv = ["dfmt", *args]
                if run(cli.app) != 0:
                    raise SystemExit(f"the warm-up command `dfmt {' '.join(args)}` failed")
        finally:
            sys.argv = argv


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    before = os.environ.get("DFMT_THREADS")
    os.environ["DFMT_THREADS"] = "1"
    try:
        yield
    finally:
        if before is None:
            del os.environ["DFMT_THREADS"]
        else:
            os.environ["DFMT_THREADS"] = before
