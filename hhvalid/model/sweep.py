"""Parameter sweeps (the paper's Figure 7): fuel saving vs pre-charge, volume and displacement.

Every configuration is a charge-sustaining predictive run (it starts and ends at the same stored
energy, see :func:`hhvalid.model.simulate_charge_sustaining`) compared with the model's own
baseline on the same cycle. Configurations run in local processes by default, chunked so that
each worker builds the vehicle once and reuses the compiled core loop (numba, cached, and inherited
by forked workers from the parent, which runs the baseline first); with ``scheduler="tcp://host:port"``
(or a ``dask.distributed.Client``) the chunks go to a Dask cluster instead.

``parse_range`` reads the command-line grammar: ``a:b:step`` includes both ends, ``a,b,c`` is a list.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from hhvalid import units
from hhvalid.cycles import DriveCycle, load_cycle, resample
from hhvalid.errors import HhvalidError
from hhvalid.model import apply_variant, pressure_limits_pa, simulate_charge_sustaining
from hhvalid.model.simulate import SimSummary
from hhvalid.stats.comparison import relative_change_pct
from hhvalid.vehicle import Vehicle, load_vehicle

STEP_S = 0.1          # model raster of predictive runs [s] (10 Hz)
SCHEMA_VERSION = 1
SWEEP_COLUMNS = ("precharge_bar", "volume_l", "displacement_cc")


def parse_range(text: str | Sequence[float], *, name: str = "range") -> list[float]:
    """``"150:300:10"`` → [150, 160, …, 300] (both ends included); ``"60,80,96"`` → [60, 80, 96].

    A single number is a one-element list. Both ends are always included: when the step does not
    divide the span, ``b`` is appended (``150:300:40`` → 150, 190, 230, 270, 300), as the CLI does.
    """
    if not isinstance(text, str):
        return [float(x) for x in text]
    s = text.strip()

    def num(tok: str) -> float:
        try:
            x = float(tok)
        except ValueError:
            raise HhvalidError(f"{tok.strip()!r} is not a number", field=name,
                               hint="use a:b:step (both ends included) or a list a,b,c") from None
        if not math.isfinite(x):
            raise HhvalidError(f"{tok.strip()!r} is not a finite number", field=name)
        return x

    if ":" in s:
        parts = s.split(":")
        if len(parts) != 3:
            raise HhvalidError(f"{text!r} is not a:b:step", field=name, hint="e.g. 150:300:10")
        a, b, step = (num(p) for p in parts)
        if step <= 0 or b < a:
            raise HhvalidError(f"{text!r}: need step > 0 and b ≥ a", field=name, hint="e.g. 150:300:10")
        n = int(math.floor((b - a) / step + 1e-9))
        values = [round(a + i * step, 12) for i in range(n + 1)]
        if abs(values[-1] - b) > 1e-9 * max(step, abs(b)):
            values.append(b)
        return values
    if not s:
        raise HhvalidError("empty", field=name, hint="use a:b:step or a list a,b,c")
    return [num(p) for p in s.split(",") if p.strip()]


# ----------------------------------------------------------------------------- predictive runs

def sim_inputs(cycle: DriveCycle | str, step_s: float = STEP_S) -> tuple[DriveCycle, np.ndarray, np.ndarray]:
    """The cycle (loaded if an id or CSV) and its time/speed on the model raster."""
    c = load_cycle(cycle) if isinstance(cycle, str) else cycle
    r = resample(c, step_s)
    return c, np.asarray(r.time_s), np.asarray(r.speed_m_per_s)


def variant_vehicle(vehicle: Vehicle | str, variant: str, stop_start: bool = False) -> Vehicle:
    """``vehicle`` (an id, a TOML path or a :class:`Vehicle`) with a variant preset applied."""

    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    return apply_variant(veh, variant, stop_start=stop_start)


def predictive_summary(veh: Vehicle, time_s: np.ndarray, speed_m_per_s: np.ndarray) -> SimSummary:
    """Summary of a charge-sustaining run (a baseline vehicle has nothing to sustain: one plain run)."""

    return simulate_charge_sustaining(veh, time_s, speed_m_per_s, with_series=False).summary


def fuel_saving_pct(fuel_kg: float, baseline_fuel_kg: float) -> float:
    """Fuel saved relative to the baseline [%] (the quantity of the paper's Figure 7)."""
    return 100.0 * (1.0 - fuel_kg / baseline_fuel_kg)


def economy_gain_pct(km_per_l: float, baseline_km_per_l: float) -> float:
    """Fuel-economy improvement relative to the baseline [%] (the paper's +24.3 %, +43 %)."""
    return relative_change_pct(km_per_l, baseline_km_per_l)  # type: ignore[return-value]


# ----------------------------------------------------------------------------- the sweep

@dataclass(frozen=True)
class _Task:
    """One chunk of configurations: picklable (vehicle as JSON-able dict, cycle as arrays)."""

    vehicle: dict[str, Any]
    variant: str
    stop_start: bool
    time_s: np.ndarray
    speed_m_per_s: np.ndarray
    configs: tuple[tuple[float, float, float], ...]


def _overrides(precharge_bar: float, volume_l: float, displacement_cc: float) -> dict[str, float | None]:
    # a design: its controller is calibrated for its own pre-charge (controller_precharge_pa unset)
    return {
        "accumulator.precharge_pa": float(units.to_si(precharge_bar, "bar", units.PRESSURE)),
        "accumulator.controller_precharge_pa": None,
        "accumulator.volume_m3": float(units.to_si(volume_l, "l", units.VOLUME)),
        "ddpm.displacement_m3_per_rev": float(units.to_si(displacement_cc, "cc", units.VOLUME)),
    }


def _run_chunk(task: _Task) -> list[dict[str, Any]]:
    """Worker: the variant applied once, then one charge-sustaining run per configuration."""
    base = variant_vehicle(Vehicle.model_validate(task.vehicle), task.variant, task.stop_start)
    rows = []
    for pre, vol, disp in task.configs:
        row: dict[str, Any] = {"precharge_bar": pre, "volume_l": vol, "displacement_cc": disp}
        try:
            veh = base.with_overrides(_overrides(pre, vol, disp))
            _check_pressure_window(veh)
            s = predictive_summary(veh, task.time_s, task.speed_m_per_s)
        except HhvalidError as exc:      # an infeasible configuration (e.g. pre-charge ≥ p_max)
            row["error"] = exc.one_line()
            rows.append(row)
            continue
        row.update(_row_values(s))
        rows.append(row)
    return rows


def _check_pressure_window(veh: Vehicle) -> None:

    p_min, p_max = pressure_limits_pa(veh)
    if p_min >= p_max:
        bar = float(units.from_si(1.0, "bar", units.PRESSURE))
        raise HhvalidError(f"p_min {p_min * bar:.0f} bar (= {veh.accumulator.p_min_factor:g} × pre-charge) ≥ "
                           f"p_max {p_max * bar:.0f} bar: no usable pressure range",
                           field="accumulator.precharge_pa", hint="lower the pre-charge or raise p_max")


def _row_values(s: SimSummary) -> dict[str, Any]:
    cs = s.charge_sustaining
    return {
        "fuel_kg": s.fuel_kg, "fuel_l": s.fuel_l, "km_per_l": s.km_per_l,
        "acc_delivered_j": s.acc_delivered_j, "acc_absorbed_j": s.acc_absorbed_j,
        "cs_method": cs.method if cs else "", "cs_converged": cs.converged if cs else True,
        "trace_miss_s": s.trace_miss.duration_s,
        "error": "",
    }


def _chunks(configs: list[tuple[float, float, float]], n: int) -> list[tuple[tuple[float, float, float], ...]]:
    # interleave so every chunk holds a mix of cheap and costly configurations
    return [tuple(configs[i::n]) for i in range(n) if configs[i::n]]


def _default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)


