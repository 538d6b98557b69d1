"""The command line turns numpy's huge-page advice off for its process and the workers it
starts (pages.py), and leaves it alone when the user set NUMPY_MADVISE_HUGEPAGE."""

from __future__ import annotations

import pytest

from .helpers import fresh_interpreter

# runs the command line's entry point in a fresh interpreter and reports numpy's setting before
# and after it, and the variable a worker process would inherit
_PROBE = """
import os, sys
import numpy as np
try:
    from numpy._core.multiarray import _get_madvise_hugepage
except ImportError:
    from numpy.core.multiarray import _get_madvise_hugepage
before = _get_madvise_hugepage()
from dfmt_cli import cli, cli_support
cli_support.run_and_exit = lambda app: None  # the process set-up only, no command
cli.main()
print(before, _get_madvise_hugepage(), os.environ.get("NUMPY_MADVISE_HUGEPAGE"))
"""


def probe(**env: str) -> list[str]:
    return fresh_interpreter(_PROBE, "NUMPY_MADVISE_HUGEPAGE", **env)[-3:]


def test_the_command_line_turns_the_advice_off_for_itself_and_its_workers():
    before, after, inherited = probe()
    if before != "True":
        pytest.skip("numpy gives no huge-page advice on this system")
    assert (after, inherited) == ("False", "0")


def test_a_users_own_setting_is_kept():
    assert probe(NUMPY_MADVISE_HUGEPAGE="1") == ["True", "True", "1"]
