"""`uavrelay bench NAME [--json]`: run a benchmark and print its report."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from uavrelay.tools.bench import agreement, mpc, planner, propagation, service, topology
from uavrelay.tools.bench import run as run_bench
from uavrelay.tools.bench.common import format_table, report, write_whole

BENCHES = {
    "agreement": agreement.run,
    "propagation": propagation.run,
    "mpc": mpc.run,
    "topology": topology.run,
    "run": run_bench.run,
    "service": service.run,
    "planner": planner.run,
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The bench command's flags."""
    p.add_argument("name", choices=sorted(BENCHES))
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--runs", type=int, default=5, help="timed repeats per case")
    p.add_argument("--quick", action="store_true", help="tiny sizes: checks the plumbing, not the speed")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON report to this file (whole)")
    p.add_argument(
        "--first-seed", type=int, default=1, help="service: the first of the --runs seeds (held-out seeds)"
    )


def main(args: argparse.Namespace) -> int:
    """Run the benchmark; JSON on stdout with --json, else a table."""
    extra = {"first_seed": args.first_seed} if args.name == "service" else {}
    results = BENCHES[args.name](runs=args.runs, quick=args.quick, **extra)
    rep = report(args.name, results, quick=bool(args.quick))
    if args.out is not None:
        write_whole(args.out, json.dumps(rep, indent=1) + "\n")
    print(json.dumps(rep, indent=1) if args.json else format_table(rep))
    sys.stdout.flush()
    return 0
