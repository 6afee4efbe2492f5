"""The report's conclusions in sentences, generated from the results (never written by hand).

Each function reads a stage's documented JSON keys and returns sentences a reader can quote, or an empty
list where the stage gave nothing to conclude from. Numbers carry the digits their uncertainty allows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from hhvalid.report.names import mechanism_name, metric_label, parameter_label
from hhvalid.report.tables import as_mapping, finite, fmt_interval, fmt_num
from hhvalid.stats.comparison import is_resolved


def signed(x: Any, u: Any = None) -> str:
    s = fmt_num(x, u)
    return s if s.startswith("-") or s == "–" else f"+{s}"


def resolved_words(e: Any, u: Any) -> str:
    if not (finite(e) and finite(u)):
        return "uncertainty not known"
    return "resolved: |E| > 2·u_val" if is_resolved(float(e), float(u)) else "not resolved: |E| ≤ 2·u_val"


def economy_sentence(confs: Mapping[str, Any], variant: str) -> str:
    parts: list[str] = []
    for conf in ("baseline", "hybrid", *[c for c in confs if c not in ("baseline", "hybrid")]):
        c = confs.get(conf)
        if not isinstance(c, Mapping) or not finite(c.get("error_pct")):
            continue
        e, u = c.get("error_pct"), c.get("u_val_pct")
        what = f"the {conf}'s fuel economy" if not parts else f"the {conf}'s"
        parts.append(f"{what} within {signed(e, u)} % ± {fmt_num(u, u)} % ({resolved_words(e, u)})")
    if not parts:
        return ""
    return f"The model ({variant}) predicts " + " and ".join(parts) + " (E ± u_val, E = 100·(S/D − 1) in % of the test value: positive, the model is optimistic)."


def improvement_sentence(imp: Mapping[str, Any]) -> str:
    if not finite(imp.get("test_pct")) or not finite(imp.get("model_pct")):
        return ""
    u = imp.get("u_val_pct")
    e = imp.get("error_points")
    return (f"It puts the hybrid's fuel-economy improvement at {fmt_num(imp['model_pct'], u)} % against "
            f"{fmt_num(imp['test_pct'], u)} % measured: {signed(e, u)} points ± {fmt_num(u, u)} points "
            f"({resolved_words(e, u)}).")


def gain_phrase(gain: Mapping[str, Any]) -> str:
    """``gear mismatch while moving 17 → 3.9 % of moving time``."""
    before, after = gain.get("before"), gain.get("after")
    if not (finite(before) and finite(after)):
        return ""
    label, unit, k = metric_label(str(gain.get("metric", "")))
    b, a = float(before) * k, float(after) * k
    d = three_digits(max(abs(b), abs(a)))
    return f"{label} {b:.{d}f} → {a:.{d}f} {unit}".rstrip()


def three_digits(x: float) -> int:
    """Decimal places giving ``x`` three significant digits (the before → after pair shares them)."""
    return max(0, 2 - math.floor(math.log10(x))) if x > 0 and math.isfinite(x) else 0


def parameter_phrase(param: Mapping[str, Any]) -> str:
    name = str(param.get("name", ""))
    label, unit, k = parameter_label(name)
    v = param.get("value")
    if isinstance(v, bool) or isinstance(v, str):
        frm = param.get("from_value")
        return f"{label}: {_word(frm)} → {_word(v)}" if frm is not None else f"{label}: {_word(v)}"
    if not finite(v):
        return ""
    ci = param.get("ci")
    if isinstance(ci, list | tuple) and len(ci) == 2 and all(finite(x) for x in ci):
        return (f"{label} {fmt_num(float(v) * k, abs(ci[1] - ci[0]) * k / 4.0)} {unit} "
                f"(95 % interval {fmt_interval(ci[0] * k, ci[1] * k)} {unit})")
    return f"{label} {fmt_num(float(v) * k)} {unit}"


def _word(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    return str(v)


def findings_sentences(dj: Mapping[str, Any]) -> list[str]:
    acc: Sequence[Mapping[str, Any]] = [f for f in dj.get("findings", []) if isinstance(f, Mapping)]
    start = dj.get("from_variant") or "the model"
    if not acc:
        return [f"Starting from {start}, no mechanism passed the held-out test: nothing the model gets wrong "
                "was found beyond the uncertainty."]
    n = len(acc)
    names = [mechanism_name(f.get("mechanism", "?")) for f in acc]
    stories = [f"{nm} ({f['story']})" if f.get("story") else nm for nm, f in zip(names, acc, strict=True)]
    count = {1: "one cause was", 2: "two causes were", 3: "three causes were", 4: "four causes were"}.get(
        n, f"{n} causes were")
    out = [f"Starting from {start}, {count} found: " + "; ".join(stories) + "."]
    fixes = []
    for nm, f in zip(names, acc, strict=True):
        p = as_mapping(f.get("parameter"))
        g = gain_phrase(as_mapping(f.get("gain")))
        pp = parameter_phrase(p)
        fixes.append(f"{nm}: {pp}{', held out ' + g if g else ''}")
    out.append("Each fix and its held-out gain: " + "; ".join(fixes) + ".")
    gain = dj.get("gain")
    if isinstance(gain, Mapping) and isinstance(gain.get("metrics"), Mapping):
        phrases = [gain_phrase({"metric": m, **v}) for m, v in gain["metrics"].items() if isinstance(v, Mapping)]
        phrases = [p for p in phrases if p]
        held = ", ".join(map(str, gain.get("held_out", [])))
        if phrases:
            out.append(f"Together, on the held-out cycles ({held}): " + "; ".join(phrases) + ".")
    return out


def summary_sentences(validation: Mapping[str, Any] | None, discovery: Mapping[str, Any] | None) -> list[str]:
    out: list[str] = []
    if validation:
        s = economy_sentence(validation.get("configurations") or {}, str(validation.get("variant", "model")))
        out.extend([s] if s else [])
        imp = validation.get("improvement")
        if isinstance(imp, Mapping):
            s = improvement_sentence(imp)
            out.extend([s] if s else [])
    if discovery:
        out.extend(findings_sentences(discovery))
    return out
