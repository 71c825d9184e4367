"""`python -m apps.replay [--update]`: the golden replay tests (`make replay`, `make
replay-update`). Records a short lockstep mission, replays perception, planning and control
against it one by one, and compares their outputs with the references in tests/replay/;
`--update` rewrites the references and prints what changed. Exit status 1 on a difference."""

from __future__ import annotations

import time
from collections.abc import Sequence

from evaluation.replay import CASE, PROCESSES, REFERENCE_DIR, check, run_case, update
from runtime.cli import parser, run_main


def main(argv: Sequence[str] | None) -> int:
    ap = parser("apps.replay", __doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite the references")
    ap.add_argument("--process", action="append", choices=PROCESSES, help="only these")
    args = ap.parse_args(argv)
    processes = args.process or PROCESSES
    wall0 = time.perf_counter()
    print(f"replay: {CASE.scenario.name} seed {CASE.seed}, first {CASE.duration_s:g} s", flush=True)
    _, runs = run_case(CASE, processes)
    diffs = update(runs) if args.update else check(runs)
    for diff in diffs:
        for line in diff.summary():
            print(line)
    changed = [d.process for d in diffs if not d.ok]
    wall = time.perf_counter() - wall0
    if args.update:
        print(f"references written to {REFERENCE_DIR} ({wall:.1f} s)")
        return 0
    if changed:
        print(f"replay: behaviour changed in {', '.join(changed)}; if meant, `make replay-update`")
        return 1
    print(f"replay: every output matches its reference ({wall:.1f} s)")
    return 0


if __name__ == "__main__":
    run_main(main)
