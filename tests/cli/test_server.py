"""`dfmt server`: a command run by the server writes the same files as the command run alone,
keeps its exit code, its one-line errors and its Ctrl-C, ends when its client dies, and a
server is used only by clients of its own installation, environment and user."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dfmt_cli import relay

DFMT = Path(sys.executable).with_name("dfmt")
pytestmark = pytest.mark.skipif(not DFMT.exists() or not hasattr(socket, "send_fds"),
                                reason="needs the installed `dfmt` script and fd passing")
PROBLEM = "problems/free_di2.yaml"


def dfmt(*args: str, env: dict[str, str], check: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run([str(DFMT), *args], capture_output=True, text=True, env=env,
                          check=check, timeout=600)


def environment(directory: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "DFMT_SERVER"}
    env["DFMT_SERVER_DIR"] = str(directory)
    return env


def start(directory: Path, idle: str = "10") -> tuple[dict[str, str], dict]:
    directory.mkdir(mode=0o700, exist_ok=True)
    directory.chmod(0o700)
    env = environment(directory)
    started = dfmt("server", "start", "--idle", idle, "--json", env=env, check=True)
    return env, json.loads(started.stdout)


def running(env: dict[str, str]) -> list[dict]:
    return json.loads(dfmt("server", "status", "--json", env=env, check=True).stdout)["servers"]


def wait_until(condition, seconds: float = 30.0) -> bool:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.2)
    return False


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    env, info = start(tmp_path_factory.mktemp("servers"))
    yield env, info
    dfmt("server", "stop", "--all", env=env)
    if wait_until(lambda: not running(env), 10.0) is False:
        os.kill(info["pid"], signal.SIGKILL)


def result(directory: Path) -> dict:
    """trajectory.json less what differs between any two runs (date, times, who ran it)."""
    record = json.loads((directory / "trajectory.json").read_text())
    for key in ("wall", "timing"):
        record.pop(key)
    record["created"] = {k: v for k, v in record["created"].items()
                         if k not in ("date", "server", "command")}
    return record


def command_of(directory: Path) -> str:
    return json.loads((directory / "trajectory.json").read_text())["created"]["command"]


def server_of(directory: Path) -> int | None:
    return json.loads((directory / "trajectory.json").read_text())["created"]["server"]


def test_a_served_command_writes_the_same_files_as_the_command_run_alone(served, tmp_path):
    env, info = served
    here = {**env, "DFMT_SERVER": "off"}
    cache = str(tmp_path / "cache.npz")
    assert dfmt("cache", "build", PROBLEM, "--samples", "400", "--out", cache, "-q",
                env=env).returncode == 0
    for name, extra in (("plain", []), ("cached", ["--cache", cache])):
        a, b = tmp_path / f"{name}_served", tmp_path / f"{name}_here"
        assert dfmt("solve", PROBLEM, "--samples", "400", "--out", str(a), *extra, env=env,
                    check=True).stdout.startswith("problem")
        dfmt("solve", PROBLEM, "--samples", "400", "--out", str(b), *extra, env=here,
             check=True)
        assert server_of(a) == info["pid"] and server_of(b) is None
        assert result(a) == result(b)
        assert command_of(a) == " ".join(["dfmt solve", PROBLEM, "--samples 400 --out", str(a),
                                          *extra])
        assert (a / "plot.png").read_bytes() == (b / "plot.png").read_bytes()
        assert (a / "timeseries.png").read_bytes() == (b / "timeseries.png").read_bytes()
    assert running(env)[0]["commands"] >= 3


def test_a_served_command_counts_its_time_from_its_own_start(served, tmp_path):
    """The wall record counts from the client's start, not the server's."""
    env, _ = served
    t0 = time.monotonic()
    dfmt("solve", PROBLEM, "--samples", "300", "--no-plot", "--out", str(tmp_path), "-q",
         env=env, check=True)
    elapsed = time.monotonic() - t0
    wall = json.loads((tmp_path / "trajectory.json").read_text())["wall"]
    assert 0 <= wall["startup"] <= wall["before_writing"] <= elapsed


def test_on_a_terminal_the_served_command_prints_as_it_would_alone(served, tmp_path):
    """Colours and the terminal's width come from the client's terminal, not the server's
    log: the consoles are opened again in the fork."""
    import pty

    env, _ = served
    outputs = []
    for name, extra in (("served", {}), ("here", {"DFMT_SERVER": "off"})):
        master, slave = pty.openpty()
        process = subprocess.Popen([str(DFMT), "solve", PROBLEM, "--samples", "300", "--no-plot",
                                    "--out", str(tmp_path / name)], stdin=slave, stdout=slave,
                                   stderr=slave, env={**env, **extra, "TERM": "xterm"})
        os.close(slave)
        chunks = []
        while True:
            try:
                chunk = os.read(master, 65536)
            except OSError:  # the terminal closed with the process
                break
            if not chunk:
                break
            chunks.append(chunk)
        os.close(master)
        assert process.wait(timeout=120) == 0
        outputs.append(b"".join(chunks).decode(errors="replace"))
    served_text, here_text = outputs
    assert "\x1b[" in here_text and "\x1b[" in served_text
    def labels(text: str) -> list[str]:  # the summary's bold row labels, in order
        return re.findall(r"\x1b\[1m([a-z]+) *\x1b\[0m", text)

    assert labels(served_text) == labels(here_text)
    assert {"problem", "status", "cost", "wall", "wrote"} <= set(labels(served_text))


def test_errors_keep_their_one_line_and_exit_code(served, tmp_path):
    env, _ = served
    bad = tmp_path / "bad.yaml"
    bad.write_text("samples: 3\n")
    for args in (["solve", str(bad)], ["solve", PROBLEM, "--samples", "1"], ["--version"]):
        there, here = dfmt(*args, env=env), dfmt(*args, env={**env, "DFMT_SERVER": "off"})
        assert (there.returncode, there.stdout, there.stderr) == (
            here.returncode, here.stdout, here.stderr)
    assert dfmt("solve", str(bad), env=env).stderr.count("\n") == 1


def _long_solve(env: dict[str, str], out: Path) -> subprocess.Popen:
    process = subprocess.Popen([str(DFMT), "solve", "problems/maze_di.yaml", "--samples",
                                "200000", "--no-plot", "--out", str(out)], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert wait_until(lambda: running(env)[0]["running"] == 1), "the command never started"
    return process


def test_the_fork_takes_on_the_clients_resource_limits(served, tmp_path):
    """A file-size limit of the client's stops the served command's writes as it would stop
    its own."""
    import resource

    env, _ = served

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, resource.getrlimit(
            resource.RLIMIT_FSIZE)[1]))

    for extra in ({}, {"DFMT_SERVER": "off"}):
        done = subprocess.run([str(DFMT), "solve", PROBLEM, "--samples", "300", "--no-plot",
                               "--out", str(tmp_path / str(len(extra)))],
                              env={**env, **extra}, capture_output=True, text=True,
                              preexec_fn=small_files, timeout=600)
        assert done.returncode == 2 and "File too large" in done.stderr, done.stderr


def test_invalid_idle_times_are_refused(tmp_path):
    env = environment(tmp_path)
    for args in (["start", "--idle", "-1"], ["run", "--idle", "nan"]):
        done = dfmt("server", *args, env=env)
        assert done.returncode == 2
        assert done.stderr.startswith("error: --idle must be ≥ 0 minutes") and (
            done.stderr.count("\n") == 1)


def _state(pid: int) -> str:
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().split(")")[-1].split()[0]


def test_ctrl_z_suspends_the_served_command_with_its_client(served, tmp_path):
    env, info = served
    process = _long_solve(env, tmp_path / "out")
    server = info["pid"]
    with open(f"/proc/{server}/task/{server}/children") as fh:
        (fork_pid,) = [int(p) for p in fh.read().split()]
    process.send_signal(signal.SIGTSTP)
    assert wait_until(lambda: _state(process.pid) == "T" and _state(fork_pid) == "T", 10.0)
    process.send_signal(signal.SIGCONT)
    assert wait_until(lambda: _state(fork_pid) != "T", 10.0)
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 130


def test_ctrl_c_stops_the_served_command_and_leaves_nothing(served, tmp_path):
    env, _ = served
    process = _long_solve(env, tmp_path / "out")
    process.send_signal(signal.SIGINT)
    assert process.wait(timeout=60) == 130
    assert wait_until(lambda: running(env)[0]["running"] == 0)
    assert not (tmp_path / "out" / "trajectory.json").exists()
    assert not list(tmp_path.glob("out/*.tmp*"))


def test_a_killed_client_ends_its_command(served, tmp_path):
    env, _ = served
    process = _long_solve(env, tmp_path / "out")
    process.kill()
    process.wait(timeout=10)
    assert wait_until(lambda: running(env)[0]["running"] == 0, 30.0)


@pytest.mark.parametrize("change", ["off", "environment", "shared directory"])
def test_no_server_is_used_unless_it_is_this_installations_and_private(served, tmp_path,
                                                                        change):
    env, _ = served
    directory = Path(env["DFMT_SERVER_DIR"])
    if change == "off":
        env = {**env, "DFMT_SERVER": "off"}
    elif change == "environment":  # read when modules are imported: another identity
        env = {**env, "PYTHONDFMTTEST": "1"}
    else:
        directory.chmod(0o755)
    try:
        dfmt("solve", PROBLEM, "--samples", "300", "--no-plot", "--out", str(tmp_path), "-q",
             env=env, check=True)
    finally:
        directory.chmod(0o700)
    assert server_of(tmp_path) is None


def test_stop_ends_the_server_and_its_socket(tmp_path):
    env, info = start(tmp_path / "s")
    again = json.loads(dfmt("server", "start", "--json", env=env, check=True).stdout)
    assert again["status"] == "running" and again["pid"] == info["pid"]
    stopped = json.loads(dfmt("server", "stop", "--json", env=env, check=True).stdout)
    assert [s["pid"] for s in stopped["servers"]] == [info["pid"]]
    assert wait_until(lambda: not list((tmp_path / "s").glob("*.sock")), 10.0)
    dfmt("solve", PROBLEM, "--samples", "300", "--no-plot", "--out", str(tmp_path / "o"), "-q",
         env=env, check=True)
    assert server_of(tmp_path / "o") is None


def test_a_server_whose_socket_is_removed_stops(tmp_path):
    _, info = start(tmp_path / "s")
    Path(info["socket"]).unlink()
    assert wait_until(lambda: not _alive(info["pid"]), 20.0)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as fh:  # a zombie (reaped by nobody here) has stopped
        return fh.read().split(")")[-1].split()[0] != "Z"


def test_a_request_the_fork_cannot_take_on_is_refused_before_anything_runs(served, tmp_path):
    """The client then runs the command itself (relay.relay returns None)."""
    _, info = served
    with relay.connect(Path(info["socket"])) as sock:
        relay.send(sock, {"argv": ["dfmt", "--version"], "cwd": str(tmp_path / "gone"),
                          "env": {}, "umask": 0o22, "start": 0.0, "limits": {}}, [0, 1, 2])
        reply, _ = relay.receive(sock)
    assert "refused" in reply and "gone" in reply["refused"]


def test_messages_are_bounded_and_must_be_objects():
    for payload in (relay._HEADER.pack(relay.MAX_MESSAGE + 1), relay._HEADER.pack(2) + b"[]",
                    relay._HEADER.pack(10) + b"{}"):
        a, b = socket.socketpair()
        with a, b:
            a.sendall(payload)
            a.shutdown(socket.SHUT_WR)
            with pytest.raises(ValueError):
                relay.receive(b)
    a, b = socket.socketpair()
    with a, b:  # back to back (a fork's pid, then its exit code): each read on its own
        relay.send(a, {"x": "y" * 200_000})
        relay.send(a, {"exit": 3})
        assert relay.receive(b)[0] == {"x": "y" * 200_000}
        assert relay.receive(b)[0] == {"exit": 3}


def test_the_entry_point_imports_no_numpy_before_it_asks_a_server():
    code = ("import sys, dfmt_cli, dfmt_cli.relay; "
            "print(sorted(m for m in ('numpy', 'typer', 'numba') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_the_sockets_directory_is_dfmts_own_then_the_runtime_directorys_then_a_temporary_one(
        monkeypatch, tmp_path):
    import tempfile

    monkeypatch.setenv("DFMT_SERVER_DIR", str(tmp_path / "own"))
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "run"))
    assert relay.server_directory() == str(tmp_path / "own")
    assert relay.socket_path("abc") == str(tmp_path / "own" / "abc.sock")
    monkeypatch.delenv("DFMT_SERVER_DIR")
    assert relay.server_directory() == str(tmp_path / "run" / "dfmt")
    monkeypatch.delenv("XDG_RUNTIME_DIR")
    assert relay.server_directory() == os.path.join(tempfile.gettempdir(), f"dfmt-{os.getuid()}")


def test_the_entry_point_imports_only_what_it_needs_to_ask_a_server():
    """Every command pays the client's imports, served or not: typing, pathlib and tempfile
    would add 10 ms to each (-S: without site, whose .pth files may import anything)."""
    code = ("import sys, dfmt_cli.relay; print(sorted(m for m in ('typing', 'pathlib', "
            "'tempfile', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-S", "-c", code], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[2]).stdout
    assert out.strip() == "[]"


def test_a_server_stops_when_idle_and_when_the_installation_changes(tmp_path):
    """Last in this module: changing the installation stops every server of it."""
    env, info = start(tmp_path / "idle", idle="0.02")  # 1.2 s
    assert wait_until(lambda: not running(env), 15.0)
    assert not list((tmp_path / "idle").glob("*.sock"))
    env, info = start(tmp_path / "changed")
    # the package the `dfmt` script imports (site-packages when installed, not this checkout)
    package = subprocess.run([sys.executable, "-c", "import dfmt_cli.relay as r; print(r.PACKAGE)"],
                             cwd=tmp_path, capture_output=True, text=True, check=True).stdout
    source = Path(package.strip()) / "version.py"
    stat = source.stat()
    os.utime(source, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
    try:
        dfmt("solve", PROBLEM, "--samples", "300", "--no-plot", "--out", str(tmp_path / "o"),
             "-q", env=env, check=True)
        assert server_of(tmp_path / "o") is None  # another identity: run here
        assert wait_until(lambda: not list((tmp_path / "changed").glob("*.sock")), 30.0)
    finally:
        os.utime(source, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        if running(env):
            os.kill(info["pid"], signal.SIGKILL)
