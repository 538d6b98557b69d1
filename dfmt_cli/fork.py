"""The fork of the dfmt server that runs one command (server.py): it takes on its client's
limits, working directory, terminal, environment, arguments and start time (relay.py), runs
the command as `dfmt` would, sends its exit code and exits; if its client goes away first, it
is ended as if by SIGTERM."""

from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from typing import Any

from . import clock, relay

_WATCHDOG_GRACE = 10.0  # seconds a fork whose client died has to unwind before it is ended


def run_command(conn: socket.socket, listener: socket.socket, message: dict[str, Any],
           fds: list[int], wake: tuple[int, ...]) -> None:
    """The fork that runs one command as its client would have (relay.py), then exits."""
    code = 1
    try:
        signal.set_wakeup_fd(-1)
        for fd in wake:
            os.close(fd)
        listener.close()
        for signum in (signal.SIGCHLD, signal.SIGHUP):
            signal.signal(signum, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        conn.settimeout(None)
        try:
            _become(message, fds)
        except Exception as exc:  # nothing has run: the client runs the command itself
            relay.send(conn, {"refused": f"{type(exc).__name__}: {exc}"})
            os._exit(0)
        relay.send(conn, {"pid": os.getpid()})
        finished = threading.Event()
        threading.Thread(target=_watch, args=(conn, finished), daemon=True).start()
        from . import cli
        from .cli_support import run

        code = run(cli.app)
        finished.set()
        relay.send(conn, {"exit": code})
    except BaseException:  # the fork must never return into the server's loop
        code = 1
    finally:
        os._exit(code)


def _become(message: dict[str, Any], fds: list[int]) -> None:
    """Take on the client's limits, directory, terminal, environment, arguments and start."""
    argv, cwd, env = message["argv"], message["cwd"], message["env"]
    if not (isinstance(argv, list) and all(isinstance(a, str) for a in argv) and argv
            and isinstance(cwd, str) and isinstance(env, dict)
            and all(isinstance(k, str) and isinstance(v, str) for k, v in env.items())):
        raise ValueError("a malformed request")
    import resource

    for name, (soft, hard) in message["limits"].items():
        if name not in relay.LIMITS:
            raise ValueError(f"an unknown limit {name}")
        resource.setrlimit(getattr(resource, name), (int(soft), int(hard)))
    os.chdir(cwd)
    os.umask(int(message["umask"]))
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
    for fd in fds:
        if fd > 2:
            os.close(fd)
    kept = {k: os.environ[k] for k in ("NUMBA_CACHE_DIR", "DFMT_KERNEL_CACHE")
            if k in os.environ}  # the kernel cache the server loaded (jit.py)
    os.environ.clear()
    os.environ.update(env)
    os.environ.update(kept)
    from . import display, provenance
    from .cli_support import command_process

    command_process()  # after the environment: the client's NUMPY_MADVISE_HUGEPAGE counts
    _reopen_standard_streams()
    display.open_consoles()
    sys.argv = list(argv)
    clock.started_at(float(message["start"]))
    provenance.served_by(os.getppid())


def _reopen_standard_streams() -> None:
    """sys.stdin/stdout/stderr on the client's descriptors, buffered as Python would have
    buffered them at its start (line by line on a terminal)."""
    encoding = sys.stdout.encoding or "utf-8"
    sys.stdin = open(0, encoding=encoding, closefd=False)  # noqa: SIM115
    sys.stdout = open(1, "w", buffering=1 if os.isatty(1) else -1, encoding=encoding,  # noqa: SIM115
                      errors=sys.stdout.errors, closefd=False)
    sys.stderr = open(2, "w", buffering=1, encoding=encoding,  # noqa: SIM115
                      errors="backslashreplace", closefd=False)


def _watch(conn: socket.socket, finished: threading.Event) -> None:
    """End the command if its client goes away (its terminal closed, or it was killed)."""
    try:
        while conn.recv(64):
            pass
    except OSError:
        pass
    if finished.is_set():
        return
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(_WATCHDOG_GRACE)
    os._exit(128 + signal.SIGTERM)
