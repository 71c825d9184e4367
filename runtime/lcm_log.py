"""The one reader of LCM event logs, with one error policy for every tool that reads a log
(metrics, plots, identification, the viewers, the MCAP export, offline mapping):

- a path that cannot be opened, is not an event log, or holds no event at all is the user's
  mistake: `LogError` (an `InputError`, one line at the entry point);
- a truncated or corrupt tail ends the stream quietly (a run killed mid-write is still read);
- an event that does not decode with the service table's type is skipped and counted;
  a channel the table does not know is skipped.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

import lcm

from domain.errors import InputError
from runtime.services import SERVICES


class LogError(InputError):
    """A file that is not a readable LCM event log."""


def iter_events(path: str | Path) -> Iterator[lcm.Event]:
    """The raw events of the log at `path`, in order, streamed."""
    path = Path(path)
    try:
        events = lcm.EventLog(str(path), "r")
    except OSError as exc:
        raise LogError(f"{path}: cannot open as an LCM log: {exc}") from None
    read = 0
    try:
        for event in events:
            read += 1
            yield event
    except (OSError, ValueError) as exc:
        if read == 0:
            raise LogError(f"{path}: not an LCM event log ({exc})") from None
    finally:
        events.close()
    if read == 0:
        raise LogError(f"{path}: no LCM events (empty, or not an LCM event log)")


def iter_messages(
    path: str | Path,
    channels: Iterable[str] | None = None,
    *,
    on_undecodable: Callable[[lcm.Event], None] | None = None,
) -> Iterator[tuple[lcm.Event, Any]]:
    """(event, decoded message) of every event on `channels` (default: every channel of the
    service table); `on_undecodable` hears each event that failed to decode."""
    wanted = set(SERVICES if channels is None else channels)
    for event in iter_events(path):
        if event.channel not in wanted or event.channel not in SERVICES:
            continue
        try:
            msg = SERVICES[event.channel].msg_type.decode(event.data)
        except Exception:  # a corrupt event or another type on the channel: count, keep reading
            if on_undecodable is not None:
                on_undecodable(event)
            continue
        yield event, msg
