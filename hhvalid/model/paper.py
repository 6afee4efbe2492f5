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
the gaps on JE05 rows mix model error with cycle difference; the table says so on each row and in
``cycle_note``, and lists every assumed value in ``assumed``. ``je05=`` (``hhvalid paper --cycle FILE``)
takes the official trace instead; its midtown part is then the window 644-1409 s.

``explain=True`` (``hhvalid paper --explain``) adds, for every predictive row, the decomposition of its
run and of the run it is compared with (:mod:`hhvalid.model.decompose`: fuel by phase, engine-off time
and distance, accumulator energy, friction-braked energy by reason, pressures at braking start and stop
end), and what the paper's own numbers imply for that row.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hhvalid import units
from hhvalid.cycles import DriveCycle, load_cycle, window
from hhvalid.model import accumulator
from hhvalid.model.charge import simulate_charge_sustaining
from hhvalid.model.decompose import PHASES, decompose
from hhvalid.model.simulate import SimSummary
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
# a near-isothermal gas: τ two orders below a braking's 10-20 s (a foam regenerator's limit, docs/physics.md §1.6)
ISOTHERMAL_TAU_S = 0.2
# what-if runs on JE05 midtown (name, variant, stop-start, overrides, row, description): which limit binds
DIAGNOSTICS = (
    ("optimised_150bar_mid", "hybrid-optimised", False,
     {"accumulator.precharge_pa": 150.0e5, "accumulator.controller_precharge_pa": None},
     "optimised_je05_midtown_gain_pct", "optimised at 150 bar pre-charge instead of 250 (the model's storage optimum)"),
    ("optimised_isothermal_mid", "hybrid-optimised", False, {"accumulator.tau_s": ISOTHERMAL_TAU_S},
     "optimised_je05_midtown_gain_pct", "optimised, near-isothermal gas (more energy per fill)"),
    ("optimised_isothermal_150bar_mid", "hybrid-optimised", False,
     {"accumulator.tau_s": ISOTHERMAL_TAU_S, "accumulator.precharge_pa": 150.0e5,
      "accumulator.controller_precharge_pa": None},
     "optimised_je05_midtown_gain_pct", "optimised, near-isothermal gas, 150 bar pre-charge"),
    ("improved_isothermal_mid", "hybrid-improved", False, {"accumulator.tau_s": ISOTHERMAL_TAU_S},
     "improved_je05_midtown_gain_pct", "the validated improved model with the same near-isothermal gas"),
)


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

MIDTOWN_WINDOW_S = (644.0, 1409.0)   # the paper's 'midtown' part of JE05
STAND_IN_NOTE = ("STAND-IN trace, not the official JE05: built by hhvalid/data/cycles/make_je05_standin.py to "
                 "JE05's published statistics (1829 s, mean 26.94 km/h, max 88 km/h; midtown 644-1409 s "
                 "stop-and-go, accelerations <= 1 m/s^2); `hhvalid paper --cycle FILE` takes the official trace")
