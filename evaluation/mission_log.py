"""Reading an LCM event log of a run into per-channel time series (for metrics, plots, replay
checks), with the one log reader and its error policy (`runtime.lcm_log`); an undecodable
event is counted, never fatal."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from runtime.lcm_log import iter_messages


@dataclass
class MissionLog:
    path: Path
    messages: dict[str, list[Any]] = field(default_factory=dict)
    log_utimes: dict[str, list[int]] = field(default_factory=dict)
    undecodable: int = 0

    @classmethod
    def load(cls, path: str | Path, channels: Iterable[str] | None = None) -> MissionLog:
        log = cls(Path(path))

        def undecodable(_: object) -> None:
            log.undecodable += 1

        for event, msg in iter_messages(path, channels, on_undecodable=undecodable):
            log.messages.setdefault(event.channel, []).append(msg)
            log.log_utimes.setdefault(event.channel, []).append(event.timestamp)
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
