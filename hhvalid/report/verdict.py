"""The report's conclusions in sentences, generated from the results (never written by hand).

Each function reads a stage's documented JSON keys (discovery: its records, :mod:`hhvalid.discover.records`) and returns sentences a reader can quote, or an empty
list where the stage gave nothing to conclude from. Numbers carry the digits their uncertainty allows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from hhvalid.discover.records import ParameterEstimate
from hhvalid.discover.result import DiscoveryResult
from hhvalid.report.names import mechanism_name, metric_label, parameter_label
from hhvalid.report.tables import finite, fmt_interval, fmt_num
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


def gain_phrase(metric: str, before: float | None, after: float | None) -> str:
    """``gear mismatch while moving 17 → 3.9 % of moving time``."""
    if not (finite(before) and finite(after)):
        return ""
    label, unit, k = metric_label(metric)
    b, a = float(before) * k, float(after) * k
    d = three_digits(max(abs(b), abs(a)))
    return f"{label} {b:.{d}f} → {a:.{d}f} {unit}".rstrip()


def three_digits(x: float) -> int:
    """Decimal places giving ``x`` three significant digits (the before → after pair shares them)."""
    return max(0, 2 - math.floor(math.log10(x))) if x > 0 and math.isfinite(x) else 0


def parameter_phrase(param: ParameterEstimate) -> str:
    label, unit, k = parameter_label(param.name)
    v = param.value
    if isinstance(v, bool) or isinstance(v, str):
        frm = param.from_value
        return f"{label}: {_word(frm)} → {_word(v)}" if frm is not None else f"{label}: {_word(v)}"
    if not finite(v):
        return ""
    ci = param.ci
    if ci is not None and all(finite(x) for x in ci):
        return (f"{label} {fmt_num(float(v) * k, abs(ci[1] - ci[0]) * k / 4.0)} {unit} "
                f"(95 % interval {fmt_interval(ci[0] * k, ci[1] * k)} {unit})")
    return f"{label} {fmt_num(float(v) * k)} {unit}"


def _word(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    return str(v)


def findings_sentences(res: DiscoveryResult) -> list[str]:
    acc = res.findings
    start = res.from_variant or "the model"
    if not acc:
        return [f"Starting from {start}, no mechanism passed the held-out test: nothing the model gets wrong "
                "was found beyond the uncertainty."]
    n = len(acc)
    names = [mechanism_name(f.mechanism) for f in acc]
    stories = [f"{nm} ({f.story})" if f.story else nm for nm, f in zip(names, acc, strict=True)]
    count = {1: "one cause was", 2: "two causes were", 3: "three causes were", 4: "four causes were"}.get(
        n, f"{n} causes were")
    out = [f"Starting from {start}, {count} found: " + "; ".join(stories) + "."]
    fixes = []
    for nm, f in zip(names, acc, strict=True):
        g = gain_phrase(f.gain.metric, f.gain.before, f.gain.after)
        pp = parameter_phrase(f.parameter)
        fixes.append(f"{nm}: {pp}{', held out ' + g if g else ''}")
    out.append("Each fix and its held-out gain: " + "; ".join(fixes) + ".")
    phrases = [gain_phrase(m, v.before, v.after) for m, v in res.gain.metrics.items()]
    phrases = [p for p in phrases if p]
    held = ", ".join(res.gain.held_out)
    if phrases:
        out.append(f"Together, on the held-out cycles ({held}): " + "; ".join(phrases) + ".")
    return out


def summary_sentences(validation: Mapping[str, Any] | None, discovery: DiscoveryResult | None) -> list[str]:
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
