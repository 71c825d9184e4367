"""Command-line conventions shared by every entry point: a user's mistake prints one line and
exits with status 2 (never a traceback); Ctrl-C exits with 130."""

from __future__ import annotations

import argparse
import sys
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