CYCLE_NOTE = (
    "JE05 rows use hhvalid's JE05 STAND-IN, not the official trace, which is not public: it is built "
    "deterministically (fixed seed) to the cycle's published statistics — duration 1829 s, mean 26.94 km/h, "
    "maximum 88 km/h — and the paper's midtown part 644-1409 s (stop-and-go, starting and ending at rest; "
    "the stand-in's has 15 stops, mean 13.4 km/h, max 45 km/h), accelerations those of a laden 6.6 t truck "
    "(<= 1 m/s^2); the stop pattern and speed profile are the stand-in's own, so every JE05 gap includes the "
    "difference between the cycles. WLTP is taken as WLTC class 3b without the extra-high phase "
    "(UN GTR No. 15), 1477 s. `hhvalid paper --cycle FILE` (a CSV with time_s,speed_kmh) takes the official "
    "JE05 trace; midtown is then its 644-1409 s window."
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


def je05_cycles(je05: DriveCycle | str | None = None) -> dict[str, DriveCycle]:
    """The JE05 cycles of the table: the built-in stand-in, or ``je05`` (an id or CSV) and its midtown window."""
    if je05 is None:
        return {MIDTOWN: load_cycle(MIDTOWN), FULL_JE05: load_cycle(FULL_JE05)}
    full = load_cycle(je05) if isinstance(je05, str) else je05
    return {MIDTOWN: window(full, *MIDTOWN_WINDOW_S), FULL_JE05: full}


def paper_runs(vehicle: Vehicle | str = "paper-truck", step_s: float = STEP_S,
               workers: int | None = None,
               progress: Callable[[str], None] | None = None,
               je05: DriveCycle | str | None = None) -> dict[str, Any]:
    """All runs behind the table: summaries by name, plus the WLTP pre-charge sweeps."""
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    say = progress or (lambda _msg: None)
    inputs = {cid: sim_inputs(c, step_s)[1:] for cid, c in je05_cycles(je05).items()}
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
    for name, variant, ss, overrides, _row, what in DIAGNOSTICS:
        say(f"{what} on {MIDTOWN}")
        runs[name] = predictive_summary(variant_vehicle(veh, variant, ss).with_overrides(overrides), *inputs[MIDTOWN])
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
    b_mid, b_full = runs["baseline_mid"].km_per_l, runs["baseline_full"].km_per_l

    def gain(name: str, base: float) -> float:
        return economy_gain_pct(runs[name].km_per_l, base)

    g_ddpm, g_swash = gain("counterpart_mid", b_mid), gain("swash_mid", b_mid)
    wltp_gain, wltp_pre = _best(runs["wltp"])
    wltp_ss_gain, wltp_ss_pre = _best(runs["wltp_ss"])
    values = {
        "baseline_je05_midtown_km_per_l": b_mid,
        "improved_je05_midtown_km_per_l": runs["improved_mid"].km_per_l,
        "improved_je05_midtown_gain_pct": gain("improved_mid", b_mid),
        "improved_je05_midtown_accumulator_mj": _mj(runs["improved_mid"].acc_delivered_j),
        "spec_je05_gain_pct": gain("initial_full", b_full),
        "spec_je05_midtown_gain_pct": gain("initial_mid", b_mid),
        "optimised_je05_midtown_km_per_l": runs["optimised_mid"].km_per_l,
        "optimised_je05_midtown_gain_pct": gain("optimised_mid", b_mid),
        "optimised_ss_je05_midtown_km_per_l": runs["optimised_ss_mid"].km_per_l,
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
        # which side of the DDPM the paper booked its accumulator energy on is not stated
        "improved_je05_midtown_accumulator_mj": f"{_mj(runs['improved_mid'].pm_shaft_delivered_j):.3f} MJ at "
                                                "the DDPM shaft (after its motoring losses)",
    }
    return values, notes


def limits(runs: dict[str, Any]) -> list[dict[str, Any]]:
    """Diagnostics beside the table: what the optimised rows reach once storage no longer limits them."""
    b_mid = runs["baseline_mid"].km_per_l
    out = []
    for name, row, what in (("optimised_storage_mid", "optimised_je05_midtown_gain_pct", "optimised"),
                            ("optimised_ss_storage_mid", "optimised_ss_je05_midtown_gain_pct",
                             "optimised with stop-start")):
        s = runs[name]
        out.append({"id": f"{name.removesuffix('_mid')}_je05_midtown_gain_pct", "row": row,
                    "description": f"{what}, accumulator {STORAGE_CEILING_FACTOR:g}× larger (storage not "
                                   "limiting), JE05 midtown",
                    "model": economy_gain_pct(s.km_per_l, b_mid), "unit": "%",
                    "acc_delivered_mj": _mj(s.acc_delivered_j),
                    "friction_brake_mj": _mj(s.friction_brake_energy_j)})
    for name, _variant, _ss, _ov, row, what in DIAGNOSTICS:
        s = runs[name]
        out.append({"id": f"{name.removesuffix('_mid')}_je05_midtown_gain_pct", "row": row,
                    "description": f"{what}, JE05 midtown", "model": economy_gain_pct(s.km_per_l, b_mid),
                    "unit": "%", "km_per_l": s.km_per_l, "acc_delivered_mj": _mj(s.acc_delivered_j),
                    "friction_brake_mj": _mj(s.friction_brake_energy_j)})
    return out


def _charge_sustaining_notes(runs: dict[str, Any]) -> str:
    fallbacks = [k for k, s in runs.items() if isinstance(s, SimSummary)
                 and s.charge_sustaining is not None and s.charge_sustaining.method == "equivalent_fuel"]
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
                progress: Callable[[str], None] | None = None, *, explain: bool = False,
                je05: DriveCycle | str | None = None) -> dict[str, Any]:
    """``{"schema_version", "rows": [{"id", "description", "paper", "model", "gap", "unit", "notes"}],
    "cycle_note", "assumed"}`` — the paper's modelled numbers beside the model's; with ``explain``,
    ``"explain"``: the decomposition of every predictive row (:func:`explain_rows`)."""
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    runs = paper_runs(veh, step_s, workers, progress, je05)
    values, extra = model_values(runs)
    cycles = {**je05_cycles(je05), WLTP: load_cycle(WLTP)}
    stand_in = {cid: c.stand_in for cid, c in cycles.items()}
    rows = []
    for r in ROWS:
        m = float(values[r.id])
        label = STAND_IN_NOTE if stand_in[r.cycle] else ""
        notes = "; ".join(x for x in (label, r.notes, extra.get(r.id, "")) if x)
        rows.append({"id": r.id, "description": r.description,
                     "paper": list(r.paper) if isinstance(r.paper, tuple) else r.paper,
                     "model": m, "gap": gap(m, r.paper), "unit": r.unit, "notes": notes,
                     "cycle": r.cycle, "stand_in": stand_in[r.cycle]})
    note = CYCLE_NOTE + _charge_sustaining_notes(runs)
    table = {"schema_version": SCHEMA_VERSION, "source": PAPER, "vehicle": veh.vehicle.id, "rows": rows,
             "limits": limits(runs), "cycle_note": note if je05 is None else _official_note(cycles),
             "assumed": assumed_values(veh)}
    if explain:
        table["explain"] = explain_rows(veh, runs, cycles, step_s, progress)
    return table


