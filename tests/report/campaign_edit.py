"""Edit a copied campaign as a test engineer would: drop in one more session."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path


def drop_in_session(campaign: Path, like: str, new_id: str) -> None:
    """Add session ``new_id`` recorded like session ``like``: its files, manifest entry and fuel-sheet rows."""
    manifest_path = campaign / "campaign.toml"
    text = manifest_path.read_text(encoding="utf-8")
    m = tomllib.loads(text)
    src = next(s for s in m["sessions"] if s["id"] == like)
    lines = ["", "[[sessions]]", f'id = "{new_id}"', f'configuration = "{src["configuration"]}"',
             f'cycles = {src["cycles"]}']
    for key in ("logger_file", "can_file"):
        if src.get(key):
            old = campaign / src[key]
            new = old.with_name(old.name.replace(like, new_id))
            shutil.copyfile(old, new)
            lines.append(f'{key} = "{new.name}"')
    manifest_path.write_text(text.rstrip() + "\n" + "\n".join(lines) + "\n", encoding="utf-8")
    sheet = campaign / m["fuel_sheet"]
    rows = [ln for ln in sheet.read_text(encoding="utf-8").splitlines() if ln.startswith(f"{like},")]
    with sheet.open("a", encoding="utf-8") as f:
        f.writelines(new_id + ln[len(like):] + "\n" for ln in rows)
