"""Rolling statistics of the control loop's own timing: the tick period measured on the node's
clock, its jitter, and the latency from a plan's arrival to the first command that uses it
(issue 6: published in the status so the launcher and lcm-spy show them)."""

from __future__ import annotations

import numpy as np


class RollingWindow:
    """The last `size` samples [s] in a preallocated ring buffer (the tick loop never allocates)."""

    def __init__(self, size: int) -> None:
        self._buf = np.zeros(max(size, 1))
        self._next = 0
        self.count = 0  # samples ever added
        self.max_s = 0.0  # largest sample ever [s]

    def add(self, value_s: float) -> None:
        self._buf[self._next] = value_s
        self._next = (self._next + 1) % self._buf.size
        self.count += 1
        self.max_s = max(self.max_s, value_s)

    def values(self) -> np.ndarray:
        return self._buf[: min(self.count, self._buf.size)]

    def summary_ms(self, nominal_s: float | None = None) -> dict:
        """n, p50 / p99 / max over the window and the max ever [ms]; with `nominal_s`, also the
        jitter |sample - nominal| at p50 / p99 / max and the count of samples over 1.5 nominal
        (late: the runtime skipped a tick). Nearest-rank percentiles by partial sort
        (about 0.1 ms for 6000 samples: the heartbeat must not delay the next tick)."""
        v = self.values()
        if v.size == 0:
            return {"n": 0}
        out = {"n": int(v.size), **_percentiles_ms(v)}
        out["max_ever_ms"] = round(self.max_s * 1e3, 3)
        if nominal_s is not None:
            jitter = _percentiles_ms(np.abs(v - nominal_s))
            out.update({f"jitter_{k}": x for k, x in jitter.items()})
            out["late"] = int(np.count_nonzero(v > 1.5 * nominal_s))
        return out


def _percentiles_ms(v: np.ndarray) -> dict:
    ranks = [min(int(p * v.size), v.size - 1) for p in (0.50, 0.99)]
    p50, p99 = (float(x) for x in np.partition(v, ranks)[ranks])
    return {
        "p50_ms": round(p50 * 1e3, 3),
        "p99_ms": round(p99 * 1e3, 3),
        "max_ms": round(float(v.max()) * 1e3, 3),
    }
