"""Shared fixtures: paths and a private LCM port per test session (never the stack's 7667)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from runtime.lcm_tools import lcm_url

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data" / "real"
SCENARIOS = ROOT / "scenarios"


def private_lcm_url(offset: int = 0) -> str:
    """ttl=0 on a port derived from the pid, so parallel test runs do not hear each other;
    `offset` gives a test a second, separate bus (e.g. for replaying a recorded one)."""
    return lcm_url(port=20000 + (os.getpid() * 4 + offset) % 40000, ttl=0)


def pytest_sessionstart(session: pytest.Session) -> None:
    """In CI the real recorded data must be there: its tests may not quietly skip."""
    if os.environ.get("CI") and not SHARED_DATA.is_dir():
        pytest.exit(f"CI: the real data folder {SHARED_DATA} is missing", returncode=3)


@pytest.fixture(scope="session")
def test_lcm_url() -> str:
    return private_lcm_url()
