"""`dfmt server start|stop|status|run` (server.py): the options, the calls, what they print."""

from __future__ import annotations

from typing import Any

import typer
from rich.markup import escape
from rich.table import Table

from . import display
from .cli_support import command

server_app = typer.Typer(no_args_is_help=True,
                         help="A background process that runs this installation's commands "
                              "without their ~0.8 s of start-up: start, stop, status.")


IDLE = typer.Option(60.0, "--idle", metavar="MINUTES",
                    help="Stop after this long with no command (0: never).")


@command(server_app, "start", "dfmt server start --idle 120")
def server_start_command(idle: float = IDLE) -> None:
    """Start this installation's server in the background (unless it runs already) and wait
    until it is ready. From then on every `dfmt` command run with the same Python, packages
    and environment runs in a fork of it: the same results, without the start-up (imports,
    numba, loading the compiled kernels). DFMT_SERVER=off runs a command without it."""
    from . import server

    server_started(*server.start(idle))


@command(server_app, "stop", "dfmt server stop")
def server_stop_command(every: bool = typer.Option(
        False, "--all", help="Stop every server of yours, for any installation.")) -> None:
    """Stop this installation's server; commands it is running finish first."""
    from . import server

    server_stopped(server.stop(every))


@command(server_app, "status", "dfmt server status --json")
def server_status_command() -> None:
    """List your servers: pid, readiness, commands run, and whether it serves this
    installation and environment."""
    from . import server

    server_status(server.status())


@command(server_app, "run", "dfmt server run --idle 0")
def server_run_command(idle: float = IDLE) -> None:
    """Be the server in the foreground (what `start` runs in the background; for a service
    manager, or to watch its log)."""
    from . import server

    server.serve(idle)


def _servers_table(servers: list[Any]) -> Table:
    table = Table(box=None, pad_edge=False)
    for name in ("pid", "this installation", "ready in", "commands", "running", "stops after",
                 "socket"):
        table.add_column(name)
    for s in servers:
        table.add_row(str(s.pid), "yes" if s.current else "no", f"{s.ready_seconds:.2f}s",
                      str(s.commands), str(s.running),
                      "never" if not s.idle_minutes else f"{s.idle_minutes:g} min idle",
                      s.socket)
    return table


def server_started(server: Any, started: bool) -> None:
    if not display.show({"status": "started" if started else "running", **server.to_dict()}):
        return
    what = "started" if started else "already running"
    display.emit(escape(f"dfmt server {server.pid} {what}, ready in {server.ready_seconds:.2f} s: "
                 f"dfmt commands from this installation and environment run in it "
                 f"(DFMT_SERVER=off runs one without it); `dfmt server stop` stops it"))


def server_stopped(servers: list[Any]) -> None:
    if not display.show({"status": "stopped", "servers": [s.to_dict() for s in servers]}):
        return
    display.emit(escape(f"stopped {', '.join(f'dfmt server {s.pid}' for s in servers)}"
                 if servers else "no server of this installation was running"))


def server_status(servers: list[Any]) -> None:
    if not display.show({"servers": [s.to_dict() for s in servers]}):
        return
    display.emit(_servers_table(servers) if servers else "no dfmt server is running")
