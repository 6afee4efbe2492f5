"""Campaign manifest ``raw_logs/<campaign>/campaign.toml`` (schema_version 1), validated with pydantic.

Every path is relative to the campaign folder and may not leave it. Errors name the field and say what
was expected. See README "Campaign manifest" for a full example.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from hhvalid.errors import ManifestError
from hhvalid.signals import SIGNALS

SCHEMA_VERSION = 1
MANIFEST_NAME = "campaign.toml"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Dyno(_Strict):
    """Dyno road-load coefficients F = f0 + f1·v + f2·v² (v in m/s) and the test mass."""

    f0_n: float = Field(gt=0)
    f1_n_per_m_per_s: float = 0.0
    f2_n_per_m2_per_s2: float = Field(ge=0)
    test_mass_kg: float = Field(gt=500, lt=40000)


class Logger(_Strict):
    """The datalogger's electrical load, powered from the alternator."""

    nominal_power_w: float = Field(ge=0, le=5000)
    alternator_efficiency: float = Field(0.55, gt=0.2, le=1.0)
    belt_efficiency: float = Field(0.98, gt=0.5, le=1.0)


class Fuel(_Strict):
    density_kg_per_m3: float = Field(832.0, gt=700, lt=900)
    density_temp_coeff_kg_per_m3_per_k: float | None = None
    reference_temp_k: float = 288.15
    lhv_j_per_kg: float = 43.0e6


class Uncertainty(_Strict):
    """Standard uncertainties of the inputs (1 σ)."""

    mass_kg: float = Field(30.0, ge=0)
    road_load_pct: float = Field(2.0, ge=0)
    scale_resolution_g: float = Field(1.0, ge=0)
    dispensed_g: float = Field(3.0, ge=0)


class ChannelRef(_Strict):
    """Where a canonical signal comes from: a logger channel name or a DBC ``Message.Signal``."""

    source: Literal["logger", "can"]
    name: str = Field(min_length=1)
    unit: str | None = None
    scale: float = 1.0
    #: ``pm_torque_nm`` only: what the logged DDPM torque is. "shaft" (the default): the torque at the shaft,
    #: the unit's losses in it; "ideal": the controller's own estimate x·D·Δp/2π, losses left out, so
    #: ∫T·ω is the hydraulic energy (hhvalid.validate.energy)
    basis: Literal["shaft", "ideal"] | None = None


class CsvFormat(_Strict):
    """Dewesoft CSV export settings."""

    delimiter: str = ";"
    decimal: str = ","
    header_rows: int = Field(1, ge=1, le=5)
    unit_row: int | None = 2
    time_column: str = "Time"


class Exclusion(_Strict):
    cycle: int = Field(ge=0)
    reason: str = Field(min_length=3)


class Session(_Strict):
    id: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    configuration: Literal["baseline", "hybrid"]
    logger_file: str
    #: a path, a list of paths or a glob (``"can/00000*.MF4"``): the parts of a split log, joined in time order
    can_file: str | tuple[str, ...] | None = None
    #: the bus the DBC's messages are read from (MF4 ``BusChannel``, BLF/ASC channel: CAN 1 = 1); default: the
    #: only bus that carries them
    can_bus: int | None = Field(None, ge=0, le=255)
    cycles: int = Field(ge=1, le=50, description="cycles after the warm-up")
    warmup: bool = True
    exclude: tuple[Exclusion, ...] = ()


