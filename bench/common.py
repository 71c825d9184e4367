"""What every benchmark shares: the machine description, timing statistics, the printed table
and the JSON file under bench/out/ (architecture §6)."""

from __future__ import annotations

import json
import os
import platform
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from evaluation.mission_metrics import summary_stats

OUT_DIR = Path(__file__).resolve().parent / "out"


def machine() -> dict:
    """The machine the figures were measured on (they mean nothing without it)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "load_avg_1min": os.getloadavg()[0],
    }


def stats_ms(samples_s: Sequence[float]) -> dict:
    """p50 / p95 / p99 / max / mean of durations given in seconds, reported in ms."""
    stats = summary_stats(np.asarray(samples_s, dtype=float) * 1e3)
    return {k if k == "n" else f"{k}_ms": v for k, v in stats.items()}


def time_calls(fn: Callable[[], object], repeats: int, warmup: int = 3) -> list[float]:
    """Wall time of each of `repeats` calls of `fn` [s], after `warmup` untimed calls."""
    for _ in range(warmup):
        fn()
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def print_table(title: str, rows: list[dict], columns: Sequence[str]) -> None:
    def fmt(v: object) -> str:
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1e4 else f"{v:.0f}"
        return str(v)

    cells = [[fmt(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    m = machine()
    print(f"\n{title}  ({m['cores']} cores, {m['cpu']}, load {m['load_avg_1min']:.2f})")
    print("  ".join(c.ljust(w) for c, w in zip(columns, widths, strict=True)))
    print("  ".join("-" * w for w in widths))
    for row in cells:
        print("  ".join(v.ljust(w) for v, w in zip(row, widths, strict=True)))


def write_json(name: str, results: dict) -> Path:
    """bench/out/NAME.json with every printed figure and the machine."""
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    path = OUT_DIR / f"{name}.json"
    path.write_text(json.dumps({"benchmark": name, "machine": machine(), **results}, indent=2))
    print(f"wrote {path}")
    return path
