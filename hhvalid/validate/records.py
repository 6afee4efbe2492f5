"""The typed records of a validation (frozen), and ``validation.json`` written from them.

Each comparison test vs model is a :class:`~hhvalid.stats.comparison.VV20`, which alone computes E, u_val
and "resolved"; the records add what is reported beside it. ``to_json()`` gives the keys documented in
:mod:`hhvalid.validate` (``schema_version`` 1), in their order; a block that is not available is absent.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hhvalid import units as u
from hhvalid.stats.comparison import K_COVERAGE, VV20, relative_change_pct
from hhvalid.validate.cooling import CoolingFit
from hhvalid.validate.energy import PrechargeCheck

CORRECTED_NOTE = "corrected to zero net change in stored energy (SAE J2711 style)"
ACCUMULATOR_NOTE = "energy delivered by the accumulator (motoring), mean per hybrid cycle"
CLOSURE_NOTE = "(absorbed − delivered − Δstored)/absorbed: heat loss, leakage, flow error"


def _pct(value: float, reference: float) -> float:
    """100·(value/reference − 1) [%], NaN without a positive reference."""
    return float(relative_change_pct(value, reference)) if reference > 0 else float("nan")


@dataclass(frozen=True)
class CorrectedEconomy:
    """Fuel economy test vs model corrected to zero net stored-energy change (SAE J2711 style) [km/l]."""

    test_km_per_l: float
    model_km_per_l: float

    @property
    def error_pct(self) -> float:
        return float(relative_change_pct(self.model_km_per_l, self.test_km_per_l))


@dataclass(frozen=True)
class CycleCorrected:
    """One hybrid cycle's corrected economy [km/l] with the stored-energy changes and fuels behind it."""

    test_km_per_l: float
    model_km_per_l: float
    test_stored_change_j: float
    model_stored_change_j: float
    test_fuel_kg: float
    model_fuel_kg: float

    @property
    def error_pct(self) -> float:
        return float(relative_change_pct(self.model_km_per_l, self.test_km_per_l))

    def to_json(self) -> dict[str, Any]:
        return {"test_km_per_l": self.test_km_per_l, "model_km_per_l": self.model_km_per_l,
                "error_pct": self.error_pct, "test_stored_change_j": self.test_stored_change_j,
                "model_stored_change_j": self.model_stored_change_j, "test_fuel_kg": self.test_fuel_kg,
                "model_fuel_kg": self.model_fuel_kg}


@dataclass(frozen=True)
class CycleAccumulator:
    """Accumulator energy of one hybrid cycle: ``delivered`` is the V&V 20 comparison [J]."""

    method: str
    delivered: VV20
    test_absorbed_j: float
    model_absorbed_j: float
    test_closure_pct: float
    model_closure_pct: float

    def to_json(self) -> dict[str, Any]:
        d = self.delivered
        return {"method": self.method, "test_delivered_j": d.d, "model_delivered_j": d.s,
                "test_absorbed_j": self.test_absorbed_j, "model_absorbed_j": self.model_absorbed_j,
                "u_D_j": d.u_d, "u_input_j": d.u_input, "u_num_j": d.u_num,
                "test_closure_pct": self.test_closure_pct, "model_closure_pct": self.model_closure_pct}


def _economy_json(fe: VV20) -> dict[str, Any]:
    return {"test_km_per_l": fe.d, "model_km_per_l": fe.s, "error_pct": fe.e}


def _parts_json(fe: VV20) -> dict[str, Any]:
    return {"u_D_pct": fe.u_d, "u_input_pct": fe.u_input, "u_num_pct": fe.u_num}