class Manifest(_Strict):
    schema_version: int
    campaign: str = Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")
    description: str = ""
    test_date: str | None = None
    vehicle: str = "paper-truck"
    cycle: str = "je05-midtown"
    analysis_window_s: tuple[float, float] | None = None
    dbc: str | None = None
    fuel_sheet: str
    dyno: Dyno
    logger: Logger
    fuel: Fuel = Fuel()
    uncertainty: Uncertainty = Uncertainty()
    csv: CsvFormat = CsvFormat()
    channels: dict[str, ChannelRef]
    sessions: tuple[Session, ...] = Field(min_length=1)

    @field_validator("schema_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != SCHEMA_VERSION:
            raise ValueError(f"schema_version {v} is not supported, expected {SCHEMA_VERSION}")
        return v

    @field_validator("channels")
    @classmethod
    def _canonical(cls, v: dict[str, ChannelRef]) -> dict[str, ChannelRef]:
        import difflib


        for name, ref in v.items():
            if name not in SIGNALS:
                close = difflib.get_close_matches(name, SIGNALS, n=3)
                raise ValueError(f"{name!r} is not a canonical signal" +
                                 (f"; did you mean {', '.join(close)}?" if close else ""))
            if ref.source == "can" and "." not in ref.name:
                raise ValueError(f"{name}: a CAN channel is written 'Message.Signal', got {ref.name!r}")
            if ref.basis is not None and name != "pm_torque_nm":
                raise ValueError(f"{name}: 'basis' says what a logged DDPM torque is; only pm_torque_nm has one")
        return v

    @field_validator("sessions")
    @classmethod
    def _can_files(cls, v: tuple[Session, ...]) -> tuple[Session, ...]:
        for s in v:
            if isinstance(s.can_file, tuple) and not s.can_file:
                raise ValueError(f"session {s.id!r}: can_file is an empty list")
        return v

    @model_validator(mode="after")
    def _unique_sessions(self) -> Manifest:
        seen: set[str] = set()
        for s in self.sessions:
            if s.id in seen:
                raise ValueError(f"duplicate session id {s.id!r}: session ids must be unique")
            seen.add(s.id)
        if any(s.can_file for s in self.sessions) or any(c.source == "can" for c in self.channels.values()):
            if not self.dbc:
                raise ValueError("CAN channels are mapped but no 'dbc' is given")
        return self

    # -- helpers ---------------------------------------------------------------------------------
    def session(self, session_id: str) -> Session:
        for s in self.sessions:
            if s.id == session_id:
                return s
        raise KeyError(session_id)


def _err_loc(loc: tuple) -> str:
    return ".".join(str(x) for x in loc) if loc else "<root>"


def resolve_path(campaign_dir: Path, rel: str, field: str) -> Path:
    """Resolve ``rel`` inside ``campaign_dir``; refuse absolute paths and paths that leave it."""
    p = Path(rel)
    manifest_file = campaign_dir / MANIFEST_NAME
    if p.is_absolute():
        raise ManifestError(f"path {rel!r} is absolute", file=manifest_file, field=field,
                            hint="give paths relative to the campaign folder")
    full = (campaign_dir / p).resolve()
    root = campaign_dir.resolve()
    if root != full and root not in full.parents:
        raise ManifestError(f"path {rel!r} leaves the campaign folder", file=manifest_file, field=field,
                            hint="copy the file into the campaign folder")
    return full


GLOB_CHARS = frozenset("*?[")


def can_file_patterns(session: Session) -> tuple[str, ...]:
    """The session's ``can_file`` entries as written (paths or globs); () when it has none."""
    if session.can_file is None:
        return ()
    return (session.can_file,) if isinstance(session.can_file, str) else session.can_file


def resolve_can_files(campaign_dir: Path, session: Session, index: int) -> list[Path]:
    """Every file of the session's CAN log: each entry a path or a glob inside the campaign folder.

    A glob must match at least one file; the order here is the manifest's (then the name's), the reader
    joins the parts in time order of their first frame. A file named twice is read once.
    """
    field = f"sessions.{index}.can_file"
    out: list[Path] = []
    for pattern in can_file_patterns(session):
        if GLOB_CHARS & set(pattern):
            resolve_path(campaign_dir, pattern, field)
            hits = sorted(p for p in campaign_dir.glob(pattern) if p.is_file())
            if not hits:
                raise ManifestError(f"can_file {pattern!r} matches no file", file=campaign_dir / MANIFEST_NAME,
                                    field=field, hint="check the pattern against the files in the campaign folder")
            out.extend(resolve_path(campaign_dir, str(h.relative_to(campaign_dir)), field) for h in hits)
        else:
            out.append(resolve_path(campaign_dir, pattern, field))
    return list(dict.fromkeys(out))


def load_manifest(campaign_dir: str | Path) -> Manifest:
    """Read and validate ``campaign_dir/campaign.toml``; check every path stays inside the folder."""
    campaign_dir = Path(campaign_dir)
    path = campaign_dir / MANIFEST_NAME
    if not path.is_file():
        raise ManifestError("no campaign manifest", file=path, hint=f"create {MANIFEST_NAME} (see README)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ManifestError(f"not valid TOML: {exc}", file=path) from None
    try:
        m = Manifest.model_validate(raw)
    except ValidationError as exc:
        e = exc.errors()[0]
        raise ManifestError(e["msg"], file=path, field=_err_loc(e["loc"]),
                            hint=f"{len(exc.errors())} problem(s) in all" if len(exc.errors()) > 1 else None) from None
    resolve_path(campaign_dir, m.fuel_sheet, "fuel_sheet")
    if m.dbc:
        resolve_path(campaign_dir, m.dbc, "dbc")
    for i, s in enumerate(m.sessions):
        resolve_path(campaign_dir, s.logger_file, f"sessions.{i}.logger_file")
        for pattern in can_file_patterns(s):
            resolve_path(campaign_dir, pattern, f"sessions.{i}.can_file")
    if m.vehicle.endswith(".toml"):
        resolve_path(campaign_dir, m.vehicle, "vehicle")
    if m.cycle.endswith(".csv"):
        resolve_path(campaign_dir, m.cycle, "cycle")
    return m
