"""Shared fixtures: paths and a private LCM port per test session (never the stack's 7667)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from core.lcm_tools import lcm_url

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data" / "real"
SCENARIOS = ROOT / "scenarios"


@pytest.fixture(scope="session")
def test_lcm_url() -> str:
    """ttl=0 on a port derived from the pid, so parallel test runs do not hear each other."""
    return lcm_url(port=20000 + os.getpid() % 20000, ttl=0)
