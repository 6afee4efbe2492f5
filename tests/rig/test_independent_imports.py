"""Import contract: the independent plant shares no physics code with the model or the shared plant.

Every module of ``hhvalid/rig/independent`` is parsed with ``ast``; an import of ``hhvalid.model`` (any
form: ``import hhvalid.model.gas``, ``from hhvalid.model import ddpm``, ``from hhvalid import model``,
relative imports that resolve there) or of the shared plant (``hhvalid.rig.plant`` / ``hhvalid.rig.truck``,
which import the model) fails the test. The checker itself is tested on bad sources, so it can fail.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import hhvalid

PACKAGE = Path(hhvalid.__file__).parent / "rig" / "independent"
FORBIDDEN = ("hhvalid.model", "hhvalid.rig.plant", "hhvalid.rig.truck", "hhvalid.rig.session",
             "hhvalid.rig.campaign")


def _module_name(path: Path) -> str:
    rel = path.relative_to(Path(hhvalid.__file__).parent.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _resolve(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _hits(name: str) -> bool:
    return any(name == f or name.startswith(f + ".") for f in FORBIDDEN)


def forbidden_imports(source: str, module: str = "hhvalid.rig.independent.x", is_package: bool = False) -> list[str]:
    """Imported names of ``source`` that reach a forbidden module."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            bad += [a.name for a in node.names if _hits(a.name)]
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(node, module, is_package)
            if _hits(base):
                bad.append(base)
            else:
                bad += [f"{base}.{a.name}" for a in node.names if _hits(f"{base}.{a.name}")]
        elif isinstance(node, ast.Call) and (getattr(node.func, "id", "") or getattr(node.func, "attr", "")) in (
                "__import__", "import_module"):
            if node.args and isinstance(node.args[0], ast.Constant) and _hits(str(node.args[0].value)):
                bad.append(str(node.args[0].value))
    return bad


MODULES = sorted(PACKAGE.glob("*.py"))


def test_the_package_has_modules():
    # the contract must look at something: the plant's modules are all there
    names = {p.stem for p in MODULES}
    assert {"loop", "nitrogen", "hydraulics", "engine", "j1939", "campaign"} <= names


@pytest.mark.parametrize("path", MODULES, ids=lambda p: p.name)
def test_no_model_or_shared_plant_import(path: Path):
    bad = forbidden_imports(path.read_text(encoding="utf-8"), _module_name(path), path.name == "__init__.py")
    assert not bad, f"{path.name} imports {bad}: the independent plant must not share the model's physics"


@pytest.mark.parametrize("source", [
    "import hhvalid.model.gas",
    "import hhvalid.model",
    "from hhvalid.model import ddpm",
    "from hhvalid.model.engine import interp2_fuel",
    "from hhvalid import model",
    "from hhvalid.rig import truck as T",
    "from hhvalid.rig.plant import run",
    "from ... import model",            # relative: hhvalid.rig.independent.x → hhvalid.model
    "from ..truck import Truck",         # relative: hhvalid.rig.truck
    "def f():\n    from hhvalid.model import gas\n    return gas",
    "import importlib\nimportlib.import_module('hhvalid.model.gas')",
])
def test_the_checker_catches_a_bad_import(source: str):
    assert forbidden_imports(source), source


@pytest.mark.parametrize("source", [
    "from hhvalid.vehicle import Vehicle",
    "from hhvalid.rig import canbus, logger",
    "from hhvalid.rig.independent import nitrogen",
    "from . import hydraulics",
    "import hhvalid.modelling_notes",   # a name that merely starts with 'model'
])
def test_the_checker_allows_what_is_allowed(source: str):
    assert not forbidden_imports(source), source


def test_grep_of_the_done_when_finds_nothing():
    """The issue's own check, run on the independent package."""
    res = subprocess.run(["grep", "-rE", r"hhvalid\.model\.(gas|ddpm|gearbox|core|accumulator)|from hhvalid\.model import",
                          str(PACKAGE)], capture_output=True, text=True)
    assert res.returncode == 1, res.stdout  # grep: 1 = no line matched


def test_importing_the_plant_loads_no_model_module():
    # the whole chain, not only direct imports: a fresh interpreter imports the plant's writer
    code = ("import sys, hhvalid.rig.independent.campaign, hhvalid.rig.independent.loop; "
            "print(','.join(m for m in sys.modules if m.startswith(('hhvalid.model', 'hhvalid.rig.plant', "
            "'hhvalid.rig.truck'))))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "", res.stdout
