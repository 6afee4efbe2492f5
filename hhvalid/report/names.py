"""Reader's names for machine keys: mechanisms, parameters and metrics, each with its engineering unit.

Stages name things for code (``engine.downshift_fuel_g``, ``hp_pressure_rmse_pa``); a reader wants
"engine downshift fuel [g]". The unit suffix of a key says both the unit and the scale to engineering
units (factors from :mod:`hhvalid.units`); a key the tables here do not know is still turned into words.
"""

from __future__ import annotations

import re

from hhvalid.units import BAR, KW, L_PER_H, RPM, G

#: key suffix → (engineering unit, factor from SI); longest first
SUFFIX_UNITS: tuple[tuple[str, str, float], ...] = (
    ("_m3_per_s", "l/h", 1.0 / L_PER_H), ("_kg_per_s", "g/s", 1.0 / G), ("_rad_per_s", "rpm", 1.0 / RPM), ("_m_per_s", "m/s", 1.0),
    ("_fraction", "%", 100.0), ("_kg", "g", 1.0 / G), ("_pa", "bar", 1.0 / BAR), ("_bar", "bar", 1.0),
    ("_nm", "N·m", 1.0), ("_n", "N", 1.0), ("_w", "kW", 1.0 / KW), ("_j", "kJ", 1.0e-3), ("_mj", "MJ", 1.0), ("_g", "g", 1.0),
    ("_s", "s", 1.0), ("_m", "m", 1.0), ("_k", "K", 1.0), ("_a", "A", 1.0), ("_v", "V", 1.0), ("_pct", "%", 1.0), ("_scale", "–", 1.0),
)

COMPONENTS = {"engine": "engine", "ddpm": "DDPM", "accumulator": "accumulator", "road_load": "road load",
              "controller": "controller", "driveline": "driveline", "auxiliary": "auxiliary", "mass": "mass",
              "gearbox": "gearbox"}

WORDS = {"tau": "τ", "rmse": "RMS error", "f0": "F0", "f2": "F2", "hp": "HP", "pm": "DDPM", "ddpm": "DDPM",
         "can": "CAN", "amt": "AMT", "pv": "p–V", "sea": "superposed epoch", "sd": "standard deviation",
         "cov": "coefficient of variation"}

#: metric names the discovery stage uses → reader's words (unit and factor from the suffix rules)
METRIC_WORDS = {
    "gear_mismatch_fraction": "gear mismatch while moving",
    "motoring-while-declutched disagreement": "declutched-motoring disagreement",
    "fuel excess per logged downshift": "fuel excess per downshift",
    "fuel_rate_rmse_kg_per_s": "fuel-rate RMS error",
    "cycle_fuel_error_kg": "cycle fuel error",
    "hp_pressure_rmse_pa": "accumulator pressure RMS error",
    "pm_torque_rmse_nm": "DDPM torque RMS error",
    "coast_force_rms_n": "coast force residual RMS",
    "post_shift_fuel_rms_kg_per_s": "post-shift fuel-rate RMS",
    "close_step_pressure_rms_pa": "pressure step RMS at valve closes",
    "standstill_pressure_sag_rms_pa": "standstill pressure sag RMS",
    "standstill_fuel_rate_rms_kg_per_s": "standstill fuel-rate RMS",
    "cruise_fuel_rate_rms_kg_per_s": "cruise fuel-rate RMS",
    "pm_torque_flat_top_rms_nm": "DDPM torque RMS on its flat top",
}


def words(snake: str) -> str:
    """``downshift_fuel`` → ``downshift fuel``, with the usual abbreviations."""
    parts = [p for p in re.split(r"[_.\s]+", snake.strip()) if p]
    return " ".join(WORDS.get(p.lower(), p) for p in parts)


def mechanism_name(mech: str) -> str:
    return words(str(mech))


def split_unit(key: str) -> tuple[str, str, float]:
    """(stem, unit, factor) from a key's unit suffix; no suffix: (key, "", 1)."""
    for sfx, unit, k in SUFFIX_UNITS:
        if key.endswith(sfx) and len(key) > len(sfx):
            return key[: -len(sfx)], unit, k
    return key, "", 1.0


def parameter_label(name: str) -> tuple[str, str, float]:
    """``engine.downshift_fuel_g`` → (``engine downshift fuel``, ``g``, 1)."""
    comp, _, leaf = str(name).rpartition(".")
    stem, unit, k = split_unit(leaf)
    if leaf.endswith("_scale") or leaf.endswith("_gear"):  # a multiplier or a gear's number: no unit
        stem, unit, k = leaf, "–", 1.0
    label = words(stem)
    prefix = COMPONENTS.get(comp.split(".")[-1], words(comp)) if comp else ""
    if prefix and not label.lower().startswith(prefix.lower()):
        label = f"{prefix} {label}"
    return label, unit, k


def metric_label(metric: str) -> tuple[str, str, float]:
    """A discovery metric (``hp_pressure_rmse_pa``, ``gear_mismatch_fraction (moving)``) in words + unit."""
    m = str(metric)
    if "; " in m:  # a metric with alternatives ("A (where); on a valved unit: B (where)"): name both
        alts = [metric_label(part.rpartition(": ")[2] if ": " in part else part) for part in m.split("; ")]
        names = [re.sub(r"\s*\(.*\)$", "", a[0]) for a in alts]
        same_unit = all(a[1:] == alts[0][1:] for a in alts)
        return (" or ".join(names), alts[0][1], alts[0][2]) if same_unit else alts[0]
    qualifier = ""
    q = re.search(r"\(([^)]*)\)\s*$", m)
    if q:
        qualifier, m = q.group(1).strip(), m[: q.start()].strip()
    m = m.strip("|").replace("|_", "_").replace("|", "")
    share = "share of" in qualifier
    if share:
        qualifier = ""
    stem, unit, k = split_unit(m)
    if share and not unit:
        unit, k = "% of moving time", 100.0
    elif unit == "%" and "moving" in qualifier:
        unit, qualifier = "% of moving time", ""
    label = next((v for key_, v in METRIC_WORDS.items() if m.startswith(key_) or stem == key_), words(stem))
    if qualifier and qualifier.lower() not in ("sea", "moving"):
        label = f"{label} ({qualifier})"
    return label, unit, k


def key_words(key: str) -> tuple[str, str, float]:
    """Any result key in words with its unit: ``sag_test_bar`` → (``sag test``, ``bar``, 1)."""
    stem, unit, k = split_unit(str(key))
    return words(stem), unit, k


_TOKEN = re.compile(r"(?<![\w/.#-])[a-z][a-z0-9]*(?:[._][a-z0-9]+)+(?![\w/#-])")
_FILE_EXT = {"mf4", "mdf", "blf", "asc", "csv", "dbc", "toml", "json", "dxd", "d7d", "html", "parquet", "png", "pdf"}


def humanize(text: str) -> str:
    """Machine keys inside prose (``fuel_rate_rmse_kg_per_s``, ``road_load.f0_scale``) turned into words."""
    def sub(m: re.Match[str]) -> str:
        tok = m.group(0)
        if tok.rsplit(".", 1)[-1] in _FILE_EXT or tok in ("u_val", "u_input", "u_num"):
            return tok  # a file name, or a V&V 20 symbol (the page gives it its subscript)
        if "." in tok:
            label, unit, _ = parameter_label(tok)
        else:
            label, unit, _ = key_words(tok)
        return f"{label} [{unit}]" if unit and unit != "–" else label
    return _TOKEN.sub(sub, str(text))
