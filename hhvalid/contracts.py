"""The objects that flow between stages (ingest → align → fuel → simulate → validate → ...).

Stages return new objects and never mutate their inputs. Frames are pandas DataFrames indexed by
``time_s`` (float seconds), with canonical signal columns in SI (hhvalid.signals). Flags are boolean
DataFrames on the same index whose columns are ``"<signal>:<reason>"`` (reasons: gap, duplicate_time,
non_monotonic, nan, stale, out_of_range, not_available); they mark, they never drop.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import pandas as pd

Configuration = Literal["baseline", "hybrid"]


@dataclass(frozen=True)
class FileInfo:
    """Provenance of one raw file."""

    path: str
    size: int
    mtime_ns: int
    sha256: str


@dataclass(frozen=True)
class ClockOffset:
    """CAN clock vs logger clock: ``t_logger = t_can + offset_s`` after correction."""

    offset_s: float
    u_s: float
    method: str
    peak_ratio: float = float("nan")
    applied: bool = True


@dataclass(frozen=True)
class SessionData:
    """One ingested session on one explicit raster (``raster_s``), logger clock, CAN offset applied."""

    campaign_id: str
    session_id: str
    configuration: Configuration
    raster_s: float
    frame: pd.DataFrame
    flags: pd.DataFrame
    files: tuple[FileInfo, ...]
    clock_offset: ClockOffset | None
    units: dict[str, str] = field(default_factory=dict)  # canonical → unit in the source file
    start_time_utc: str | None = None
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class CycleData:
    """One driven cycle (or the warm-up, index 0) cut from a session, time re-based to 0."""

    session_id: str
    configuration: Configuration
    index: int
    t_start_logger_s: float
    t_end_logger_s: float
    frame: pd.DataFrame
    flags: pd.DataFrame
    j2951: dict[str, float]
    lag_s: float
    quarantined: str | None = None  # reason, when the cycle fails a check
    excluded: str | None = None     # reason, when the manifest excludes it
    # filled by the fuel stage (new object via dataclasses.replace):
    dispensed_fuel_kg: float | None = None
    logger_fuel_kg: float | None = None
    measured_fuel_kg: float | None = None  # dispensed − logger share (the "D" of validation)
    logger_power_w: float | None = None

    @property
    def usable(self) -> bool:
        return self.index > 0 and self.quarantined is None and self.excluded is None

    @property
    def key(self) -> str:
        return f"{self.session_id}#{self.index}"


@dataclass(frozen=True)
class FuelFit:
    """dispensed_kg = a · ∫CAN fuel dt [kg] + b · T_cycle [s] (b kept only where the data support it)."""

    a: float
    a_se: float
    b_kg_per_s: float
    b_se: float
    b_kept: bool
    b_test: str              # which test decided, with its p-value
    n: int
    dof: int
    residual_se_kg: float
    points: pd.DataFrame     # cycle key, can_integral_kg, duration_s, dispensed_kg, fitted_kg, residual_kg
    a_ci: tuple[float, float] = (float("nan"), float("nan"))
    b_ci: tuple[float, float] = (float("nan"), float("nan"))
    #: b and its standard error of the two-parameter fit, whether or not b was kept (nan for n < 3):
    #: how well the campaign knows the CAN rate's zero offset
    b_free_kg_per_s: float = float("nan")
    b_free_se: float = float("nan")


@dataclass(frozen=True)
class Quarantine:
    what: str      # session id or cycle key
    reason: str
    file: str | None = None


@dataclass(frozen=True)
class PreparedCampaign:
    """Everything validate/calibrate/discover/report need from a campaign."""

    campaign_dir: str
    manifest: Any            # hhvalid.manifest.Manifest
    vehicle: Any             # hhvalid.vehicle.Vehicle (campaign's dyno coefficients applied)
    sessions: tuple[SessionData, ...]
    cycles: tuple[CycleData, ...]
    fuel_fit: FuelFit | None
    quarantine: tuple[Quarantine, ...]
    cycle_trace: Any = None  # hhvalid.cycles.DriveCycle (the demand)

    def usable_cycles(self, configuration: Configuration | None = None) -> list[CycleData]:
        return [c for c in self.cycles if c.usable and (configuration is None or c.configuration == configuration)]

    def duplicate_sessions(self) -> dict[str, str]:
        """Sessions whose every file is byte-identical (SHA-256) to an earlier session's: {copy: original}.

        A repeated test never logs the same bytes, so such a session is a file copied under a second
        name; counted as a session of its own it would double its cycles' weight.
        """
        seen: dict[tuple[str, ...], str] = {}
        out: dict[str, str] = {}
        for s in self.sessions:
            key = tuple(sorted(f.sha256 for f in s.files))
            if not key:
                continue
            if key in seen:
                out[s.session_id] = seen[key]
            else:
                seen[key] = s.session_id
        return out
