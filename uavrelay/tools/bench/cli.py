"""`uavrelay bench NAME [--json]`: run a benchmark and print its report."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from uavrelay.tools.bench import (
    acl,
    agreement,
    mpc,
    planner,
    planner_corpus,
    propagation,
    scale,
    service,
    service_corpus,
    topology,
)
from uavrelay.tools.bench import run as run_bench
from uavrelay.tools.bench.common import format_table, report, write_whole

CORPUS_BENCHES: dict[str, Callable[..., list[dict[str, Any]]]] = {
    "planner": planner_corpus.run,
    "service": service_corpus.run,
}
BENCHES = {
    "acl": acl.run,
    "agreement": agreement.run,
    "propagation": propagation.run,
    "mpc": mpc.run,
    "topology": topology.run,
    "run": run_bench.run,
    "service": service.run,
    "planner": planner.run,
    "scale": scale.run,
}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The bench command's flags."""
    p.add_argument("name", choices=sorted(BENCHES))
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--runs", type=int, default=5, help="timed repeats per case")
    p.add_argument("--quick", action="store_true", help="tiny sizes: checks the plumbing, not the speed")
    p.add_argument("--out", type=Path, default=None, help="also write the JSON report to this file (whole)")
    p.add_argument("--corpus", action="store_true", help="planner, service: over scenarios/corpus (roadmap)")
    p.add_argument(
        "--heldout", action="store_true", help="planner, service: as --corpus over scenarios/heldout"
    )
    p.add_argument("--scenario", action="append", default=None, help="with --corpus: only this one (repeat)")
    p.add_argument("--no-acl", action="store_true", help="run: the processes without access control")
    p.add_argument(
        "--long", action="store_true", help="scale: the 32-UAV scenario for 300 s (lockstep, realtime)"
    )
    p.add_argument(
        "--first-seed", type=int, default=1, help="service: the first of the --runs seeds (held-out seeds)"
    )
    p.add_argument(
        "--jobs", type=int, default=1, help="service --corpus: runs at once, each in its own process"
    )


def main(args: argparse.Namespace) -> int:
    """Run the benchmark; JSON on stdout with --json, else a table."""
    extra: dict[str, Any] = {"first_seed": args.first_seed} if args.name == "service" else {}
    if args.name == "run":
        extra["acl"] = not args.no_acl
    if args.name == "scale":
        extra["long"] = args.long
    fn = BENCHES[args.name]
    if args.jobs < 1:
        print(f"uavrelay bench: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    if args.corpus or args.heldout:
        if args.name not in CORPUS_BENCHES:
            flag = "--corpus" if args.corpus else "--heldout"
            print(f"uavrelay bench: {flag} is for {', '.join(sorted(CORPUS_BENCHES))}", file=sys.stderr)
            return 2
        fn = CORPUS_BENCHES[args.name]
        extra["names"] = args.scenario
        extra["heldout"] = bool(args.heldout)
        if args.name == "service":
            extra["jobs"] = args.jobs
    results = fn(runs=args.runs, quick=args.quick, **extra)
    corpus = " --heldout" if args.heldout else (" --corpus" if args.corpus else "")
    name = args.name + corpus + (" --long" if extra.get("long") else "")
    rep = report(name, results, quick=bool(args.quick))
    if args.out is not None:
        write_whole(args.out, json.dumps(rep, indent=1) + "\n")
    print(json.dumps(rep, indent=1) if args.json else format_table(rep))
    sys.stdout.flush()
    return 0
