"""The `dfmt` command's entry point: run the command in a running `dfmt server` if one serves
this installation and environment, else here.

A server (server.py) is a process that has imported numpy, numba, scipy and matplotlib and
loaded the compiled kernels; each command it is given runs in a fork of it, with this
process's arguments, working directory, environment, umask, resource limits and terminal (the
three standard file descriptors are passed over the socket), so the results are the same files,
bit for bit (tests/cli/test_server.py), and the ~0.8 s of start-up (imports, numba's start,
loading the kernels) is paid once per server instead of once per command. Signals this
process receives (Ctrl-C, SIGTERM, SIGHUP, SIGQUIT) are forwarded to the fork, Ctrl-Z stops
both, the fork's exit code becomes this process's, and if this process dies the fork is
stopped.

This module imports only the standard library: it runs before anything heavy is loaded. A
server is used only when its socket sits in a directory of this user's that nobody else can
enter, and its name is this process's `identity`: a hash of the interpreter, sys.path (and
each entry's modification time, which a pip install changes), every source file of the
package (size and modification time) and the environment variables read at import time.
Anything else (no server, another identity, a refusal) runs the command here, as if there
were no server. `DFMT_SERVER=off` skips the server altogether.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import resource
import signal
import socket
import struct
import sys

from . import clock
from .blas_threads import one_blas_thread

# typing.TYPE_CHECKING without importing typing: typing, pathlib and tempfile would cost every
# command 10 ms more here
TYPE_CHECKING = False
if TYPE_CHECKING:
    from typing import Any

PACKAGE = os.path.dirname(os.path.realpath(__file__))
# environment variables that act when modules are imported (the server's were read then):
# a client whose values differ has another identity
_IMPORT_TIME_VARIABLES = ("PYTHON", "NUMBA_", "NUMPY_", "OMP_", "OPENBLAS_", "MKL_", "GOTO_",
                          "BLIS_", "VECLIB_", "MPL", "LD_", "LANG", "LC_", "DFMT_KERNEL_CACHE",
                          "XDG_CACHE_HOME", "HOME", "TMPDIR")
# limits the fork takes on from the client (it refuses, and the client runs the command
# itself, if one cannot be set)
LIMITS = ("RLIMIT_AS", "RLIMIT_DATA", "RLIMIT_FSIZE", "RLIMIT_NOFILE", "RLIMIT_CPU",
          "RLIMIT_CORE")
FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT)
MAX_MESSAGE = 1 << 20  # bytes: a request is an argv and an environment
_REPLY_TIMEOUT = 30.0  # seconds for a server to fork and answer (it does in milliseconds)
_HEADER = struct.Struct("!I")
one_blas_thread()  # before anything imports numpy, here and in the processes started from here
# the environment as the user gave it (with that default): dfmt sets variables of its own
# later (pages.py, jit.py)
ENVIRONMENT = dict(os.environ)


def server_directory() -> str:
    """Where the servers' sockets are: `$DFMT_SERVER_DIR`, else `$XDG_RUNTIME_DIR/dfmt`, else
    `<temporary directory>/dfmt-<uid>`."""
    if os.environ.get("DFMT_SERVER_DIR"):
        return os.environ["DFMT_SERVER_DIR"]
    if os.environ.get("XDG_RUNTIME_DIR"):
        return os.path.join(os.environ["XDG_RUNTIME_DIR"], "dfmt")
    import tempfile

    return os.path.join(tempfile.gettempdir(), f"dfmt-{os.getuid()}")


def private(directory: str | os.PathLike[str]) -> bool:
    """Whether `directory` is a real directory of this user that no one else may enter."""
    try:
        st = os.lstat(directory)
    except OSError:
        return False
    return (st.st_uid == os.getuid() and (st.st_mode & 0o077) == 0
            and os.path.isdir(directory) and not os.path.islink(directory))


def identity(environ: dict[str, str] | None = None) -> str:
    """What a server must share with a client to run its commands (module docstring)."""
    environ = ENVIRONMENT if environ is None else environ
    digest = hashlib.sha256()

    def add(*parts: object) -> None:
        digest.update(repr(parts).encode())

    add(sys.executable, sys.version, os.getuid())
    for entry in sys.path:  # "" is the working directory: its contents change, not Python's
        try:
            add(entry, os.stat(entry).st_mtime_ns if entry else None)
        except OSError:
            add(entry, None)
    for root, dirs, files in os.walk(PACKAGE):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(files):
            if name.endswith(".py"):
                st = os.stat(os.path.join(root, name))
                add(os.path.relpath(os.path.join(root, name), PACKAGE), st.st_size,
                    st.st_mtime_ns)
    add(sorted((k, v) for k, v in environ.items() if k.startswith(_IMPORT_TIME_VARIABLES)))
    return digest.hexdigest()[:20]


def socket_path(ident: str | None = None) -> str:
    return os.path.join(server_directory(), f"{ident or identity()}.sock")


def send(sock: socket.socket, message: dict[str, Any], fds: list[int] | None = None) -> None:
    """One message: its length, then its JSON (with file descriptors alongside, if any)."""
    data = json.dumps(message).encode()
    payload = _HEADER.pack(len(data)) + data
    if fds:
        sent = socket.send_fds(sock, [payload], fds)
        sock.sendall(payload[sent:])
    else:
        sock.sendall(payload)


def receive(sock: socket.socket, max_fds: int = 0) -> tuple[dict[str, Any] | None, list[int]]:
    """The next message and the file descriptors sent with it; (None, []) at the end of the
    stream. A message over MAX_MESSAGE bytes or not a JSON object raises ValueError. Reads
    exactly one message: the fork's pid and its exit code may arrive back to back."""
    if max_fds:  # the descriptors come with the message's first bytes
        head, fds, _, _ = socket.recv_fds(sock, _HEADER.size, max_fds)
    else:
        head, fds = sock.recv(_HEADER.size), []
    if not head:
        return None, fds
    head += _exactly(sock, _HEADER.size - len(head))
    (size,) = _HEADER.unpack(head)
    if size > MAX_MESSAGE:
        raise ValueError(f"a message of {size} bytes")
    message = json.loads(_exactly(sock, size))
    if not isinstance(message, dict):
        raise ValueError("a message that is not an object")
    return message, fds


