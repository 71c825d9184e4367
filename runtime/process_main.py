"""The shared `main()` of every stack process: parse the common arguments, load the scenario,
build the node and run it on real LCM. Each `apps/<process>.py` is three lines around this."""

from __future__ import annotations

from collections.abc import Callable, Sequence

from domain.scenario import Scenario
from runtime.cli import parser, run_main
from runtime.lcm_tools import DEFAULT_LCM_URL
from runtime.node import Node
from runtime.process import ProcessRuntime

NodeFactory = Callable[..., Node]  # factory(scenario, *, seed) -> Node


def serve(prog: str, description: str, factory: NodeFactory) -> None:
    """Entry point of a process: `python -m apps.<prog> --scenario S [--seed N] [--lcm-url U]`."""

    def main(argv: Sequence[str] | None) -> int:
        ap = parser(prog, description)
        ap.add_argument("--scenario", required=True, help="scenario YAML (or its folder)")
        ap.add_argument("--seed", type=int, default=None, help="random seed (default: scenario's)")
        ap.add_argument("--lcm-url", default=DEFAULT_LCM_URL, help="LCM URL [%(default)s]")
        ap.add_argument("--duration", type=float, default=None, help="stop after this many s")
        ap.add_argument(
            "--replay-clock",
            action="store_true",
            help="follow the clock of the messages heard (when fed by lcm-logplayer)",
        )
        args = ap.parse_args(argv)
        scenario = Scenario.load(args.scenario)
        seed = scenario.seed if args.seed is None else args.seed
        node = factory(scenario, seed=seed)
        runtime = ProcessRuntime(node, lcm_url=args.lcm_url, follow_log_clock=args.replay_clock)
        runtime.run(args.duration)
        return 0

    run_main(main)
