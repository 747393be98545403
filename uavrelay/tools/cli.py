"""The `uavrelay` command line: one entry point, one subcommand per task."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from uavrelay.tools import compose, creds, diagnose, launcher, pathloss_cli, webview
from uavrelay.tools.bench import cli as bench_cli
from uavrelay.tools.bench import report as report_cli
from uavrelay.tools.bound import cli as bound_cli


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(prog="uavrelay", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("pathloss", help="path loss of the links in a CSV (itm or the real SPLAT!)")
    pathloss_cli.add_arguments(p)
    p.set_defaults(func=pathloss_cli.main)
    r = sub.add_parser("run", help="run a scenario as local processes (router, world, GS, agents)")
    launcher.add_arguments(r)
    r.set_defaults(func=launcher.main)
    c = sub.add_parser("compose", help="write the docker-compose.yml that runs a scenario as containers")
    compose.add_arguments(c)
    c.set_defaults(func=compose.main)
    cr = sub.add_parser("creds", help="make a run's credentials and router ACL (docs/security.md)")
    creds.add_arguments(cr)
    cr.set_defaults(func=creds.main)
    b = sub.add_parser("bench", help="benchmarks, JSON on stdout (docs/design.md §10)")
    bench_cli.add_arguments(b)
    b.set_defaults(func=bench_cli.main)
    bd = sub.add_parser("bound", help="placement bound: fewest relays per target on a lattice (JSON rows)")
    bound_cli.add_arguments(bd)
    bd.set_defaults(func=bound_cli.main)
    rp = sub.add_parser("report", help="write docs/results.md from the benchmarks' JSON (docs/results/)")
    report_cli.add_arguments(rp)
    rp.set_defaults(func=report_cli.main)
    f = sub.add_parser("figures", help="draw a finished run's figures (DIR/figures/*.png)")
    f.add_argument("run_dir", type=Path, help="run directory (holds trajectories.csv, summary.json)")
    f.add_argument("--scenario", type=Path, default=None, help="its scenario (default DIR/scenario.toml)")
    f.set_defaults(func=figures)
    d = sub.add_parser("diagnose", help="why each target went unserved in a finished run (JSON)")
    diagnose.add_arguments(d)
    d.set_defaults(func=diagnose.main)
    v = sub.add_parser("view", help="open a run's recording.rrd in the Rerun viewer (native or --web)")
    v.add_argument("run_dir", type=Path, help="run directory (holds recording.rrd), or an .rrd file")
    v.add_argument(
        "--web",
        action="store_true",
        help="serve Rerun's web viewer on 127.0.0.1, print the URL to open (default without a display)",
    )
    v.add_argument("--port", type=int, default=0, help="web viewer's HTTP port (default: a free one)")
    v.add_argument("--grpc-port", type=int, default=0, help="recording's gRPC port (default: a free one)")
    v.set_defaults(func=view)
    return parser


def figures(args: argparse.Namespace) -> int:
    """Draw DIR/figures/*.png of a finished run (after a compose run, say); returns 0."""
    from uavrelay.tools.figures import make_figures

    for path in make_figures(args.run_dir, args.scenario):
        print(path)
    return 0


def view(args: argparse.Namespace) -> int:
    """Open DIR/recording.rrd in the viewer shipped with rerun-sdk (a window, or the web viewer with
    --web or without a display); returns its exit status."""
    rrd = args.run_dir / "recording.rrd" if args.run_dir.is_dir() else args.run_dir
    if not rrd.is_file():
        print(f"uavrelay view: error: {rrd} does not exist", file=sys.stderr)
        return 2
    if args.web:
        return webview.view_web(rrd, args.port, args.grpc_port)
    if not webview.has_display():
        print(
            "uavrelay view: no display (neither DISPLAY nor WAYLAND_DISPLAY is set): "
            "serving Rerun's web viewer instead",
            file=sys.stderr,
            flush=True,
        )
        return webview.view_web(rrd, args.port, args.grpc_port)
    return webview.view_native(rrd)


def main(argv: Sequence[str] | None = None) -> int:
    """Parse the command line and run the subcommand; returns the exit status."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