def run_sweep(cycle: DriveCycle | str, precharge_bar: Sequence[float] | str,
              volume_l: Sequence[float] | str, displacement_cc: Sequence[float] | str,
              vehicle: Vehicle | str = "paper-truck", variant: str = "hybrid-initial",
              scheduler: Any = None, *, stop_start: bool = False, workers: int | None = None,
              step_s: float = STEP_S, connect_timeout_s: float = 10.0) -> pd.DataFrame:
    """Fuel saving vs baseline for every (pre-charge [bar], volume [l], displacement [cc/rev]).

    Each configuration is a design whose controller is set up for its own pre-charge (p_min =
    p_min_factor × the swept pre-charge), not the stated truck with nitrogen lost.

    Parameters
    ----------
    cycle : a cycle id, a CSV path or a :class:`DriveCycle`.
    precharge_bar, volume_l, displacement_cc : values, or strings in the :func:`parse_range` grammar.
    vehicle, variant : the vehicle (id, TOML path or object) and the variant preset swept.
    scheduler : None for local processes; a Dask scheduler address ``"tcp://…"`` or a Client.
    workers : local processes (default: the CPUs available; 1 runs in this process).
    step_s : model raster [s].
    connect_timeout_s : how long to try reaching a Dask scheduler given by address [s].

    Returns
    -------
    DataFrame, one row per configuration: the three parameters, ``fuel_saving_pct`` and
    ``economy_gain_pct`` vs the baseline on the same cycle, ``km_per_l``, ``fuel_kg``, ``fuel_l``,
    accumulator energy delivered/absorbed [J], the charge-sustaining method, ``error`` (non-empty for
    an infeasible configuration). ``df.attrs`` holds the baseline and the cycle.
    """
    pre = parse_range(precharge_bar, name="precharge_bar")
    vol = parse_range(volume_l, name="volume_l")
    disp = parse_range(displacement_cc, name="displacement_cc")
    cyc, t, v = sim_inputs(cycle, step_s)
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    # the baseline runs here first: it also compiles (or loads) the core loop before workers fork
    baseline = predictive_summary(variant_vehicle(veh, "baseline"), t, v)
    configs = [(p, vl, d) for d in disp for vl in vol for p in pre]
    n = workers or _default_workers()
    # local: one chunk per process; Dask: a few chunks per worker for balance across the cluster
    tasks = [_Task(veh.model_dump(), variant, stop_start, t, v, ch)
             for ch in _chunks(configs, min(len(configs), n if scheduler is None else 4 * n))]
    rows = _execute(tasks, scheduler, n, connect_timeout_s)
    df = pd.DataFrame(rows)
    ok = df["error"].eq("") if "error" in df else pd.Series(True, index=df.index)
    df["fuel_saving_pct"] = np.where(ok, fuel_saving_pct(df.get("fuel_kg", np.nan), baseline.fuel_kg), np.nan)
    df["economy_gain_pct"] = np.where(ok, economy_gain_pct(df.get("km_per_l", np.nan), baseline.km_per_l),
                                      np.nan)
    df = df.sort_values(list(SWEEP_COLUMNS[::-1])).reset_index(drop=True)
    df.attrs.update({"cycle": cyc.id, "stand_in": cyc.stand_in, "variant": variant,
                     "stop_start": stop_start, "vehicle": veh.vehicle.id,
                     "baseline_km_per_l": baseline.km_per_l, "baseline_fuel_kg": baseline.fuel_kg})
    return df


def _execute(tasks: list[_Task], scheduler: Any, workers: int, timeout_s: float) -> list[dict[str, Any]]:
    if scheduler is not None:
        return _execute_dask(tasks, scheduler, timeout_s)
    if workers <= 1 or len(tasks) <= 1:
        return [row for task in tasks for row in _run_chunk(task)]
    # fork (where available) hands the workers the parent's compiled core loop: no compile, no cache load
    ctx = multiprocessing.get_context("fork") if "fork" in multiprocessing.get_all_start_methods() else None
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks)), mp_context=ctx) as pool:
        return [row for rows in pool.map(_run_chunk, tasks) for row in rows]


def _execute_dask(tasks: list[_Task], scheduler: Any, timeout_s: float) -> list[dict[str, Any]]:
    from dask.distributed import Client

    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler, timeout=f"{timeout_s}s") if own else scheduler
    except OSError as exc:
        raise HhvalidError(f"cannot reach the Dask scheduler {scheduler!r}: {exc}", field="scheduler",
                           hint="start one (dask scheduler) or omit --scheduler to use local processes") from None
    try:
        futures = client.map(_run_chunk, tasks, pure=False)
        return [row for rows in client.gather(futures) for row in rows]
    finally:
        if own:
            client.close()
