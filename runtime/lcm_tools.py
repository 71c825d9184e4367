"""Locations of the LCM tools shipped by the `lcm` wheel, and the stack's LCM URLs.

Run as `python -m runtime.lcm_tools jar-path` to print the path of `lcm.jar` (used by the Makefile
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


#: Socket receive buffer asked of LCM [bytes]. The kernel's default (~200 KB) overflows on a
#: burst of 150 KB depth frames next to 500 Hz state estimates, silently dropping datagrams;
#: Linux caps the request at net.core.rmem_max.
RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024


def with_receive_buffer(url: str) -> str:
    """`url` with LCM's `recv_buf_size` option, unless the user already chose one."""
    if "recv_buf_size" in url or not url.startswith("udpm://"):
        return url
    return f"{url}{'&' if '?' in url else '?'}recv_buf_size={RECEIVE_BUFFER_BYTES}"


def lcm_jar_path() -> Path:
    """`lcm.jar` inside the installed `lcm` wheel."""
    return Path(lcm.__file__).resolve().parents[1] / "share" / "java" / "lcm.jar"


def lcm_tool(name: str) -> str:
    """Absolute path of an LCM tool's own executable (`lcm-logger`, ...). Not the `.venv/bin`
    entry point: that is a Python wrapper running the tool as a child, and a signal sent to it
    (the launcher's SIGTERM) never reaches the tool, which then outlives the run."""
    return os.path.realpath(os.path.join(lcm.LCM_BIN_DIR, name))


if __name__ == "__main__":
    if sys.argv[1:] != ["jar-path"]:
        print("usage: python -m runtime.lcm_tools jar-path", file=sys.stderr)
        raise SystemExit(2)
    print(lcm_jar_path())