def _official_note(cycles: dict[str, DriveCycle]) -> str:
    full = cycles[FULL_JE05]
    return (f"JE05 rows run on {full.id!r} ({full.duration_s:g} s) given with --cycle, midtown its "
            f"{MIDTOWN_WINDOW_S[0]:g}-{MIDTOWN_WINDOW_S[1]:g} s window")


# ----------------------------------------------------------------------------- --explain

# (row, run, reference run, what the paper's numbers fix): each run is re-simulated with its series
EXPLAINED = (
    ("optimised_je05_midtown_gain_pct", "optimised_mid", "baseline_mid"),
    ("optimised_ss_je05_midtown_gain_pct", "optimised_ss_mid", "optimised_mid"),
    ("wltp_gain_pct", "wltp_opt", "baseline_wltp"),
    ("wltp_ss_gain_pct", "wltp_ss_opt", "wltp_opt"),
    ("spec_je05_gain_pct", "initial_full", "baseline_full"),
    ("spec_je05_midtown_gain_pct", "initial_mid", "baseline_mid"),
)
_RUN_SPECS = {  # run → (variant, stop-start, cycle); the WLTP runs take the sweep's best pre-charge
    "baseline_mid": ("baseline", False, MIDTOWN), "optimised_mid": ("hybrid-optimised", False, MIDTOWN),
    "optimised_ss_mid": ("hybrid-optimised", True, MIDTOWN), "initial_mid": ("hybrid-initial", False, MIDTOWN),
    "baseline_full": ("baseline", False, FULL_JE05), "initial_full": ("hybrid-initial", False, FULL_JE05),
    "baseline_wltp": ("baseline", False, WLTP), "wltp_opt": ("hybrid-optimised", False, WLTP),
    "wltp_ss_opt": ("hybrid-optimised", True, WLTP),
}


def _bar(pa: float) -> float:
    return float(units.from_si(pa, "bar", units.PRESSURE))


def _kj(j: float) -> float:
    return j / 1e3


