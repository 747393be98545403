"""The layers of the tree, checked by parsing every import (those inside functions too).

- ``splat/`` (terrain, propagation) imports nothing of the project but itself;
- the shared contract (``uavrelay/*.py``: scenario, messages, keys, bus, limits, runtime) imports
  only itself and ``splat``;
- each process package (``agents/``, ``world/``, ``ground_station/``) imports only itself, the
  contract and ``splat``;
- the tools (``uavrelay/tools/``: launcher, CLI, benchmarks, recorder, router, figures, diagnose)
  sit above all of them and may import any.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("splat", "uavrelay", "agents", "world", "ground_station")


def layer_of(module: str) -> str | None:
    """The layer a dotted module name belongs to, or None for a module outside the project."""
    top = module.split(".")[0]
    if top not in PACKAGES:
        return None
    if module == "uavrelay.tools" or module.startswith("uavrelay.tools."):
        return "tools"
    return "contract" if top == "uavrelay" else top


ALLOWED = {
    "splat": {"splat"},
    "contract": {"contract", "splat"},
    "agents": {"agents", "contract", "splat"},
    "world": {"world", "contract", "splat"},
    "ground_station": {"ground_station", "contract", "splat"},
    "tools": {"tools", "contract", "splat", "agents", "world", "ground_station"},
}


def imported_modules(path: Path, module: str) -> list[tuple[int, str]]:
    """(line, dotted module) of every import in a file, relative ones resolved; names of `from X import`
    are taken as submodules where they are (``from uavrelay import keys`` → ``uavrelay.keys``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    pkg = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out: list[tuple[int, str]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                parts = parts[: len(parts) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            out.append((node.lineno, base))
            out += [
                (node.lineno, f"{base}.{a.name}")
                for a in node.names
                if (ROOT / (base.replace(".", "/") + "/" + a.name)).exists()
            ]
    return out


def project_files() -> list[tuple[Path, str]]:
    """Every Python file of the five packages with its dotted module name."""
    files = []
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = list(rel.parts[:-1]) if rel.name == "__init__" else list(rel.parts)
            files.append((p, ".".join(parts)))
    return files


def test_every_import_respects_the_layers() -> None:
    bad = []
    for path, module in project_files():
        own = layer_of(module)
        assert own is not None
        for line, target in imported_modules(path, module):
            other = layer_of(target)
            if other is not None and other not in ALLOWED[own]:
                bad.append(f"{path.relative_to(ROOT)}:{line} ({own}) imports {target} ({other})")
    assert not bad, "layer violations:\n" + "\n".join(bad)


@pytest.mark.parametrize(
    ("source", "expect"),
    [
        ("from world.metrics import served\n", "world.metrics"),
        ("def f():\n    import ground_station.chains as c\n", "ground_station.chains"),
        ("from uavrelay.tools import launcher\n", "uavrelay.tools"),
    ],
)
def test_the_check_sees_imports_at_any_depth(tmp_path: Path, source: str, expect: str) -> None:
    """A contract module that imports a process package or a tool, at top level or in a function."""
    f = tmp_path / "probe.py"
    f.write_text(source)
    found = [m for _, m in imported_modules(f, "uavrelay.probe")]
    assert expect in found
    assert any(layer_of(m) not in ALLOWED["contract"] for m in found if layer_of(m))
