"""The paper's modelled numbers beside the model's (``hhvalid paper``).

Reference: Proc IMechE Part D, doi 10.1177/09544070211026196 (the parallel hydraulic hybrid light
truck with a Digital Displacement pump/motor). Its modelled results are reproduced with the
shipped ``paper-truck`` and the variant presets:

* every hybrid run is charge-sustaining (same stored energy at start and end);
* every gain is relative to the model's *own* baseline on the same cycle (as the paper:
  8.76 / 6.14 = +43 %);
* the WLTP rows re-optimise the pre-charge by a 1-D sweep, as the paper did;
* the swashplate row is the reduction of the gain, (gain_DDPM − gain_swash) / gain_DDPM, whose gap
  is zero inside the paper's range.

The JE05 runs use the project's JE05 *stand-in* (no public trace of the official cycle exists), so
the gaps on JE05 rows mix model error with cycle difference; the table says so in ``cycle_note`` and
lists every assumed value in ``assumed``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hhvalid import units
from hhvalid.cycles import load_cycle
from hhvalid.model.sweep import (
    STEP_S,
    economy_gain_pct,
    predictive_summary,
    run_sweep,
    sim_inputs,
    variant_vehicle,
)
from hhvalid.vehicle import Vehicle, load_vehicle

SCHEMA_VERSION = 1
PAPER = "Proc IMechE Part D, doi 10.1177/09544070211026196"
MIDTOWN, FULL_JE05, WLTP = "je05-midtown", "je05", "wltc-3b-no-xh"
WLTP_PRECHARGE_BAR = "100:350:10"   # the 1-D re-optimisation grid (Figure 7's 150-300 bar, widened)
SWASHPLATE_COUNTERPART = "hybrid-improved"
# the "storage ceiling" diagnostic: the optimised system with this many times its accumulator volume, so
# that storage no longer limits regeneration (what is left is torque, speed and efficiency)
STORAGE_CEILING_FACTOR = 4.0


@dataclass(frozen=True)
class PaperRow:
    id: str
    description: str
    paper: float | tuple[float, float]
    unit: str
    notes: str = ""

    @property
    def cycle(self) -> str:
        """The cycle the row is computed on (from its id)."""
        if self.id.startswith("wltp"):
            return WLTP
        return FULL_JE05 if self.id == "spec_je05_gain_pct" else MIDTOWN


ROWS = (
    PaperRow("baseline_je05_midtown_km_per_l", "Baseline (diesel only) fuel economy, JE05 midtown", 6.14,
             "km/l", "the paper's modelled baseline"),
    PaperRow("improved_je05_midtown_km_per_l", "Improved hybrid model fuel economy, JE05 midtown", 7.63, "km/l",
             "realistic gear strategy, downshift fuelling, motoring only clutched in"),
    PaperRow("improved_je05_midtown_gain_pct", "Improved hybrid model gain vs baseline, JE05 midtown", 24.3,
             "%", "fuel-economy gain, gap in percentage points"),
    PaperRow("improved_je05_midtown_accumulator_mj", "Improved hybrid model: accumulator energy delivered, "
             "JE05 midtown", 1.435, "MJ", "energy delivered by the accumulator while motoring (assumed to be "
             "the quantity the paper reports)"),
    PaperRow("spec_je05_gain_pct", "Specification model (80 cc/rev, 200 bar, 35 l) gain, whole JE05", 28.0, "%",
             "hybrid-initial: the paper's first model, downshifts as soon as braking is requested"),
    PaperRow("spec_je05_midtown_gain_pct", "Specification model (80 cc/rev, 200 bar, 35 l) gain, JE05 midtown",
             28.0, "%", "the same 28 % read on the midtown part: the paper's Figure 7 sweeps behind the "
             "specification are captioned 'over the JE-05 midtown cycle', and its conclusion calls the midtown "
             "result (95.2 %) 'over the JE05 cycle'"),
    PaperRow("optimised_je05_midtown_km_per_l", "Optimised hybrid fuel economy, JE05 midtown", 8.76, "km/l",
             "96 cc/rev, 550 N·m, 420 bar, 250 bar pre-charge, declutched motoring"),
    PaperRow("optimised_je05_midtown_gain_pct", "Optimised hybrid gain vs baseline, JE05 midtown", 43.0, "%", ""),
    PaperRow("optimised_ss_je05_midtown_km_per_l", "Optimised hybrid with stop-start, JE05 midtown", 11.99,
             "km/l", ""),
    PaperRow("optimised_ss_je05_midtown_gain_pct", "Optimised hybrid with stop-start gain, JE05 midtown", 95.2,
             "%", ""),
    PaperRow("wltp_gain_pct", "Optimised hybrid gain vs baseline, WLTP", 24.0, "%",
             "pre-charge re-optimised by a 1-D sweep"),
    PaperRow("wltp_ss_gain_pct", "Optimised hybrid with stop-start gain, WLTP", 29.2, "%",
             "pre-charge re-optimised by a 1-D sweep"),
    PaperRow("swashplate_gain_reduction_pct", "Gain lost with a swashplate pump/motor instead of the DDPM",
             (30.0, 75.0), "%", "(gain_DDPM − gain_swash) / gain_DDPM on JE05 midtown; gap 0 inside the range"),
)

CYCLE_NOTE = (
    "JE05 rows use hhvalid's JE05 STAND-IN (built from the cycle's published statistics: 1829 s, "
    "26.94 km/h mean, 88 km/h max, midtown 644-1409 s), not the official trace, which is not public; "
    "their gaps include the difference between the cycles. WLTP is taken as WLTC class 3b without the "
    "extra-high phase (UN GTR No. 15), 1477 s. Pass the official JE05 table as a CSV to remove the "
    "stand-in."
)

PAPER_ASSUMPTIONS = (
    {"what": "WLTP cycle", "value": WLTP,
     "why": "assumed: the paper names WLTP without its class or phases; class 3b, no extra-high phase"},
    {"what": "accumulator energy row", "value": "energy delivered (motoring)",
     "why": "assumed: the paper's 1.435 MJ is read as the energy the accumulator delivered"},
    {"what": "swashplate counterpart", "value": SWASHPLATE_COUNTERPART,
     "why": "assumed: the swashplate variant is compared with the DDPM system it replaces"},
    {"what": "WLTP pre-charge grid", "value": WLTP_PRECHARGE_BAR + " bar",
     "why": "the paper re-optimised the pre-charge for WLTP; grid chosen here"},
    {"what": "model raster", "value": f"{STEP_S:g} s", "why": "chosen: 10 Hz quasi-static steps"},
)


def gap(model: float, paper: float | tuple[float, float]) -> float:
    """model − paper; for a range, 0 inside it and the distance to the nearer end outside."""
    if isinstance(paper, tuple):
        lo, hi = paper
        return 0.0 if lo <= model <= hi else (model - lo if model < lo else model - hi)
    return model - paper


def _mj(j: float) -> float:
    return float(units.from_si(j, "mj", units.ENERGY))


def paper_runs(vehicle: Vehicle | str = "paper-truck", step_s: float = STEP_S,
               workers: int | None = None,
               progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """All runs behind the table: summaries by name, plus the WLTP pre-charge sweeps."""
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    say = progress or (lambda _msg: None)
    inputs = {cid: sim_inputs(cid, step_s)[1:] for cid in (MIDTOWN, FULL_JE05)}
    runs: dict[str, Any] = {}
    plan = (("baseline_mid", "baseline", False, MIDTOWN), ("improved_mid", "hybrid-improved", False, MIDTOWN),
            ("optimised_mid", "hybrid-optimised", False, MIDTOWN),
            ("optimised_ss_mid", "hybrid-optimised", True, MIDTOWN),
            ("swash_mid", "swashplate", False, MIDTOWN),
            ("counterpart_mid", SWASHPLATE_COUNTERPART, False, MIDTOWN),
            ("initial_mid", "hybrid-initial", False, MIDTOWN),
            ("baseline_full", "baseline", False, FULL_JE05), ("initial_full", "hybrid-initial", False, FULL_JE05))
    for name, variant, ss, cid in plan:
        say(f"{variant}{' + stop-start' if ss else ''} on {cid}")
        runs[name] = predictive_summary(variant_vehicle(veh, variant, ss), *inputs[cid])
    for name, ss in (("optimised_storage_mid", False), ("optimised_ss_storage_mid", True)):
        say(f"storage ceiling{' + stop-start' if ss else ''} on {MIDTOWN}")
        big = variant_vehicle(veh, "hybrid-optimised", ss)
        big = big.with_overrides({"accumulator.volume_m3": STORAGE_CEILING_FACTOR * big.accumulator.volume_m3})
        runs[name] = predictive_summary(big, *inputs[MIDTOWN])
    opt = variant_vehicle(veh, "hybrid-optimised")
    for name, ss in (("wltp", False), ("wltp_ss", True)):
        say(f"WLTP pre-charge sweep{' with stop-start' if ss else ''}")
        runs[name] = run_sweep(WLTP, WLTP_PRECHARGE_BAR, [_l(opt)], [_cc(opt)], vehicle=veh,
                               variant="hybrid-optimised", stop_start=ss, workers=workers, step_s=step_s)
    return runs


def _l(veh: Vehicle) -> float:
    return float(units.from_si(veh.accumulator.volume_m3, "l", units.VOLUME))


def _cc(veh: Vehicle) -> float:
    return float(units.from_si(veh.ddpm.displacement_m3_per_rev, "cc", units.VOLUME))


def _best(df: Any) -> tuple[float, str]:
    """The best gain of a 1-D pre-charge sweep and a note naming its pre-charge."""
    ok = df[np.isfinite(df["economy_gain_pct"])]
    best = ok.loc[ok["economy_gain_pct"].idxmax()]
    pre = float(best["precharge_bar"])
    edge = " (at the edge of the grid: the optimum may lie beyond)" if pre in (ok["precharge_bar"].min(),
                                                                           ok["precharge_bar"].max()) else ""
    return float(best["economy_gain_pct"]), f"best pre-charge {pre:g} bar{edge}"


def model_values(runs: dict[str, Any]) -> tuple[dict[str, float], dict[str, str]]:
    """Row id → model value, and row id → extra note (e.g. the pre-charge the sweep chose)."""
    b_mid, b_full = runs["baseline_mid"]["km_per_l"], runs["baseline_full"]["km_per_l"]

    def gain(name: str, base: float) -> float:
        return economy_gain_pct(runs[name]["km_per_l"], base)

    g_ddpm, g_swash = gain("counterpart_mid", b_mid), gain("swash_mid", b_mid)
    wltp_gain, wltp_pre = _best(runs["wltp"])
    wltp_ss_gain, wltp_ss_pre = _best(runs["wltp_ss"])
    values = {
        "baseline_je05_midtown_km_per_l": b_mid,
        "improved_je05_midtown_km_per_l": runs["improved_mid"]["km_per_l"],
        "improved_je05_midtown_gain_pct": gain("improved_mid", b_mid),
        "improved_je05_midtown_accumulator_mj": _mj(runs["improved_mid"]["acc_delivered_j"]),
        "spec_je05_gain_pct": gain("initial_full", b_full),
        "spec_je05_midtown_gain_pct": gain("initial_mid", b_mid),
        "optimised_je05_midtown_km_per_l": runs["optimised_mid"]["km_per_l"],
        "optimised_je05_midtown_gain_pct": gain("optimised_mid", b_mid),
        "optimised_ss_je05_midtown_km_per_l": runs["optimised_ss_mid"]["km_per_l"],
        "optimised_ss_je05_midtown_gain_pct": gain("optimised_ss_mid", b_mid),
        "wltp_gain_pct": wltp_gain,
        "wltp_ss_gain_pct": wltp_ss_gain,
        "swashplate_gain_reduction_pct": 100.0 * (g_ddpm - g_swash) / g_ddpm,
    }
    notes = {
        "wltp_gain_pct": f"{wltp_pre}; baseline {runs['wltp'].attrs['baseline_km_per_l']:.3f} km/l",
        "wltp_ss_gain_pct": wltp_ss_pre,
        "swashplate_gain_reduction_pct": f"gain DDPM {g_ddpm:.1f} %, swashplate {g_swash:.1f} %",
        "spec_je05_gain_pct": f"baseline {b_full:.3f} km/l over the whole JE05 stand-in",
    }
    return values, notes


def limits(runs: dict[str, Any]) -> list[dict[str, Any]]:
    """Diagnostics beside the table: what the optimised rows reach once storage no longer limits them."""
    b_mid = runs["baseline_mid"]["km_per_l"]
    out = []
    for name, row, what in (("optimised_storage_mid", "optimised_je05_midtown_gain_pct", "optimised"),
                            ("optimised_ss_storage_mid", "optimised_ss_je05_midtown_gain_pct",
                             "optimised with stop-start")):
        s = runs[name]
        out.append({"id": f"{name.removesuffix('_mid')}_je05_midtown_gain_pct", "row": row,
                    "description": f"{what}, accumulator {STORAGE_CEILING_FACTOR:g}× larger (storage not "
                                   "limiting), JE05 midtown",
                    "model": economy_gain_pct(s["km_per_l"], b_mid), "unit": "%",
                    "acc_delivered_mj": _mj(s["acc_delivered_j"]),
                    "friction_brake_mj": _mj(s["friction_brake_energy_j"])})
    return out


def _charge_sustaining_notes(runs: dict[str, Any]) -> str:
    fallbacks = [k for k, s in runs.items() if isinstance(s, dict)
                 and (s.get("charge_sustaining") or {}).get("method") == "equivalent_fuel"]
    return f"; equivalent-fuel correction used for: {', '.join(fallbacks)}" if fallbacks else ""


def assumed_values(veh: Vehicle) -> list[dict[str, str]]:
    """The vehicle file's assumed or tuned values, then the table's own assumptions."""
    out = []
    for dotted, src in sorted(veh.vehicle.sources.items()):
        if src.startswith(("assumed", "chosen")):
            try:
                value = str(veh.get(dotted))
            except Exception:  # a source entry for a parameter the schema no longer has
                value = "?"
            out.append({"what": dotted, "value": value, "why": src})
    return out + [dict(a) for a in PAPER_ASSUMPTIONS]


def paper_table(vehicle: Vehicle | str = "paper-truck", step_s: float = STEP_S, workers: int | None = None,
                progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """``{"schema_version", "rows": [{"id", "description", "paper", "model", "gap", "unit", "notes"}],
    "cycle_note", "assumed"}`` — the paper's modelled numbers beside the model's."""
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    runs = paper_runs(veh, step_s, workers, progress)
    values, extra = model_values(runs)
    stand_in = {cid: load_cycle(cid).stand_in for cid in (MIDTOWN, FULL_JE05, WLTP)}
    rows = []
    for r in ROWS:
        m = float(values[r.id])
        label = "STAND-IN cycle" if stand_in[r.cycle] else ""
        notes = "; ".join(x for x in (label, r.notes, extra.get(r.id, "")) if x)
        rows.append({"id": r.id, "description": r.description,
                     "paper": list(r.paper) if isinstance(r.paper, tuple) else r.paper,
                     "model": m, "gap": gap(m, r.paper), "unit": r.unit, "notes": notes,
                     "cycle": r.cycle, "stand_in": stand_in[r.cycle]})
    note = CYCLE_NOTE + _charge_sustaining_notes(runs)
    return {"schema_version": SCHEMA_VERSION, "source": PAPER, "vehicle": veh.vehicle.id, "rows": rows,
            "limits": limits(runs), "cycle_note": note, "assumed": assumed_values(veh)}
