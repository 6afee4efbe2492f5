"""The layers contract (.importlinter, run by `lint-imports` in .ci/run) holds, and it can fail.

The contract is checked on a copy of the package's sources, once as it is and once with a deliberate
back-edge (the base module `units` importing the report), so the test shows the contract catches one.
"""

from __future__ import annotations

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _copy_sources(dest: Path) -> Path:
    shutil.copytree(ROOT / "hhvalid", dest / "hhvalid", ignore=shutil.ignore_patterns("data", "__pycache__"))
    shutil.copy(ROOT / ".importlinter", dest / ".importlinter")
    return dest


def _lint(tree: Path) -> subprocess.CompletedProcess[str]:
    # the copy must shadow the installed package: PYTHONPATH comes before site-packages on sys.path
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = "import sys; from importlinter.cli import lint_imports; sys.exit(lint_imports(no_cache=True, no_logo=True))"
    return subprocess.run([sys.executable, "-c", code], cwd=tree, env=env, capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _copy_sources(tmp_path_factory.mktemp("layers"))


def test_the_package_keeps_its_layers(tree: Path) -> None:
    res = _lint(tree)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert "BROKEN" not in res.stdout


def test_a_back_edge_breaks_the_contract(tree: Path, tmp_path: Path) -> None:
    bad = _copy_sources(tmp_path)
    units = bad / "hhvalid" / "units.py"
    units.write_text(units.read_text() + "\nimport hhvalid.report.build  # a deliberate back-edge\n")
    res = _lint(bad)
    assert res.returncode != 0
    assert "hhvalid.units is not allowed to import hhvalid.report" in res.stdout.replace("\n", " ")


def test_the_independent_plant_may_not_use_the_model(tmp_path: Path) -> None:
    bad = _copy_sources(tmp_path)
    mod = next(p for p in sorted((bad / "hhvalid" / "rig" / "independent").glob("*.py"))
               if p.name != "__init__.py")
    mod.write_text(mod.read_text() + "\nfrom hhvalid.model import gas  # a deliberate shared-physics import\n")
    res = _lint(bad)
    assert res.returncode != 0
    assert "is not allowed to import hhvalid.model" in res.stdout.replace("\n", " ")



def _function_level_project_imports(path: Path) -> list[str]:
    """``line: text`` of each import of a project module inside a function without a ``# late:`` reason."""
    lines = path.read_text().splitlines()
    found = []
    for node in ast.walk(ast.parse("\n".join(lines))):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            for sub in ast.walk(node):
                if isinstance(sub, ast.Import | ast.ImportFrom):
                    mod = sub.module if isinstance(sub, ast.ImportFrom) else sub.names[0].name
                    said = " ".join(lines[sub.lineno - 1:sub.end_lineno])  # the reason may follow any line of it
                    if mod and mod.startswith("hhvalid") and "# late:" not in said:
                        found.append(f"{sub.lineno}: {lines[sub.lineno - 1].strip()}")
    return found


def test_project_imports_sit_at_module_top_unless_a_reason_is_given() -> None:
    # a function-level import of a project module needs its reason on the line ("# late: ...")
    found = [f"{p.relative_to(ROOT)}:{hit}" for p in sorted((ROOT / "hhvalid").rglob("*.py"))
             for hit in _function_level_project_imports(p)]
    assert found == []


def test_the_import_checker_finds_a_function_level_import(tmp_path: Path) -> None:
    mod = tmp_path / "m.py"
    mod.write_text("def f():\n    from hhvalid import units\n    return units\n\n\n"
                   "def g():\n    from hhvalid import paths  # late: a stated reason\n    return paths\n")
    assert _function_level_project_imports(mod) == ["2: from hhvalid import units"]


PRIVATE_IMPORT = re.compile(r"from hhvalid[a-z_.]* import .*\b_[a-z]")


def test_no_private_name_is_imported_across_modules() -> None:
    assert PRIVATE_IMPORT.search("from hhvalid.discover.signatures import Screen, _untestable")  # it can fail
    hits = [f"{p.relative_to(ROOT)}:{i}: {line.strip()}" for p in sorted((ROOT / "hhvalid").rglob("*.py"))
            for i, line in enumerate(p.read_text().splitlines(), start=1) if PRIVATE_IMPORT.search(line)]
    assert hits == []
