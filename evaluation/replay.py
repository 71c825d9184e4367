"""Golden replay tests, after openpilot's process_replay (docs/architecture.md, "Replay tests").

A short lockstep mission of the whole stack is recorded: every message with the instant and the
task (node, task index) during which it was delivered, and each node's task schedule. Each
process under test (perception, planning, control; the sim is the source) is then run alone in
the lockstep runtime, its peers replaced by stand-ins that have the peers' schedules and publish
exactly what the peers published, when they published it. The process therefore sees the same
messages, in the same order, interleaved with its own tasks as in the full run, and its outputs
are compared message by message with committed reference outputs under per-field tolerances;
fields measured with the wall clock are ignored.

The lockstep runtime is bit-deterministic, so the recorded input needs no storage: it is made
again at every check (seconds), and only a compact text form of the compared outputs is kept
(`tests/replay/<process>/<channel>.tsv`, one message per line), plus a digest of each process's
inputs so that a failure says whether the process changed or what it was fed did.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from domain.errors import InputError
from domain.scenario import Scenario
from domain.stack import NODE, SIMULATED_NODES, names
from runtime.lockstep import LockstepRuntime
from runtime.node import Node, PeriodicTask
from runtime.services import SERVICES, service

REPO = Path(__file__).resolve().parent.parent
REFERENCE_DIR = REPO / "tests" / "replay"
INPUTS_FILE = "inputs.json"

#: The processes whose outputs are pinned; the sim is the source of every input.
PROCESSES = names(NODE)

START = (-1, -1)  # the "task" of messages published in on_start and delivered before any task
FLOAT_DIGITS = 7  # significant digits kept of a float (LCM floats are 32-bit: ~7.2 digits)


class ReplayError(InputError):
    """The replay cannot run or its references cannot be read (one line at the entry point)."""


@dataclass(frozen=True)
class ReplayCase:
    """The mission whose first `duration_s` simulated seconds feed every process."""

    scenario: Path
    seed: int
    duration_s: float


CASE = ReplayCase(REPO / "scenarios" / "paper_doorway", seed=0, duration_s=8.0)


# --- comparison rules ------------------------------------------------------------------
@dataclass(frozen=True)
class FieldRule:
    """How one field is compared: |new - ref| <= abs_tol + rel_tol * |ref| for floats (each
    element of an array), equality for everything else; `ignore` skips it; `digest` keeps only
    a hash of a large field (a map's cells), compared for equality."""

    abs_tol: float = 1e-6
    rel_tol: float = 1e-5
    ignore: bool = False
    digest: bool = False


DEFAULT_RULE = FieldRule()
IGNORE = FieldRule(ignore=True)

#: Per channel pattern, the fields not compared with the default rule. Everything else is
#: compared: the default tolerance is far below a centimetre or a milliradian, and only
#: absorbs float rounding across machines and library builds.
RULES: dict[str, dict[str, FieldRule]] = {
    "local_plan": {"solve_time_ms": IGNORE, "cost": FieldRule(abs_tol=1e-6, rel_tol=1e-4)},
    "global_path": {"plan_time_ms": IGNORE},
    "map": {"cells": FieldRule(digest=True)},
    # The heartbeat's JSON detail holds wall-clock solve and loop timings.
    "status_*": {"detail": IGNORE},
}


def rule(channel: str, name: str) -> FieldRule:
    for pattern, rules in RULES.items():
        if fnmatch.fnmatchcase(channel, pattern) and name in rules:
            return rules[name]
    return DEFAULT_RULE


# --- recording -------------------------------------------------------------------------
Task = tuple[int, int]  # (node index, task index) of the task a message was delivered in


@dataclass
class Recording:
    """A lockstep run: node names in stepping order, each node's task schedule (period,
    phase) and every delivered message as (utime, task, channel, bytes)."""

    names: list[str]
    schedules: list[list[tuple[int, int]]]
    messages: list[tuple[int, Task, str, bytes]]
    end_utime: int


def _around(
    task: PeriodicTask, before: Callable[[], None] | None, after: Callable[[], None] | None
) -> None:
    """Make `task` call `before` and `after` around its own work."""
    fn = task.fn

    def run() -> None:
        if before is not None:
            before()
        fn()
        if after is not None:
            after()

    task.fn = run


def record(nodes: list[Node], duration_s: float) -> Recording:
    """Run `nodes` in lockstep for `duration_s` and keep every message with its task."""
    current: list[Task] = [START]
    for i, node in enumerate(nodes):
        for j, task in enumerate(node.tasks):
            _around(task, partial(current.__setitem__, 0, (i, j)), None)
    rt = LockstepRuntime(nodes)
    messages: list[tuple[int, Task, str, bytes]] = []
    for channel in SERVICES:
        rt.listen(channel, lambda ch, data: messages.append((rt.now_utime(), current[0], ch, data)))
    end = round(duration_s * 1e6)
    rt.run_until(end)
    schedules = [[(t.period_utime, t.phase_utime) for t in node.tasks] for node in nodes]
    return Recording([n.name for n in nodes], schedules, messages, end)


def record_case(case: ReplayCase = CASE) -> Recording:
    """The recording of `case`: the whole stack and the mission monitor, as apps.run_lockstep."""
    from domain.stack import build_nodes
    from evaluation.mission import MissionNode

    scenario = Scenario.load(case.scenario)
    mission = MissionNode(scenario, peers=SIMULATED_NODES)
    return record([*build_nodes(scenario, case.seed), mission], case.duration_s)


# --- replaying one process -------------------------------------------------------------
class StandIn(Node):
    """A recorded peer: the peer's schedule, and at each of its task instants it publishes what
    was delivered during that task in the recording (its own messages and others' replies).
    One of them (`emits_start`) also publishes what every node published in `on_start`."""

    def __init__(
        self,
        name: str,
        index: int,
        schedule: list[tuple[int, int]],
        emit: Callable[[Task], None],
        *,
        emits_start: bool,
    ) -> None:
        super().__init__(name)
        self.tasks = [
            PeriodicTask(f"replay{j}", period, partial(emit, (index, j)), phase)
            for j, (period, phase) in enumerate(schedule)
        ]
        self._emit = emit
        self._emits_start = emits_start

    def on_start(self) -> None:
        # Every on_start runs before the first delivery, so which node emits them is moot.
        if self._emits_start:
            self._emit(START)


def replay(recording: Recording, process: str, node: Node) -> list[tuple[int, str, bytes]]:
    """Run `node` (a fresh build of `process`) against the recording's other nodes; returns
    its outputs as (utime, channel, bytes)."""
    if process not in recording.names:
        raise ReplayError(f"{process} is not in the recording ({', '.join(recording.names)})")
    me = recording.names.index(process)
    feed: dict[tuple[int, Task], list[tuple[str, bytes]]] = {}
    for utime, task, channel, data in recording.messages:
        if service(channel).publisher != process:
            feed.setdefault((utime, task), []).append((channel, data))
    rt: LockstepRuntime | None = None

    def emit(task: Task) -> None:
        assert rt is not None
        for channel, data in feed.pop((rt.now_utime(), task), ()):
            rt.publish_bytes(channel, data)

    first_stand_in = 1 if me == 0 else 0
    nodes: list[Node] = []
    for i, (name, schedule) in enumerate(zip(recording.names, recording.schedules, strict=True)):
        if i == me:
            if [(t.period_utime, t.phase_utime) for t in node.tasks] != schedule:
                raise ReplayError(f"{process}: its task schedule differs from the recording's")
            for j, task in enumerate(node.tasks):
                _around(task, None, partial(emit, (me, j)))
            nodes.append(node)
        else:
            nodes.append(StandIn(name, i, schedule, emit, emits_start=i == first_stand_in))
    rt = LockstepRuntime(nodes, record=True)
    rt.run_until(recording.end_utime)
    if feed:
        raise ReplayError(f"{process}: {len(feed)} recorded instants were never replayed")
    assert rt.recorded is not None
    return [(t, ch, data) for t, ch, data in rt.recorded if service(ch).publisher == process]


def inputs_of(recording: Recording, process: str, node: Node) -> dict[str, dict]:
    """Count and SHA-256 of each channel `process` reads, in the recording, over the compared
    form of the messages (a wall-clock field such as a plan's solve time is left out)."""
    subscribed = {sub.channel for sub in node.subscriptions}
    digests: dict[str, Any] = {}
    for utime, _, channel, data in recording.messages:
        if channel in subscribed and service(channel).publisher != process:
            digests.setdefault(channel, [0, hashlib.sha256()])
            digests[channel][0] += 1
            digests[channel][1].update(json.dumps(_row(utime, channel, data)).encode())
    return {ch: {"count": n, "sha256": h.hexdigest()} for ch, (n, h) in sorted(digests.items())}


# --- the compared form of messages -----------------------------------------------------
Table = dict[str, list[list[Any]]]  # channel -> rows; row[0] is "utime" if the type has it


def _value(channel: str, name: str, value: Any) -> Any:
    if rule(channel, name).digest:
        return hashlib.sha256(repr(list(value)).encode()).hexdigest()[:16]
    if isinstance(value, float):
        return _round(value)
    if isinstance(value, list | tuple):
        return [_value(channel, name, v) for v in value]
    if isinstance(value, bytes):
        return value.hex()
    return value


def _round(value: float) -> float | str:
    if not math.isfinite(value):
        return repr(value)
    return float(f"{value:.{FLOAT_DIGITS}g}")


def columns(channel: str) -> list[str]:
    """The fields of `channel`'s type that are compared, in the type's order."""
    names = service(channel).msg_type.__slots__
    return [n for n in names if not rule(channel, n).ignore]


def tabulate(outputs: Iterable[tuple[int, str, bytes]]) -> Table:
    """Decoded outputs as rows of compared values, per channel (receive time first)."""
    table: Table = {}
    for utime, channel, data in outputs:
        table.setdefault(channel, []).append(_row(utime, channel, data))
    return table


def _row(utime: int, channel: str, data: bytes) -> list[Any]:
    msg = service(channel).msg_type.decode(data)
    return [utime, *(_value(channel, n, getattr(msg, n)) for n in columns(channel))]


def write_table(directory: Path, table: Table, inputs: dict[str, dict]) -> None:
    """One TSV per channel (a header, then one message per line, each cell JSON)."""
    directory.mkdir(parents=True, exist_ok=True)
    for old in directory.glob("*.tsv"):
        old.unlink()
    for channel, rows in table.items():
        lines = ["\t".join(["t_us", *columns(channel)])]
        lines += ["\t".join(json.dumps(v, separators=(",", ":")) for v in row) for row in rows]
        (directory / f"{channel}.tsv").write_text("\n".join(lines) + "\n")
    (directory / INPUTS_FILE).write_text(json.dumps(inputs, indent=1) + "\n")


def read_table(directory: Path) -> tuple[dict[str, list[str]], Table, dict[str, dict]]:
    """The reference: per channel its header and rows, and the digests of the inputs."""
    if not (directory / INPUTS_FILE).exists():
        raise ReplayError(f"{directory}: no reference (run `make replay-update`)")
    headers: dict[str, list[str]] = {}
    table: Table = {}
    for path in sorted(directory.glob("*.tsv")):
        lines = path.read_text().splitlines()
        try:
            headers[path.stem] = lines[0].split("\t")
            table[path.stem] = [[json.loads(c) for c in line.split("\t")] for line in lines[1:]]
        except (IndexError, json.JSONDecodeError) as exc:
            raise ReplayError(f"{path}: not a replay reference: {exc}") from None
    inputs = json.loads((directory / INPUTS_FILE).read_text())
    return headers, table, inputs


# --- comparing -------------------------------------------------------------------------
@dataclass
class FieldDiff:
    """How one field differs: in how many messages, by how much at most, first where."""

    messages: int = 0
    max_delta: float = 0.0
    first_t_us: int | None = None
    example: str = ""


@dataclass
class ChannelDiff:
    ref_count: int
    new_count: int
    fields: dict[str, FieldDiff] = field(default_factory=dict)
    header: str = ""  # a field added or removed


@dataclass
class ProcessDiff:
    process: str
    inputs_changed: list[str]
    channels: dict[str, ChannelDiff]

    @property
    def ok(self) -> bool:
        return not self.channels

    def summary(self) -> list[str]:
        """Readable lines: per channel and field, what changed."""
        inputs = ", ".join(self.inputs_changed)
        if self.ok:
            return [f"{self.process}: unchanged" + (f" (inputs {inputs} did)" if inputs else "")]
        out = [f"{self.process}: CHANGED"]
        if inputs:
            out.append(f"  its inputs changed too: {inputs} (upstream)")
        for channel, cd in self.channels.items():
            count = f"{cd.ref_count} -> {cd.new_count} messages"
            out.append(f"  {channel}: {count}" + (f"; {cd.header}" if cd.header else ""))
            for name, fd in cd.fields.items():
                at = "" if fd.first_t_us is None else f", first at t = {fd.first_t_us / 1e6:.2f} s"
                delta = f", max |delta| {fd.max_delta:.3g}" if fd.max_delta else ""
                out.append(f"    {name}: {fd.messages} messages differ{delta}{at} ({fd.example})")
        return out


def _delta(ref: Any, new: Any, tol: FieldRule) -> float | None:
    """None if `new` matches `ref`; otherwise the size of the difference (inf if not numeric)."""
    if isinstance(ref, list) and isinstance(new, list):
        if len(ref) != len(new):
            return math.inf
        worst = None
        for a, b in zip(ref, new, strict=True):
            d = _delta(a, b, tol)
            if d is not None:
                worst = d if worst is None else max(worst, d)
        return worst
    numeric = isinstance(new, float | int) and not isinstance(new, bool)
    if isinstance(ref, float) and numeric and not tol.digest:
        d = abs(new - ref)
        return None if d <= tol.abs_tol + tol.rel_tol * abs(ref) else d
    return None if ref == new else math.inf


def _short(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def compare_channel(
    channel: str, header: list[str], ref: list[list], new: list[list]
) -> ChannelDiff | None:
    """How `new` rows differ from the `ref` rows (read under `header`); None if they match."""
    cd = ChannelDiff(len(ref), len(new))
    current = ["t_us", *columns(channel)]
    if header != current:
        added = sorted(set(current) - set(header))
        removed = sorted(set(header) - set(current))
        cd.header = f"fields added {added}, removed {removed}"
    for a, b in zip(ref, new, strict=False):
        ra, rb = dict(zip(header, a, strict=True)), dict(zip(current, b, strict=True))
        for name in current:
            if name not in ra:
                continue
            d = _delta(ra[name], rb[name], rule(channel, name))
            if d is None:
                continue
            fd = cd.fields.setdefault(name, FieldDiff())
            fd.messages += 1
            if math.isfinite(d):
                fd.max_delta = max(fd.max_delta, d)
            if fd.first_t_us is None:
                fd.first_t_us = int(b[0])
                fd.example = f"{_short(ra[name])} -> {_short(rb[name])}"
    if cd.fields or cd.header or cd.ref_count != cd.new_count:
        return cd
    return None


def compare(
    process: str, reference: tuple[dict[str, list[str]], Table, dict], new: Table, inputs: dict
) -> ProcessDiff:
    headers, ref_table, ref_inputs = reference
    changed_inputs = sorted(
        ch for ch in set(ref_inputs) | set(inputs) if ref_inputs.get(ch) != inputs.get(ch)
    )
    channels: dict[str, ChannelDiff] = {}
    for channel in sorted(set(ref_table) | set(new)):
        ref_rows, new_rows = ref_table.get(channel, []), new.get(channel, [])
        header = headers.get(channel, ["t_us", *columns(channel)])
        cd = compare_channel(channel, header, ref_rows, new_rows)
        if cd is not None:
            channels[channel] = cd
    return ProcessDiff(process, changed_inputs, channels)


# --- the whole check -------------------------------------------------------------------
@dataclass
class ProcessRun:
    process: str
    table: Table
    inputs: dict[str, dict]
    outputs: list[tuple[int, str, bytes]]


def run_case(
    case: ReplayCase = CASE, processes: Iterable[str] = PROCESSES
) -> tuple[Recording, list[ProcessRun]]:
    """Record `case` and replay each process against it."""
    from domain.stack import build_node

    recording = record_case(case)
    scenario = Scenario.load(case.scenario)
    runs = []
    for process in processes:
        node = build_node(process, scenario, case.seed)
        inputs = inputs_of(recording, process, node)
        outputs = replay(recording, process, node)
        runs.append(ProcessRun(process, tabulate(outputs), inputs, outputs))
    return recording, runs


def check(runs: Iterable[ProcessRun], reference_dir: Path = REFERENCE_DIR) -> list[ProcessDiff]:
    return [
        compare(r.process, read_table(reference_dir / r.process), r.table, r.inputs) for r in runs
    ]


def update(runs: Iterable[ProcessRun], reference_dir: Path = REFERENCE_DIR) -> list[ProcessDiff]:
    """Write new references; returns what changed against the old ones (all new if none)."""
    diffs = []
    for r in runs:
        directory = reference_dir / r.process
        try:
            diffs.append(compare(r.process, read_table(directory), r.table, r.inputs))
        except ReplayError:
            new = {ch: ChannelDiff(0, len(rows)) for ch, rows in r.table.items()}
            diffs.append(ProcessDiff(r.process, [], new))
        write_table(directory, r.table, r.inputs)
    return diffs
