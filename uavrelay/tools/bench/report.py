"""`uavrelay report`: docs/results.md made from the benchmarks' JSON under docs/results/.

Every figure in the page comes from a file written by `uavrelay bench NAME --json --out FILE`
(each file names the CPU model, the date and the commit it ran on); nothing is typed by hand. The
page is written whole or not at all.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from uavrelay.tools.bench.common import provenance, write_whole
from uavrelay.tools.bench.scale_report import render_scale
from uavrelay.tools.bench.service_report import render_service_corpus

HEADER = """# Results

Made by `make report` from the JSON files in `docs/results/` (written by `make bench`, which runs
`uavrelay bench NAME --json --out docs/results/NAME.json` for every benchmark). Do not edit this
page by hand: run the benchmarks again, then `make report`. Each table names the machine, the date
and the commit its figures were measured on. What each benchmark measures: [design.md](design.md)
§10.
"""


def _num(x: Any) -> str:
    """A figure with four significant digits, or an em dash for a missing one."""
    if x is None:
        return "—"
    if isinstance(x, bool | int):
        return str(x)
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def render_bench(rep: dict[str, Any], source: str) -> str:
    """One benchmark's section: its provenance line and a table of its result rows."""
    title = rep["bench"] + (" (quick sizes: plumbing, not figures)" if rep.get("quick") else "")
    prov = provenance(rep, source)
    lines = [f"## {title}", "", prov, ""]
    lines.append("| case | metric | unit | median | min | max | p95 | p99 | runs |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for r in rep.get("results", []):
        cells = [r.get("case"), r.get("metric"), r.get("unit"), r.get("median"), r.get("min"), r.get("max")]
        cells += [r.get("p95"), r.get("p99"), r.get("runs")]
        lines.append("| " + " | ".join(_num(c) for c in cells) + " |")
    return "\n".join(lines) + "\n"


def render(results_dir: Path) -> str:
    """The whole results page from every `*.json` in results_dir (sorted by name)."""
    files = sorted(results_dir.glob("*.json"))
    if not files:
        raise ValueError(f"no benchmark results in {results_dir} (run `make bench` first)")
    parts = [HEADER]
    for f in files:
        try:
            rep = json.loads(f.read_text())
        except json.JSONDecodeError as exc:
            raise ValueError(f"{f}: not a benchmark report ({exc})") from exc
        if not isinstance(rep, dict) or "bench" not in rep or "results" not in rep:
            raise ValueError(f"{f}: not a benchmark report (no 'bench' and 'results')")
        name = str(rep["bench"])
        if name.startswith("scale"):  # pivoted by fleet size (scale_report)
            parts.append(render_scale(rep, f.name))
        elif name in ("service --corpus", "service --heldout"):  # the goals counted, per target
            parts.append(render_service_corpus(rep, f.name))
        else:
            parts.append(render_bench(rep, f.name))
    return "\n".join(parts)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Flags of `uavrelay report`."""
    p.add_argument("--results", type=Path, default=Path("docs/results"), help="folder of bench JSON files")
    p.add_argument("--out", type=Path, default=Path("docs/results.md"), help="the page to write")


def main(args: argparse.Namespace) -> int:
    """Write the results page; 2 with one error line on bad input (the old page is kept)."""
    try:
        text = render(args.results)
    except ValueError as exc:
        print(f"uavrelay report: error: {exc}", file=sys.stderr)
        return 2
    write_whole(args.out, text)
    print(args.out)
    return 0
