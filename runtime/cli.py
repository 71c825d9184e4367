"""Command-line conventions shared by every entry point: a user's mistake prints one line and
exits with status 2 (never a traceback); Ctrl-C exits with 130."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence

from domain.errors import InputError

USER_ERROR_EXIT = 2  # the exit status of a user's mistake (argparse's too)


class UserError(InputError):
    """A mistake in what the user gave an entry point (an argument): reported as one line."""


def run_main(main: Callable[[Sequence[str] | None], int | None]) -> None:
    """Run `main(argv)` and turn bad input (any library's `InputError`) into a one-line message
    and exit code 2."""
    try:
        code = main(None)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = USER_ERROR_EXIT
    except KeyboardInterrupt:
        code = 130
    sys.exit(code or 0)


def parser(prog: str, description: str) -> argparse.ArgumentParser:
    """An ArgumentParser that prints usage and exits 2 on a bad command line (argparse's way)."""
    return argparse.ArgumentParser(prog=prog, description=description)


class ProgressLine:
    """Progress of long work as one line on stderr, redrawn at most ~4 times a second: done /
    total, rate and the time left, so a user knows how long to wait."""

    def __init__(self, label: str, unit: str = "items", stream=sys.stderr) -> None:
        self.label, self.unit, self.stream = label, unit, stream
        self.start = time.perf_counter()
        self.last = 0.0

    def __call__(self, done: int, total: int, note: str = "") -> None:
        now = time.perf_counter()
        if now - self.last < 0.25 and done < total:
            return
        self.last = now
        rate = done / max(now - self.start, 1e-9)
        speed = f"{rate:.0f} {self.unit}/s" if rate >= 1 else f"{60 * rate:.1f} {self.unit}/min"
        left = f"~{(total - done) / rate / 60:.1f} min left" if done else "starting"
        self.stream.write(
            f"\r{self.label}: {done}/{total} {self.unit} ({100 * done / total:5.1f} %), "
            f"{speed}, {left}{', ' + note if note else ''}\033[K"
        )
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()
