"""The model-form allowance: how far the model lands from a clean truck it has never seen.

Measured on clean campaigns of the rig's independent plant (``hhvalid/data/model_form_allowance.toml``,
written by :func:`hhvalid.harness.write_allowance`); discovery reads it to decide when a fitted
parameter differs from its stated value by more than the model's own form error. Per quantity the file
gives the rms and the maximum of |E| (model − test) over the clean cycles, and the number of cycles.

Quantities: ``fuel_economy_pct.baseline``, ``fuel_economy_pct.hybrid`` (km/l, % of test),
``accumulator_energy_pct`` (delivered energy, % of test), ``pressure_rmse_pa`` (HP pressure, per cycle).

The ``[discovery]`` table holds what discovery itself reads off clean campaigns of both rig plants
(:mod:`hhvalid.discover.model_form`, written by :func:`hhvalid.harness.write_discovery_allowance`):
``[discovery.parameters]`` the largest |estimate − stated| of each identified parameter on its natural
scale (:func:`discovery_allowance`), ``[discovery.unexplained]`` the largest |mean residual| per metric and
condition family of the unexplained scan (:func:`unexplained_allowance`); with the command that measured
them and the campaigns.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from hhvalid.errors import HhvalidError

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Spread:
    """|E| over the clean cycles of one quantity."""

    rms: float
    max_abs: float
    n: int


@dataclass(frozen=True)
class Allowance:
    quantities: dict[str, Spread]
    command: str
    campaigns: tuple[str, ...]
    source: str

    def get(self, name: str) -> Spread:
        if name not in self.quantities:
            raise HhvalidError(f"no model-form allowance for {name!r}", field=name,
                               hint=f"known: {', '.join(sorted(self.quantities))}")
        return self.quantities[name]


def default_path() -> Path:
    return Path(str(resources.files("hhvalid") / "data" / "model_form_allowance.toml"))


def _flatten(d: dict, prefix: str = "") -> dict[str, dict]:
    out: dict[str, dict] = {}
    for k, v in d.items():
        if isinstance(v, dict) and {"rms", "max_abs", "n"} <= set(v):
            out[prefix + k] = v
        elif isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
    return out


def load_allowance(path: str | Path | None = None) -> Allowance:
    """The allowance file (default: the one shipped in ``hhvalid/data``)."""
    p = Path(path) if path is not None else default_path()
    if not p.is_file():
        raise HhvalidError("model-form allowance file not found", file=p,
                           hint="measure it with bench/bench_model_form.py (hhvalid.harness.write_allowance)")
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise HhvalidError(f"not valid TOML: {exc}", file=p) from None
    if raw.get("schema_version") != SCHEMA_VERSION:
        raise HhvalidError(f"schema_version {raw.get('schema_version')!r} not supported", file=p,
                           field="schema_version", hint=f"expected {SCHEMA_VERSION}")
    q = {}
    for name, v in _flatten(raw.get("quantities", {})).items():
        try:
            q[name] = Spread(float(v["rms"]), float(v["max_abs"]), int(v["n"]))
        except (TypeError, ValueError):
            raise HhvalidError("rms, max_abs and n must be numbers", file=p, field=f"quantities.{name}") from None
    meas = raw.get("measured", {})
    return Allowance(q, str(meas.get("command", "")), tuple(meas.get("campaigns", ())), str(p))


def _discovery_table(path: str | Path | None, name: str) -> dict[str, float]:
    p = Path(path) if path is not None else default_path()
    if not p.is_file():
        return {}
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise HhvalidError(f"not valid TOML: {exc}", file=p) from None
    table = raw.get("discovery", {}).get(name, {})
    return {str(k): float(v) for k, v in table.items() if isinstance(v, int | float) and not isinstance(v, bool)}


def discovery_allowance(path: str | Path | None = None) -> dict[str, float]:
    """``{dotted parameter: allowance on its natural scale}`` from ``[discovery.parameters]`` (none without)."""
    return _discovery_table(path, "parameters")


def unexplained_allowance(path: str | Path | None = None) -> dict[str, float]:
    """``{"<metric> | <condition family>": |mean residual| in SI}`` from ``[discovery.unexplained]``."""
    return _discovery_table(path, "unexplained")
