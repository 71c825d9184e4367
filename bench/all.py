"""`make bench`: run every benchmark module under bench/ in turn."""

from __future__ import annotations

import pkgutil
import runpy
import sys
from pathlib import Path

SKIP = {"all", "common"}


def main() -> int:
    here = Path(__file__).parent
    names = sorted(m.name for m in pkgutil.iter_modules([str(here)]) if m.name not in SKIP)
    failed = []
    for name in names:
        print(f"\n=== bench.{name} ===", flush=True)
        try:
            runpy.run_module(f"bench.{name}", run_name="__main__")
        except SystemExit as exc:
            if exc.code not in (0, None):
                failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
