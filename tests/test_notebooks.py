"""The notebooks run, top to bottom, against the sample campaign (nbclient; the .py is the source)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"
SAMPLE = REPO / "raw_logs" / "sample-je05-midtown"

#: notebook → a line its outputs must contain (so a notebook that silently does nothing fails)
EXPECT = {
    "explore_campaign.py": "usable cycles",
    "calibrate_campaign.py": "model error",
    "discover_campaign.py": "accepted:",
}


def test_every_notebook_is_listed() -> None:
    assert sorted(p.name for p in NOTEBOOKS.glob("*.py")) == sorted(EXPECT)


def test_notebooks_are_stripped_and_paired() -> None:
    import jupytext

    for name in EXPECT:
        text = (NOTEBOOKS / name).read_text(encoding="utf-8")
        assert "format_name: percent" in text, name
        nb = jupytext.reads(text, fmt="py:percent")
        assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), name
        code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
        imports = [ln.split()[1] for ln in code.splitlines() if ln.startswith(("import ", "from "))]
        assert all(m.split(".")[0] in {"hhvalid", "os", "pathlib", "dataclasses"} for m in imports), (name, imports)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(EXPECT))
def test_notebook_runs(name: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if not (SAMPLE / "campaign.toml").is_file():
        pytest.skip("the sample campaign raw_logs/sample-je05-midtown is not in this checkout yet")
    import jupytext
    from nbclient import NotebookClient

    from hhvalid.rig.testing import cache_root

    monkeypatch.setenv("HHVALID_CAMPAIGN", str(SAMPLE))
    monkeypatch.setenv("HHVALID_CACHE", str(cache_root() / "ingest"))  # decoded sessions shared across runs
    monkeypatch.setenv("HHVALID_REPORTS", str(tmp_path / "reports"))
    nb = jupytext.read(NOTEBOOKS / name)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(NOTEBOOKS)}}).execute()
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert EXPECT[name] in text, text[-2000:]
