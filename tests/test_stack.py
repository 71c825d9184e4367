"""The stack table (domain.stack) is the one list of processes: every reader agrees with it,
and every class it names exists."""

from __future__ import annotations

import importlib

from apps.processes import PROCESSES
from domain.scenario import PROCESS_SECTIONS
from domain.stack import LAUNCHER, NODE, SIM, SIMULATED_NODES, STACK, names
from drivers.config import DRIVER_NAMES
from runtime.services import SERVICES, status_channel


def test_every_named_class_exists():
    for p in STACK:
        for ref in (p.node_class, p.config_class):
            if ref:
                module, _, attr = ref.partition(":")
                assert hasattr(importlib.import_module(module), attr), ref
        assert importlib.util.find_spec(p.entry) is not None, p.entry
        assert bool(p.node_class) == (p.kind in (SIM, NODE)), p.name


def test_the_readers_agree_with_the_table():
    assert all(status_channel(name) in SERVICES for name in names())
    assert PROCESS_SECTIONS == SIMULATED_NODES == names(SIM, NODE)
    assert set(DRIVER_NAMES) == set(names()) - set(SIMULATED_NODES) - set(names(LAUNCHER))
    launched = [spec.name for spec in PROCESSES if spec.name != "logger"]
    assert sorted(launched) == sorted(set(names()) - set(names(LAUNCHER)))
    assert launched.index("sim") < launched.index("perception")  # the source before its readers
