"""`apps.view` turns a user's mistake into one line and exit status 2, with or without the
viewer extra installed."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.conftest import ROOT


@pytest.mark.parametrize("argv", [[], ["--live", "runs/x"], ["no/such/run"]])
def test_mistakes_are_one_line(argv):
    done = subprocess.run([sys.executable, "-m", "apps.view", *argv], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and done.stderr.startswith("error:")
