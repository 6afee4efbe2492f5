"""Edit a copied campaign as a test engineer would: drop in one more session."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path


def drop_in_session(campaign: Path, like: str, new_id: str, source: Path | None = None) -> None:
    """Add session ``new_id`` recorded like session ``like``: its files, manifest entry and fuel-sheet rows.

    ``like`` is a session of ``source`` (another campaign folder, e.g. a fresh rig campaign) when given,
    else of ``campaign`` itself (a byte copy).
    """
    source = campaign if source is None else source
    manifest_path = campaign / "campaign.toml"
    text = manifest_path.read_text(encoding="utf-8")
    m = tomllib.loads(text)
    src_manifest = tomllib.loads((source / "campaign.toml").read_text(encoding="utf-8"))
    src = next(s for s in src_manifest["sessions"] if s["id"] == like)
    lines = ["", "[[sessions]]", f'id = "{new_id}"', f'configuration = "{src["configuration"]}"',
             f'cycles = {src["cycles"]}']
    for key in ("logger_file", "can_file"):
        if src.get(key):
            old = source / src[key]
            new = campaign / old.name.replace(like, new_id)
            shutil.copyfile(old, new)
            lines.append(f'{key} = "{new.name}"')
    manifest_path.write_text(text.rstrip() + "\n" + "\n".join(lines) + "\n", encoding="utf-8")
    src_sheet = source / src_manifest["fuel_sheet"]
    rows = [ln for ln in src_sheet.read_text(encoding="utf-8").splitlines() if ln.startswith(f"{like},")]
    with (campaign / m["fuel_sheet"]).open("a", encoding="utf-8") as f:
        f.writelines(new_id + ln[len(like):] + "\n" for ln in rows)
