"""Reading an LCM event log of a run into per-channel time series (for metrics, plots, replay
checks). Messages are decoded with the service table's types; an undecodable event is counted,
never fatal."""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lcm
import numpy as np

from runtime.cli import UserError
from runtime.services import SERVICES


@dataclass
class MissionLog:
    path: Path
    messages: dict[str, list[Any]] = field(default_factory=dict)
    log_utimes: dict[str, list[int]] = field(default_factory=dict)
    undecodable: int = 0

    @classmethod
    def load(cls, path: str | Path, channels: Iterable[str] | None = None) -> MissionLog:
        path = Path(path)
        wanted = set(channels) if channels is not None else None
        try:
            events = lcm.EventLog(str(path), "r")
        except OSError as exc:
            raise UserError(f"{path}: cannot open as an LCM log: {exc}") from None
        log = cls(path)
        try:
            for ev in events:
                if (wanted is not None and ev.channel not in wanted) or ev.channel not in SERVICES:
                    continue
                try:
                    msg = SERVICES[ev.channel].msg_type.decode(ev.data)
                except Exception:  # a corrupt event: count it, keep reading
                    log.undecodable += 1
                    continue
                log.messages.setdefault(ev.channel, []).append(msg)
                log.log_utimes.setdefault(ev.channel, []).append(ev.timestamp)
        except (OSError, ValueError) as exc:
            if not log.messages:
                raise UserError(f"{path}: not an LCM event log ({exc})") from None
        finally:
            events.close()
        return log

    def has(self, channel: str) -> bool:
        return bool(self.messages.get(channel))

    def series(self, channel: str, *fields: str) -> dict[str, np.ndarray]:
        """Arrays of `utime` [s] and the named scalar fields of every message on `channel`."""
        msgs = self.messages.get(channel, [])
        out = {"t": np.array([m.utime for m in msgs], dtype=float) * 1e-6}
        for f in fields:
            out[f] = np.array([getattr(m, f) for m in msgs], dtype=float)
        return out

    def last(self, channel: str) -> Any | None:
        msgs = self.messages.get(channel)
        return msgs[-1] if msgs else None


def iter_events(path: str | Path) -> Iterator[lcm.Event]:
    """The events of an LCM log in order, streamed; a file that is not a log (or has no
    events) is the user's mistake, a truncated tail ends the stream quietly."""
    path = Path(path)
    try:
        events = lcm.EventLog(str(path), "r")
    except OSError as exc:
        raise UserError(f"{path}: cannot open as an LCM log: {exc}") from None
    read = 0
    try:
        for event in events:
            read += 1
            yield event
    except (OSError, ValueError) as exc:
        if read == 0:
            raise UserError(f"{path}: not an LCM event log ({exc})") from None
    finally:
        events.close()
    if read == 0:
        raise UserError(f"{path}: no LCM events (empty, or not an LCM event log)")
