"""pytest fixtures; the shared helpers themselves live in tests/helpers.py."""

from __future__ import annotations

import os

import pytest

from dfmt_cli import System

from .helpers import SYSTEMS

# every `dfmt` the tests start runs in its own process, whatever server the user has running
# (tests/cli/test_server.py starts its own)
os.environ["DFMT_SERVER"] = "off"


@pytest.fixture(params=sorted(SYSTEMS))
def any_system(request) -> System:
    return SYSTEMS[request.param]()
