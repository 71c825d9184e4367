"""The command line every driver process shares: a device given on the command line or read
from the hardware file (`--hardware FILE`, what the launcher passes), the LCM URL, and a
start-up that turns a missing or foreign device into one line naming it."""

from __future__ import annotations

import argparse
import dataclasses
from typing import TypeVar

from domain.config import from_dict
from drivers.camera import CameraNode
from drivers.config import Hardware
from drivers.serial_driver import SerialDriver, start_or_fail
from runtime.cli import UserError, parser
from runtime.lcm_tools import DEFAULT_LCM_URL
from runtime.process import ProcessRuntime

T = TypeVar("T")


def driver_parser(prog: str, description: str) -> argparse.ArgumentParser:
    ap = parser(prog, description)
    ap.add_argument("--hardware", help="hardware YAML (its section for this driver)")
    ap.add_argument("--lcm-url", default=DEFAULT_LCM_URL, help="LCM URL [%(default)s]")
    ap.add_argument("--duration", type=float, default=None, help="stop after this many s")
    ap.add_argument(
        "--startup-timeout", type=float, default=10.0, help="device must answer within [s]"
    )
    return ap


def driver_config(args: argparse.Namespace, section: str, cls: type[T], **overrides) -> T:
    """The driver's configuration: the hardware file's section (if given) with the command
    line's non-empty options on top, validated like the file."""
    given = {k: v for k, v in overrides.items() if v is not None}
    if args.hardware:
        cfg = Hardware.load(args.hardware).section(section)
        return dataclasses.replace(cfg, **given) if given else cfg
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if required and f.name not in given:
            raise UserError(f"give --{f.name.replace('_', '-')} (or --hardware FILE)")
    return from_dict(cls, given, "command line")


def run_driver(node: SerialDriver | CameraNode, args: argparse.Namespace) -> int:
    """Run `node` on LCM; a serial driver's device must be ready first."""
    runtime = ProcessRuntime(node, lcm_url=args.lcm_url)
    if isinstance(node, SerialDriver):
        try:
            start_or_fail(node, args.startup_timeout)
        except Exception:
            node.on_stop()
            raise
    print(f"{node.label()}: ready", flush=True)
    runtime.run(args.duration)
    return 0