def decomposition_in_user_units(veh: Vehicle, d: dict[str, Any], s: SimSummary) -> dict[str, Any]:
    """A :func:`hhvalid.model.decompose.decompose` result in g, s, km, MJ, kJ and bar."""
    off = d["engine_off"]
    out: dict[str, Any] = {
        "km_per_l": float(s.km_per_l),
        "fuel_g": (d["fuel_kg"] + d.get("charge_correction_kg", 0.0)) / units.G,
        "fuel_by_phase_g": {k: x / units.G for k, x in d["fuel_by_phase_kg"].items()},
        "charge_correction_g": d.get("charge_correction_kg", 0.0) / units.G,
        "n_restarts": d.get("n_restarts", 0),
        "restart_fuel_g": d.get("n_restarts", 0) * veh.engine.restart_fuel_g,
        "standstill_s": off["standstill_s"], "engine_off_standstill_s": off["off_standstill_s"],
        "engine_off_moving_s": off["off_moving_s"],
        "engine_off_km": float(units.from_si(off["off_distance_m"], "km", units.LENGTH)),
        "friction_braked_kj": {k.removesuffix("_j"): _kj(x) for k, x in d["friction_braking"].items()},
    }
    if "accumulator" in d:
        a = d["accumulator"]
        p_min, p_max = (_bar(x) for x in accumulator.pressure_limits_pa(veh))
        out["accumulator"] = {"in_mj": _mj(a["in_j"]), "out_mj": _mj(a["out_j"]),
                              "leakage_kj": _kj(a["leakage_j"]), "thermal_loss_kj": _kj(a["thermal_loss_j"]),
                              "stored_change_kj": _kj(a["stored_change_j"]), "closure_kj": _kj(a["closure_j"]),
                              "p_min_bar": p_min, "p_max_bar": p_max,
                              "precharge_bar": _bar(veh.accumulator.precharge_pa)}
        out["stop_end_pressure_bar"] = [_bar(x) for x in d["stop_end_pressure_pa"]]
        out["braking_start_pressure_bar"] = [_bar(x) for x in d["braking_start_pressure_pa"]]
        out["brakings_to_stop_kj"] = [{k.removesuffix("_j"): _kj(x) for k, x in b.items()}
                                      for b in d["brakings_to_stop"]]
    return out


def paper_implies(row_id: str) -> dict[str, Any]:
    """What the paper's own numbers fix for a row: the fuel its gain removes from the reference run."""
    ratio = {r.id: r.paper for r in ROWS if isinstance(r.paper, float)}
    opt, opt_ss = ratio["optimised_je05_midtown_km_per_l"], ratio["optimised_ss_je05_midtown_km_per_l"]
    if row_id == "optimised_ss_je05_midtown_gain_pct":
        return {"removed_pct_of_reference_fuel": 100.0 * (1.0 - opt / opt_ss),
                "from": f"{opt} -> {opt_ss} km/l: stop-start's share of the optimised truck's fuel"}
    if row_id == "wltp_ss_gain_pct":
        g, g_ss = ratio["wltp_gain_pct"], ratio["wltp_ss_gain_pct"]
        return {"removed_pct_of_reference_fuel": 100.0 * (1.0 - (1 + g / 100) / (1 + g_ss / 100)),
                "from": f"+{g:g} % -> +{g_ss:g} %: stop-start's share of the optimised truck's WLTP fuel"}
    g = ratio[row_id]
    return {"removed_pct_of_reference_fuel": 100.0 * (1.0 - 1.0 / (1.0 + g / 100.0)),
            "from": f"+{g:g} % fuel economy = this share of the baseline's fuel saved"}


