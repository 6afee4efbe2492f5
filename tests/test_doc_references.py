"""Every reference the package makes to a document resolves inside the repository.

Docstrings, comments and data files cite ``docs/<name>.md §<n>``; each cited file must exist under
``docs/`` and hold a heading numbered ``<n>``. A citation of a reference document without the ``docs/``
path (``physics.md §3.2``) points outside the repository and is an error.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC_NAMES = ("design", "physics", "methods", "formats", "style")

#: ``docs/physics.md §1.6, §2.3`` → doc "physics", refs "§1.6, §2.3" (a backtick may close the path);
#: a ``docs/`` folder inside a URL or another path is not this repository's
CITATION = re.compile(r"(?<![\w/.-])docs/(?P<doc>[\w-]+)\.md`?(?P<refs>(?:\s*(?:,|and|/|-|–)?\s*§\s?\d+(?:\.\d+)*)*)")
SECTION = re.compile(r"§\s?(\d+(?:\.\d+)*)")
HEADING = re.compile(r"^#+\s+(\d+(?:\.\d+)*)\.?(?:\s|$)")
#: a reference document named without its repository path
BARE = re.compile(r"(?<![\w/.-])(?:" + "|".join(DOC_NAMES) + r")\.md\b")


def text_files(folder: Path) -> list[Path]:
    out = []
    for p in sorted(folder.rglob("*")):
        if not p.is_file() or "__pycache__" in p.parts:
            continue
        try:
            p.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue  # binary data files carry no citations
        out.append(p)
    return out


def headings(doc: Path) -> set[str]:
    return {m.group(1) for line in doc.read_text(encoding="utf-8").splitlines() if (m := HEADING.match(line))}


def problems(files: list[Path], docs_dir: Path, *, forbid_bare: bool) -> list[str]:
    """One line per unresolved citation: ``file:line: what``."""
    found: list[str] = []
    cache: dict[str, set[str] | None] = {}
    for path in files:
        for lineno, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            where = f"{path}:{lineno}"
            if forbid_bare:
                for m in BARE.finditer(line):
                    found.append(f"{where}: {m.group(0)!r} is outside the repository; cite docs/{m.group(0)}")
            for m in CITATION.finditer(line):
                doc = m.group("doc")
                if doc not in cache:
                    target = docs_dir / f"{doc}.md"
                    cache[doc] = headings(target) if target.is_file() else None
                sections = cache[doc]
                if sections is None:
                    found.append(f"{where}: docs/{doc}.md does not exist")
                    continue
                for sec in SECTION.findall(m.group("refs")):
                    if sec not in sections:
                        found.append(f"{where}: docs/{doc}.md has no heading §{sec}")
    return found


def test_package_citations_resolve_to_docs_headings():
    bad = problems(text_files(ROOT / "hhvalid"), ROOT / "docs", forbid_bare=True)
    assert not bad, "\n".join(bad)


def test_cross_references_between_docs_resolve():
    bad = problems(sorted((ROOT / "docs").glob("*.md")), ROOT / "docs", forbid_bare=False)
    assert not bad, "\n".join(bad)


@pytest.fixture
def tiny_repo(tmp_path: Path) -> tuple[Path, Path]:
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "physics.md").write_text("# Physics\n\n## 1. Gas\n\n### 1.5 Energy\n\n## 3. Pumps\n", encoding="utf-8")
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    return docs, pkg


def test_checker_accepts_resolving_citations(tiny_repo):
    # clean control: every form the package uses, all resolving, must give no problem
    docs, pkg = tiny_repo
    (pkg / "a.py").write_text('"""Gas (docs/physics.md §1.5, §3; `docs/physics.md` §1)."""\n', encoding="utf-8")
    assert problems(text_files(pkg), docs, forbid_bare=True) == []


def test_checker_finds_missing_section_missing_doc_and_bare_citation(tiny_repo):
    docs, pkg = tiny_repo
    (pkg / "a.py").write_text('x = 1  # docs/physics.md §1.5, §2.1\n', encoding="utf-8")
    (pkg / "b.toml").write_text('"k" = "docs/methods.md §2.2"\n', encoding="utf-8")
    (pkg / "c.py").write_text('"""See physics.md §1.5."""\n', encoding="utf-8")
    bad = problems(text_files(pkg), docs, forbid_bare=True)
    assert len(bad) == 3, bad
    assert any("no heading §2.1" in b for b in bad)
    assert any("docs/methods.md does not exist" in b for b in bad)
    assert any("outside the repository" in b for b in bad)
