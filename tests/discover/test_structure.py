"""Discovery's modules (the mechanism package's too) form no import cycle and import no private name
from one another."""

from __future__ import annotations

import ast
from pathlib import Path

import hhvalid.discover

ROOT = Path(hhvalid.discover.__file__).parent


def _module(p: Path) -> str:
    parts = p.relative_to(ROOT).with_suffix("").parts
    return ".".join(("hhvalid", "discover", *(parts[:-1] if parts[-1] == "__init__" else parts)))


def _type_only(tree: ast.AST) -> set[int]:
    """Imports under ``if TYPE_CHECKING:`` (a type for the checker, no import when the module runs)."""
    return {id(n) for block in ast.walk(tree) if isinstance(block, ast.If)
            and isinstance(block.test, ast.Name) and block.test.id == "TYPE_CHECKING"
            for stmt in block.body for n in ast.walk(stmt)}


def _imports(runtime_only: bool = False) -> dict[str, list[tuple[str, list[str]]]]:
    out = {}
    for p in ROOT.rglob("*.py"):
        rows = []
        tree = ast.parse(p.read_text(encoding="utf-8"))
        skip = _type_only(tree) if runtime_only else set()
        for node in ast.walk(tree):  # function-level imports too
            if (isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("hhvalid.discover")
                    and id(node) not in skip):
                names = [a.name for a in node.names]
                if node.module in ("hhvalid.discover", "hhvalid.discover.mechanisms"):
                    # a name of the package is a submodule of it, or a name its __init__ defines
                    sub = [n for n in names if ROOT.joinpath(*node.module.split(".")[2:], f"{n}.py").exists()]
                    rows.extend((f"{node.module}.{n}", []) for n in sub)
                    if len(sub) < len(names):
                        rows.append((node.module, [n for n in names if n not in sub]))
                else:
                    rows.append((node.module, names))
        out[_module(p)] = rows
    return out


def test_the_structure_checks_see_the_mechanism_modules():
    graph = _imports()
    assert "hhvalid.discover.mechanisms.base" in graph and "hhvalid.discover.mechanisms" in graph
    assert ("hhvalid.discover.mechanisms.base", ["Mechanism"]) in graph["hhvalid.discover.signatures"]
    # the screens know the mechanism as a type only: no runtime edge back to the mechanisms
    runtime = _imports(runtime_only=True)
    assert all(d != "hhvalid.discover.mechanisms.base" for d, _ in runtime["hhvalid.discover.signatures"])


def test_no_import_cycle():
    # a package importing its own submodules is no cycle
    graph = {m: {d for d, _ in rows if d != m} for m, rows in _imports(runtime_only=True).items()}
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
