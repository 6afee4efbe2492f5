"""Discovery's modules form no import cycle and import no private name from one another."""

from __future__ import annotations

import ast
from pathlib import Path

import hhvalid.discover

ROOT = Path(hhvalid.discover.__file__).parent


def _imports() -> dict[str, list[tuple[str, list[str]]]]:
    out = {}
    for p in ROOT.glob("*.py"):
        rows = []
        for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))):  # function-level imports too
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("hhvalid.discover"):
                names = [a.name for a in node.names]
                if node.module == "hhvalid.discover":
                    rows.extend((f"hhvalid.discover.{n}", []) for n in names)
                else:
                    rows.append((node.module, names))
        out[f"hhvalid.discover.{p.stem}"] = rows
    return out


def test_no_import_cycle():
    graph = {m: {d for d, _ in rows} for m, rows in _imports().items()}
    seen: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        seen[m] = 1
        for d in graph.get(m, ()):
            assert seen.get(d) != 1, " → ".join(path[path.index(d):] + [m, d]) if d in path else f"{m} → {d}"
            if d in graph and d not in seen:
                visit(d, path + [m])
        seen[m] = 2

    for m in graph:
        if m not in seen:
            visit(m, [])


def test_no_private_name_across_modules():
    bad = [(m, d, n) for m, rows in _imports().items() for d, names in rows for n in names
           if n.startswith("_")]
    assert not bad, bad
