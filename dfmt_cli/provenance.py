"""Where a result came from: the dfmt version, the command line, the Python and numpy versions,
the host's CPU and the date, recorded in every result file (trajectory.json, bench summaries,
Planner Arena databases) so a file found later says how it was made."""

from __future__ import annotations

import datetime
import platform
import shlex
import sys
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from .version import __version__


@lru_cache(maxsize=1)
def cpu_model() -> str:
    """The CPU's model name (from /proc/cpuinfo on Linux), else what `platform` knows."""
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="utf-8", errors="replace")
        for line in text.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Hardware", "cpu model") and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def command_line() -> str:
    """The command line of this process, as a shell would read it (program name only)."""
    argv = sys.argv or [""]
    return shlex.join([Path(argv[0]).name or "python", *argv[1:]])


_served_by: int | None = None


def served_by(pid: int) -> None:
    """Record that this process is a fork of the dfmt server `pid` (server.py)."""
    global _served_by
    _served_by = pid


def server() -> int | None:
    """The dfmt server this process is a fork of, or None."""
    return _served_by


def provenance() -> dict[str, Any]:
    """The record written as `created` into result files."""
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "dfmt_version": __version__,
        "command": command_line(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "server": _served_by,  # the dfmt server that ran the command, or None
    }
