"""``hhvalid report``: run the stages on a campaign, then write its pages and JSON results.

Every stage runs through :func:`~hhvalid.report.stages.run_stage`, so a stage that is missing or fails
costs only its own sections (each says why) and the rest of the report is still written. Nothing is
written until everything is computed, and every file is replaced atomically, so a killed run leaves the
previous report intact. Unchanged sessions come from the ingest cache (``prepare_campaign``); the
campaign-wide fits (fuel, validation, calibration, discovery) are redone on every run.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hhvalid import __version__
from hhvalid.errors import HhvalidError, ManifestError
from hhvalid.jsonutil import jsonable
from hhvalid.manifest import MANIFEST_NAME
from hhvalid.paths import assert_not_under_raw, atomic_write_text, cache_dir
from hhvalid.paths import reports_root as reports_root_fn
from hhvalid.pipeline import campaign_vehicle
from hhvalid.report import fastpath
from hhvalid.report import sections as S
from hhvalid.report import sections_results as R
from hhvalid.report import sections_validation as V
from hhvalid.report.appendix import appendix_page
from hhvalid.report.cache import StageCache, stage_key
from hhvalid.report.fastpath import SCHEMA_VERSION, input_key_parts, sha256_file, unchanged_campaign_report
from hhvalid.report.index_page import write_index
from hhvalid.report.maps import ddpm_efficiency_map, engine_bsfc_map
from hhvalid.report.render import Page, Section, write_page, write_plotly_js
from hhvalid.report.results import CampaignResults, StageValue, findings_of
from hhvalid.report.session_page import session_page
from hhvalid.report.stages import StageOutcome, run_stage, skipped, stage_function
from hhvalid.report.warmup import compile_in_background
from hhvalid.vehicle import save_vehicle

Progress = Callable[[str, int, int], None]

CAMPAIGN_SECTIONS: tuple[Callable[[CampaignResults], Section | None], ...] = (
    S.summary, V.validation_tables, R.findings, R.findings_next, V.cooling, V.validation_traces, S.fuel_fit, S.data_quality,
    S.quarantine, S.drive_quality, R.measurement_chain, R.calibration, S.operating_points,
    S.energy_flow, R.sweep, S.provenance,
)


def is_campaign(folder: Path) -> bool:
    return (Path(folder) / MANIFEST_NAME).is_file()


def _noop(what: str, done: int, total: int) -> None:
    return None


def _stage_value(result: Any) -> StageValue:
    """Wrap a stage result (an object with ``to_json()`` or a dict) for the report."""
    if isinstance(result, dict):
        return StageValue(json=result, raw=result)
    to_json = getattr(result, "to_json", None)
    if to_json is None:
        raise TypeError(f"{type(result).__name__} has no to_json()")
    j = to_json()
    if isinstance(j, str):
        j = json.loads(j)
    return StageValue(json=j, traces=getattr(result, "traces", None), raw=result)


def collect(campaign_dir: Path, *, vehicle: str | None = None, variant: str = "hybrid-improved",
            from_variant: str = "hybrid-initial", root: Path | None = None,
            progress: Progress = _noop) -> CampaignResults:
    """Run check → prepare → validate → calibrate → discover, each guarded; nothing is written here.

    Each stage's result is cached under the ingest cache keyed on the content of its inputs
    (:mod:`hhvalid.report.cache`): an unchanged stage is read back, not recomputed.
    """
    steps = 5
    progress("check", 0, steps)
    cache = cache_dir(campaign_dir, root)  # shared: the second reader of a session gets it from the cache
    stages_cache = StageCache(cache / "stages")
    inputs = input_key_parts(campaign_dir, vehicle, cache)
    warm = compile_in_background()  # None when the model's compiled code is already cached

    def cached(stage: str, options: dict[str, Any], func: Callable[[], Any]) -> StageOutcome:
        key = stage_key(stage, {**inputs, **options})
        hit, value = stages_cache.get(stage, key)
        if hit:
            return StageOutcome(stage, "ok", value=value, seconds=0.0, reason="read back: inputs unchanged")
        out = run_stage(stage, func)
        if out.ok:
            stages_cache.put(stage, key, out.value)
        return out

    check = cached("check", {}, lambda: stage_function("check")(campaign_dir, cache_dir=cache))
    progress("ingest, align, fuel", 1, steps)
    prep_outcome = cached("prepare", {}, lambda: _prepare(campaign_dir, vehicle, root, progress))
    prep = prep_outcome.value
    if warm is not None:
        warm.join()  # the model compiled (or its compilation failed: the stage then compiles it itself)
    if prep_outcome.ok:
        progress("validate", 2, steps)
        validation = cached("validate", {"variant": variant}, lambda: _stage_value(
            stage_function("validate")(prep, variant=variant)))
        progress("calibrate", 3, steps)
        calibration = cached("calibrate", {"variant": variant}, lambda: _stage_value(
            stage_function("calibrate")(prep, None, variant=variant)))
        progress("discover", 4, steps)
        discovery = cached("discover", {"from_variant": from_variant}, lambda: _stage_value(
            stage_function("discover")(prep, from_variant=from_variant)))
        # the paper's second step: what its validated model still lacks (the same search, from `variant`)
        discovery_next = cached(f"discover from {variant}", {"from_variant": variant}, lambda: _stage_value(
            stage_function("discover")(prep, from_variant=variant))) if variant != from_variant else None
    else:
        validation, calibration, discovery = (skipped(s, prep_outcome) for s in ("validate", "calibrate", "discover"))
        discovery_next = None
    progress("maps", 5, steps)
    sweep_csv = fastpath.sweep_csv(campaign_dir, root)
    return CampaignResults(
        campaign_id=Path(campaign_dir).resolve().name, campaign_dir=str(campaign_dir), check=check,
        prepared=prep_outcome, validation=validation, calibration=calibration, discovery=discovery,
        discovery_next=discovery_next,
        maps=_maps(prep.vehicle if prep_outcome.ok else None),
        sweep=run_stage("sweep", lambda: _load_sweep(sweep_csv)) if sweep_csv.is_file() else None,
        provenance=_provenance(campaign_dir, prep if prep_outcome.ok else None,
                               {"variant": variant, "from_variant": from_variant, "vehicle": vehicle or "campaign's"}),
    )


def _prepare(campaign_dir: Path, vehicle: str | None, root: Path | None, progress: Progress) -> Any:
    prep = stage_function("prepare")(campaign_dir, cache_dir=cache_dir(campaign_dir, root), progress=progress)
    if vehicle is not None:
        # the given vehicle on this campaign's dyno: the manifest's road load and test mass applied

        ref = str(Path(vehicle).resolve()) if vehicle.endswith(".toml") else vehicle
        veh = campaign_vehicle(prep.manifest.model_copy(update={"vehicle": ref}), Path(campaign_dir))
        prep = dataclasses.replace(prep, vehicle=veh)
    return prep


def _load_sweep(path: Path) -> StageValue:
    """A Figure 7 sweep run for this campaign (``hhvalid sweep ... --out-dir reports/<campaign>/sweep``)."""
    import pandas as pd

    df = pd.read_csv(path, keep_default_na=False, na_values=[""])
    return StageValue(json={"source": str(path), "n_configurations": len(df),
                            "rows": df.to_dict(orient="records")}, raw=df)


def _maps(vehicle: Any) -> dict[str, Any]:
    """Engine fuel map and DDPM efficiency map from the model, where the model offers them."""
    if vehicle is None:
        return {}
    out: dict[str, Any] = {}
    for key, func in (("engine", engine_bsfc_map), ("ddpm", ddpm_efficiency_map)):
        m = run_stage(f"{key} map", lambda func=func: func(vehicle))  # type: ignore[misc]
        if m.ok and m.value is not None:
            out[key] = m.value
    return out


def _provenance(campaign_dir: Path, prep: Any, parameters: dict[str, Any]) -> dict[str, Any]:
    files: list[dict[str, Any]] = []
    if prep is not None:
        for s in prep.sessions:
            files.extend({"session": s.session_id, "path": f.path, "size": f.size, "sha256": f.sha256}
                         for f in s.files)
    listed = {Path(f["path"]).name for f in files}
    for p in sorted(Path(campaign_dir).iterdir()):
        if p.is_file() and p.name not in listed and p.stat().st_size < 50_000_000:
            files.append({"session": "", "path": str(p), "size": p.stat().st_size, "sha256": sha256_file(p)})
    return {"hhvalid_version": __version__, "generated_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
            "campaign_dir": str(Path(campaign_dir).resolve()), "parameters": parameters,
            "files": files}


def campaign_page(res: CampaignResults) -> Page:
    sections: list[Section] = []
    for build in CAMPAIGN_SECTIONS:
        try:
            s = build(res)
        except Exception as exc:  # a result shaped unlike the contract costs its section only
            name = build.__name__.replace("_", " ")
            s = Section.not_available(build.__name__, name.capitalize(), "failed",
                                      f"could not show this section: {type(exc).__name__}: {exc}".splitlines()[0])
        if s is not None:
            sections.append(s)
    links: list[tuple[str, str]] = [("all campaigns", "../index.html"), ("raw data (appendix)", "appendix.html")]
    if res.prepared.ok:
        links.extend((f"session {s.session_id} ({s.configuration})", f"session-{s.session_id}.html")
                     for s in res.prepared.value.sessions)
    return Page(title=f"hhvalid report: {res.campaign_id}", subtitle=_subtitle(res), sections=tuple(sections),
                links=tuple(links), footer=f"hhvalid {__version__} · {res.provenance.get('generated_utc', '')}")


def _subtitle(res: CampaignResults) -> str:
    if res.prepared.ok:
        m = res.prepared.value.manifest
        return f"{m.description or m.campaign} · cycle {m.cycle} · vehicle {m.vehicle}"
    return str(res.campaign_dir)


def problems(res: CampaignResults) -> list[str]:
    return [f"{o.stage}: {o.status}: {o.reason}" for o in res.outcomes() if not o.ok]


def write_campaign_report(res: CampaignResults, root: Path, input_key: str | None = None) -> dict[str, Any]:
    """Write index.html, one page per session, the JSON results and their tables under root/<campaign>."""
    out_dir = root / res.campaign_id
    assert_not_under_raw(out_dir)
    page = campaign_page(res)  # everything rendered before the first write
    session_pages = [session_page(res, s) for s in (res.prepared.value.sessions if res.prepared.ok else ())]
    write_plotly_js(root)
    written = _write_json_results(res, out_dir)
    for sp, sid in session_pages:
        written += write_page(sp, out_dir / f"session-{sid}.html", root)
    written += write_page(appendix_page(res), out_dir / "appendix.html", root)
    written += write_page(page, out_dir / "index.html", root)
    summary = {"schema_version": SCHEMA_VERSION, "campaign": res.campaign_id, "index": str(out_dir / "index.html"),
               "stages": {o.stage: {"status": o.status, "reason": o.reason, "seconds": _finite(o.seconds)}
                          for o in res.outcomes()},
               "headline": headline(res), "problems": problems(res), "files": [str(p) for p in written],
               "input_key": input_key}
    atomic_write_text(out_dir / "report.json", json.dumps(summary, indent=2, default=str))
    return summary


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def _write_json_results(res: CampaignResults, out_dir: Path) -> list[Path]:
    written = []
    for name, outcome in (("validation", res.validation), ("calibration", res.calibration),
                          ("findings", res.discovery)):
        if outcome.ok:
            p = out_dir / f"{name}.json"
            atomic_write_text(p, json.dumps(jsonable(outcome.value.json), indent=2, allow_nan=False))
            written.append(p)
    nxt = res.discovery_next
    if nxt is not None and nxt.ok:
        p = out_dir / f"findings-from-{nxt.value.json.get('from_variant', 'validated')}.json"
        atomic_write_text(p, json.dumps(jsonable(nxt.value.json), indent=2, allow_nan=False))
        written.append(p)
    if res.check.ok:
        p = out_dir / "check.json"
        atomic_write_text(p, json.dumps(jsonable(res.check.value), indent=2, allow_nan=False))
        written.append(p)
    cal = res.calibration.value.raw if res.calibration.ok else None
    if getattr(cal, "vehicle", None) is not None:

        p = out_dir / "calibrated-vehicle.toml"
        save_vehicle(cal.vehicle, p)  # type: ignore[union-attr]
        written.append(p)
    return written


def headline(res: CampaignResults) -> dict[str, Any]:
    """The numbers the cross-campaign page compares (None where a stage gave nothing)."""
    h: dict[str, Any] = {"test_date": None, "baseline_test_km_per_l": None, "hybrid_test_km_per_l": None,
                         "improvement_test_pct": None, "improvement_model_pct": None,
                         "baseline_error_pct": None, "hybrid_error_pct": None, "findings": None}
    if res.prepared.ok:
        h["test_date"] = res.prepared.value.manifest.test_date
    if res.validation.ok:
        j = res.validation.value.json
        for conf in ("baseline", "hybrid"):
            c = j.get("configurations", {}).get(conf, {})
            h[f"{conf}_test_km_per_l"] = c.get("test_km_per_l")
            h[f"{conf}_error_pct"] = c.get("error_pct")
        h["improvement_test_pct"] = j.get("improvement", {}).get("test_pct")
        h["improvement_model_pct"] = j.get("improvement", {}).get("model_pct")
    if res.discovery.ok:
        h["findings"] = ", ".join(findings_of(res.discovery.value).mechanisms)
    return h


def build_campaign_report(campaign_dir: Path, *, vehicle: str | None = None, variant: str = "hybrid-improved",
                          reports_root: Path | None = None, progress: Progress = _noop) -> dict[str, Any]:
    """``hhvalid report raw_logs/<campaign>``: returns report.json's content."""
    campaign_dir = Path(campaign_dir)
    if not is_campaign(campaign_dir):

        raise ManifestError("not a campaign folder", file=campaign_dir / MANIFEST_NAME,
                            hint="a campaign folder holds campaign.toml (see README)")
    root = reports_root_fn(campaign_dir, reports_root)
    key, previous = unchanged_campaign_report(campaign_dir, vehicle=vehicle, variant=variant, reports_root=root)
    if previous is not None:
        progress("unchanged", 5, 5)
        return previous
    res = collect(campaign_dir, vehicle=vehicle, variant=variant, root=root, progress=progress)
    progress("writing", 5, 5)
    return write_campaign_report(res, root, input_key=key)