@dataclass(frozen=True)
class CycleRecord:
    """One cycle, test vs model. ``fuel_economy``: S, D in km/l, uncertainties in % of D (relative)."""

    key: str
    session: str
    cycle: int
    distance_m: float
    test_fuel_kg: float
    model_fuel_kg: float
    fuel_economy: VV20
    model_downshifts: int
    trace_miss_s: float
    j2951: dict[str, float]
    test_downshifts: int | None = None
    corrected: CycleCorrected | None = None
    accumulator: CycleAccumulator | None = None

    @property
    def test_km_per_l(self) -> float:
        return self.fuel_economy.d

    @property
    def model_km_per_l(self) -> float:
        return self.fuel_economy.s

    def to_json(self) -> dict[str, Any]:
        fe = self.fuel_economy
        out: dict[str, Any] = {"key": self.key, "session": self.session, "cycle": self.cycle,
                               "distance_m": self.distance_m, "test_fuel_kg": self.test_fuel_kg,
                               "model_fuel_kg": self.model_fuel_kg, **_economy_json(fe), **_parts_json(fe),
                               "model_downshifts": self.model_downshifts, "trace_miss_s": self.trace_miss_s,
                               "j2951": dict(self.j2951), "u_val_pct": fe.u_val, "resolved": fe.resolved}
        if self.test_downshifts is not None:
            out["test_downshifts"] = self.test_downshifts
        if self.corrected is not None:
            out["corrected"] = self.corrected.to_json()
        if self.accumulator is not None:
            out["accumulator"] = self.accumulator.to_json()
        return out

    @classmethod
    def from_json(cls, j: dict[str, Any]) -> CycleRecord:
        """The record back from its row (the derived E, u_val and "resolved" are recomputed)."""
        fe = VV20(s=j["model_km_per_l"], d=j["test_km_per_l"], u_num=j["u_num_pct"], u_input=j["u_input_pct"],
                  u_d=j["u_D_pct"], relative=True)
        corrected = accumulator = None
        if "corrected" in j:
            c = j["corrected"]
            corrected = CycleCorrected(c["test_km_per_l"], c["model_km_per_l"], c["test_stored_change_j"],
                                       c["model_stored_change_j"], c["test_fuel_kg"], c["model_fuel_kg"])
        if "accumulator" in j:
            a = j["accumulator"]
            accumulator = CycleAccumulator(
                method=a["method"], delivered=VV20(s=a["model_delivered_j"], d=a["test_delivered_j"],
                                                   u_num=a["u_num_j"], u_input=a["u_input_j"], u_d=a["u_D_j"]),
                test_absorbed_j=a["test_absorbed_j"], model_absorbed_j=a["model_absorbed_j"],
                test_closure_pct=a["test_closure_pct"], model_closure_pct=a["model_closure_pct"])
        return cls(key=j["key"], session=j["session"], cycle=j["cycle"], distance_m=j["distance_m"],
                   test_fuel_kg=j["test_fuel_kg"], model_fuel_kg=j["model_fuel_kg"], fuel_economy=fe,
                   model_downshifts=j["model_downshifts"], trace_miss_s=j["trace_miss_s"], j2951=dict(j["j2951"]),
                   test_downshifts=j.get("test_downshifts"), corrected=corrected, accumulator=accumulator)


@dataclass(frozen=True)
class ConfigurationValidation:
    """One configuration over its cycles: ``fuel_economy`` of the means (relative, as per cycle)."""

    cycles: tuple[CycleRecord, ...]
    fuel_economy: VV20
    repeatability_cov_pct: float
    distance_cov_pct: float
    corrected: CorrectedEconomy | None = None

    @property
    def n_cycles(self) -> int:
        return len(self.cycles)

    def to_json(self) -> dict[str, Any]:
        fe = self.fuel_economy
        out: dict[str, Any] = {"n_cycles": self.n_cycles, **_economy_json(fe), "u_val_pct": fe.u_val,
                               **_parts_json(fe), "resolved": fe.resolved,
                               "repeatability_cov_pct": self.repeatability_cov_pct,
                               "distance_cov_pct": self.distance_cov_pct,
                               "cycles": [c.to_json() for c in self.cycles]}
        if self.corrected is not None:
            c = self.corrected
            out["corrected"] = {"test_km_per_l": c.test_km_per_l, "model_km_per_l": c.model_km_per_l,
                                "error_pct": c.error_pct, "note": CORRECTED_NOTE}
        return out


@dataclass(frozen=True)
class ImprovementPair:
    """The hybrid improvement FE_h/FE_b − 1 of the means, test and model [%]."""

    test_pct: float
    model_pct: float

    @property
    def error_points(self) -> float:
        return self.model_pct - self.test_pct

    @property
    def error_rel_pct(self) -> float:
        t = self.test_pct
        return 100.0 * (self.model_pct - t) / t if t != 0 else float("nan")

    def pair_json(self) -> dict[str, Any]:
        return {"test_pct": self.test_pct, "model_pct": self.model_pct, "error_points": self.error_points,
                "error_rel_pct": self.error_rel_pct}


