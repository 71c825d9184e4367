"""Locations of the LCM tools shipped by the `lcm` wheel, and the stack's LCM URLs.

Run as `python -m core.lcm_tools jar-path` to print the path of `lcm.jar` (used by the Makefile
to compile the lcm-spy type jar).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import lcm

#: The Mini Cheetah's multicast group and port; ttl=0 keeps traffic on this host.
DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"


def lcm_url(port: int = 7667, ttl: int = 0) -> str:
    """The stack's LCM URL on `port` (tests use a private port so parallel runs stay apart)."""
    return f"udpm://239.255.76.67:{port}?ttl={ttl}"


def lcm_jar_path() -> Path:
    """`lcm.jar` inside the installed `lcm` wheel."""
    return Path(lcm.__file__).resolve().parents[1] / "share" / "java" / "lcm.jar"


def lcm_tool(name: str) -> str:
    """Absolute path of an LCM command-line tool (`lcm-logger`, ...) next to this interpreter."""
    return os.path.join(os.path.dirname(sys.executable), name)


if __name__ == "__main__":
    if sys.argv[1:] != ["jar-path"]:
        print("usage: python -m core.lcm_tools jar-path", file=sys.stderr)
        raise SystemExit(2)
    print(lcm_jar_path())