def build_all_reports(raw_logs: Path, *, vehicle: str | None = None, variant: str = "hybrid-improved",
                      reports_root: Path | None = None, progress: Progress = _noop) -> dict[str, Any]:
    """``hhvalid report raw_logs/``: every campaign, then ``reports/index.html`` comparing them."""

    campaigns = sorted(p for p in Path(raw_logs).iterdir() if p.is_dir() and is_campaign(p))
    if not campaigns:
        raise HhvalidError("no campaign folder (with campaign.toml) inside", file=raw_logs,
                           hint="give raw_logs/ or raw_logs/<campaign>")
    root = reports_root_fn(campaigns[0], reports_root)
    summaries: list[dict[str, Any]] = []
    for i, c in enumerate(campaigns):
        progress(f"{c.name}", i, len(campaigns))
        try:
            summaries.append(build_campaign_report(c, vehicle=vehicle, variant=variant, reports_root=root))
        except HhvalidError as exc:
            summaries.append({"campaign": c.name, "index": None, "problems": [exc.one_line()], "headline": {}})
    index = write_index(summaries, root)
    return {"schema_version": SCHEMA_VERSION, "index": str(index), "campaigns": summaries,
            "problems": [f"{s['campaign']}: {p}" for s in summaries for p in s.get("problems", [])]}