def _exactly(sock: socket.socket, count: int) -> bytes:
    data = bytearray()
    while len(data) < count:
        more = sock.recv(min(65536, count - len(data)))
        if not more:
            raise ValueError("a truncated message")
        data += more
    return bytes(data)


def connect(path: str | os.PathLike[str], timeout: float = 2.0) -> socket.socket | None:
    """A connection to the server listening at `path`, if it is ours and answers."""
    if not private(os.path.dirname(os.fspath(path))):
        return None
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout)
    try:
        sock.connect(os.fspath(path))
    except OSError:
        sock.close()
        return None
    return sock


def request(argv: list[str]) -> dict[str, Any]:
    """What the fork needs to be this process (module docstring)."""
    mask = os.umask(0)
    os.umask(mask)
    return {"argv": [sys.argv[0] if sys.argv else "dfmt", *argv], "cwd": os.getcwd(),
            "env": dict(os.environ), "umask": mask, "start": clock.start(),
            "limits": {name: resource.getrlimit(getattr(resource, name)) for name in LIMITS}}


def relay(argv: list[str]) -> int | None:
    """Run `dfmt argv` in this identity's server and return its exit code, or None when no
    server takes it (the caller runs it then)."""
    if os.environ.get("DFMT_SERVER", "").lower() in ("0", "off", "no", "false"):
        return None
    if argv[:1] == ["server"]:
        return None
    sock = connect(socket_path())
    if sock is None:
        return None
    with sock:
        try:
            send(sock, request(argv), [0, 1, 2])
            # the fork's first word; a client that gave up sooner could run the command beside
            # a fork that was about to (closing the socket ends a fork: fork._watch)
            sock.settimeout(_REPLY_TIMEOUT)
            reply, _ = receive(sock)
        except (OSError, ValueError):
            return None
        except KeyboardInterrupt:  # Ctrl-C before the fork's pid came: closing ends it
            return 130
        if not reply or "pid" not in reply:
            return None  # refused (or gone): nothing has run yet
        return _wait(sock, int(reply["pid"]))


def _wait(sock: socket.socket, pid: int) -> int:
    """Forward signals to the fork until its exit code arrives."""

    def forward(signum: int, frame: object) -> None:
        with contextlib.suppress(OSError):
            os.kill(pid, signum)

    def suspend(signum: int, frame: object) -> None:  # Ctrl-Z: the fork stops with us
        with contextlib.suppress(OSError):
            os.kill(pid, signal.SIGSTOP)
        os.kill(os.getpid(), signal.SIGSTOP)

    for signum in FORWARDED:
        signal.signal(signum, forward)
    signal.signal(signal.SIGTSTP, suspend)
    signal.signal(signal.SIGCONT, forward)
    sock.settimeout(None)
    try:
        reply, _ = receive(sock)
    except (OSError, ValueError):
        reply = None
    if not reply or "exit" not in reply:
        print("dfmt: the server's process for this command ended without an exit code",
              file=sys.stderr)
        return 1
    if reply.get("signal"):
        print(f"dfmt: the command was ended by signal {reply['signal']}", file=sys.stderr)
    return int(reply["exit"])


def main() -> None:
    """The `dfmt` console script."""
    code = relay(sys.argv[1:])
    if code is None:
        from .cli import main as run_here

        run_here()
    sys.stdout.flush()
    os._exit(code if code is not None else 0)