@dataclass(frozen=True)
class ImprovementValidation:
    """The improvement test vs model: ``comparison`` with S, D and the u's in percentage points."""

    comparison: VV20
    u_test_pct: float          # the test improvement's standard uncertainty, with the cycle-to-cycle scatter
    corrected: ImprovementPair | None = None

    @property
    def test_pct(self) -> float:
        return self.comparison.d

    @property
    def model_pct(self) -> float:
        return self.comparison.s

    @property
    def test_ci_pct(self) -> tuple[float, float]:
        return (self.test_pct - K_COVERAGE * self.u_test_pct, self.test_pct + K_COVERAGE * self.u_test_pct)

    def to_json(self) -> dict[str, Any]:
        c = self.comparison
        out: dict[str, Any] = {**ImprovementPair(c.d, c.s).pair_json(), "u_D_pct": c.u_d,
                               "u_input_pct": c.u_input, "u_num_pct": c.u_num, "u_val_pct": c.u_val,
                               "u_test_pct": self.u_test_pct, "test_ci_pct": list(self.test_ci_pct),
                               "resolved": c.resolved}
        if self.corrected is not None:
            out["corrected"] = self.corrected.pair_json()
        return out


@dataclass(frozen=True)
class AccumulatorValidation:
    """Energy delivered by the accumulator, mean per hybrid cycle: ``delivered`` [J], with absorbed and closure."""

    method: str
    delivered: VV20
    test_absorbed_j: float
    model_absorbed_j: float
    test_closure_pct: float
    model_closure_pct: float

    def to_json(self) -> dict[str, Any]:
        d = self.delivered
        return {"test_mj": d.d / u.MJ, "model_mj": d.s / u.MJ, "error_pct": _pct(d.s, d.d),
                "u_val_pct": 100.0 * d.u_val / d.d if d.d > 0 else float("nan"),
                "resolved": d.resolved, "method": self.method, "note": ACCUMULATOR_NOTE,
                "absorbed": {"test_mj": self.test_absorbed_j / u.MJ, "model_mj": self.model_absorbed_j / u.MJ,
                             "error_pct": _pct(self.model_absorbed_j, self.test_absorbed_j)},
                "closure": {"test_pct": self.test_closure_pct, "model_pct": self.model_closure_pct,
                            "note": CLOSURE_NOTE}}


@dataclass(frozen=True)
class ModelSag:
    """The model over one cooling window: plot arrays on a 1 s grid from the window start, and its sag."""

    session_id: str
    t_start_s: float
    time_s: tuple[float, ...]
    test_pa: tuple[float, ...]
    model_pa: tuple[float, ...] | None     # None where no validated cycle covers the window
    sag_model_bar: float | None = None

    def plot_json(self) -> dict[str, Any]:
        return {"session": self.session_id, "t_start_s": self.t_start_s, "time_s": list(self.time_s),
                "test_pa": list(self.test_pa), "model_pa": None if self.model_pa is None else list(self.model_pa)}


@dataclass(frozen=True)
class SessionPrecharge:
    session_id: str
    check: PrechargeCheck


@dataclass(frozen=True)
class CoolingValidation:
    """Gas cooling: τ pooled over the hybrid sessions, per-session fits with the model's sag per window."""

    tau_s: float
    tau_ci_s: tuple[float, float]
    model_tau_s: float
    method: str
    fits: tuple[CoolingFit, ...]
    sags: tuple[tuple[ModelSag, ...], ...]   # per fit, one per window
    precharge: tuple[SessionPrecharge, ...]

    def to_json(self) -> dict[str, Any]:
        sessions = []
        for fit, sags in zip(self.fits, self.sags):
            sj = fit.to_json()
            for wj, sag in zip(sj["windows"], sags):
                if sag.sag_model_bar is not None:
                    wj["sag_model_bar"] = sag.sag_model_bar
            sessions.append(sj)
        return {"tau_s": self.tau_s, "tau_ci_s": list(self.tau_ci_s), "model_tau_s": self.model_tau_s,
                "method": self.method, "sessions": sessions,
                "windows": [s.plot_json() for sags in self.sags for s in sags],
                "precharge": [{"session": p.session_id, **p.check.to_json()} for p in self.precharge]}