def reading(row_id: str, run: dict[str, Any], ref: dict[str, Any], implied: dict[str, Any]) -> list[str]:
    """Plain statements the decomposition supports for one row (numbers, no judgement beyond them)."""
    saved = {k: ref["fuel_by_phase_g"][k] - run["fuel_by_phase_g"][k] for k in PHASES}
    removed = 100.0 * (1.0 - run["fuel_g"] / ref["fuel_g"])
    lines = [f"the model removes {removed:.1f} % of the reference run's fuel, the paper "
             f"{implied['removed_pct_of_reference_fuel']:.1f} %; by phase [g]: "
             + ", ".join(f"{k} {v:+.1f}" for k, v in saved.items())]
    idle = 100.0 * ref["fuel_by_phase_g"]["standstill"] / ref["fuel_g"]
    if "_ss_" in row_id:
        lines.append(f"all standstill fuel is {idle:.1f} % of the reference: idle-off alone cannot remove more; "
                     f"engine off {run['engine_off_moving_s']:.0f} s while moving ({run['engine_off_km']:.2f} km), "
                     f"{run['n_restarts']} restarts ({run['restart_fuel_g']:.1f} g)")
    fb = run["friction_braked_kj"]
    if fb["total"] > 0:
        lines.append(f"friction brakes still take {fb['total']:.0f} kJ: {fb['full']:.0f} with the accumulator "
                     f"full, {fb['shift']:.0f} in shift windows, {fb['slow']:.0f} below the regeneration speed, "
                     f"{fb['torque_limit']:.0f} beyond the DDPM's torque/power")
    acc = run.get("accumulator")
    if acc:
        starts, ends = run["braking_start_pressure_bar"], run["stop_end_pressure_bar"]
        # within 5 bar: a full store cools by a few bar over a stop (τ of minutes), an empty one is trimmed to p_min
        at_min = sum(p <= acc["p_min_bar"] + 5.0 for p in starts)
        full = sum(p >= acc["p_max_bar"] - 5.0 for p in ends)
        lines.append(f"{at_min} of {len(starts)} brakings to a stop begin at p_min ({acc['p_min_bar']:.0f} bar: the "
                     f"controller has emptied the store), {full} of {len(ends)} stops end at p_max "
                     f"({acc['p_max_bar']:.0f} bar: the store filled before the truck stopped); "
                     f"{acc['out_mj']:.2f} MJ delivered")
        ev = run["brakings_to_stop_kj"]
        capped = [b for b in ev if b["friction"] > 0.1 * b["wheel"]]
        if ev:
            fill = max(b["absorbed"] for b in ev)
            lines.append(f"the largest fill took {fill:.0f} kJ at the port; {len(capped)} of {len(ev)} brakings to a "
                         f"stop leave over 10 % to the friction brakes, asking "
                         f"{min((b['wheel'] for b in capped), default=0):.0f}-"
                         f"{max((b['wheel'] for b in capped), default=0):.0f} kJ at the wheels")
    return lines


def explain_rows(veh: Vehicle, runs: dict[str, Any], cycles: dict[str, DriveCycle], step_s: float = STEP_S,
                 progress: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """The decomposition of every predictive row (its run and its reference run, re-simulated with series)."""
    say = progress or (lambda _msg: None)
    best_pre = {"wltp_opt": _best_precharge_pa(runs["wltp"]), "wltp_ss_opt": _best_precharge_pa(runs["wltp_ss"])}
    cache: dict[str, dict[str, Any]] = {}

    def run(name: str) -> dict[str, Any]:
        if name not in cache:
            variant, ss, cid = _RUN_SPECS[name]
            say(f"decomposing {variant}{' + stop-start' if ss else ''} on {cid}")
            v = variant_vehicle(veh, variant, ss)
            if name in best_pre:
                v = v.with_overrides({"accumulator.precharge_pa": best_pre[name],
                                      "accumulator.controller_precharge_pa": None})
            _, t, spd = sim_inputs(cycles[cid], step_s)
            res = simulate_charge_sustaining(v, t, spd, with_series=True)
            assert res.series is not None
            cache[name] = decomposition_in_user_units(v, decompose(v, res.series, res.summary), res.summary)
        return cache[name]

    out = []
    for row_id, name, ref in EXPLAINED:
        implied = paper_implies(row_id)
        r, b = run(name), run(ref)
        out.append({"row": row_id, "run": name, "reference": ref, "cycle": _RUN_SPECS[name][2],
                    "model": r, "reference_model": b, "paper_implies": implied,
                    "reading": reading(row_id, r, b, implied)})
    return out


def _best_precharge_pa(df: Any) -> float:
    ok = df[np.isfinite(df["economy_gain_pct"])]
    return float(units.to_si(float(ok.loc[ok["economy_gain_pct"].idxmax(), "precharge_bar"]), "bar", units.PRESSURE))
