"""The ``hhvalid`` command line: check, report, validate, calibrate, discover, simulate, paper, sweep,
synth, export.

Each command is a thin shell over one stage function that returns a JSON-able dict. ``--json`` prints
that dict on stdout; otherwise a short human summary is printed. Every :class:`HhvalidError` becomes one
line on stderr and exit code 2; ``-v`` adds tracebacks and debug logging.
"""

from __future__ import annotations

import functools
import json
import logging
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn
from rich.table import Table

from hhvalid.errors import HhvalidError
from hhvalid.jsonutil import jsonable
from hhvalid.paths import atomic_write_text
from hhvalid.report.stages import stage_function

app = typer.Typer(
    name="hhvalid",
    help="Rolling-road test logs of a parallel hydraulic hybrid truck turned into validated answers.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
out = Console()
err = Console(stderr=True, highlight=False)
log = logging.getLogger("hhvalid")

_STATE = {"verbose": False}
EXIT_ERROR = 2
EXIT_NOT_OK = 1

F = TypeVar("F", bound=Callable[..., Any])


@app.callback()
def _main(verbose: Annotated[bool, typer.Option("--verbose", "-v", help="Show detail (tracebacks).")] = False
          ) -> None:
    _STATE["verbose"] = verbose
    logging.basicConfig(level=logging.DEBUG if verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)


def _one_line_errors(func: F) -> F:
    """Turn every failure into one line on stderr and a non-zero exit (a traceback with ``-v``)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except typer.Exit:
            raise
        except HhvalidError as exc:
            _fail(exc.one_line(), exc)
        except (PermissionError, FileNotFoundError, NotADirectoryError) as exc:
            _fail(str(exc), exc)
        except KeyboardInterrupt:
            err.print("interrupted", markup=False)
            raise typer.Exit(130) from None
        except Exception as exc:  # a bug: still one line, the traceback with -v
            _fail(f"internal error: {type(exc).__name__}: {exc}".splitlines()[0]
                  + ("" if _STATE["verbose"] else " (run with -v for the traceback)"), exc)

    return wrapper  # type: ignore[return-value]


def _fail(line: str, exc: BaseException) -> None:
    if _STATE["verbose"]:
        err.print_exception(show_locals=False)
    err.print(f"error: {line}", markup=False, soft_wrap=True)
    raise typer.Exit(EXIT_ERROR) from exc


# -- output -----------------------------------------------------------------------------------------
def _emit(result: dict[str, Any], as_json: bool, title: str) -> None:
    if as_json:
        sys.stdout.write(json.dumps(jsonable(result), indent=2, allow_nan=False) + "\n")
        return
    table = Table(title=title, show_header=True, header_style="bold")
    table.add_column("key")
    table.add_column("value", overflow="fold")
    for key, value in _flatten(result):
        table.add_row(key, value)
    out.print(table)


def _flatten(d: Any, prefix: str = "", depth: int = 0) -> Iterator[tuple[str, str]]:
    """Scalars of a nested result as dotted keys; long lists are summarised, not dumped."""
    if isinstance(d, dict) and depth < 3:
        for k, v in d.items():
            yield from _flatten(v, f"{prefix}.{k}" if prefix else str(k), depth + 1)
    elif isinstance(d, list | tuple):
        if all(not isinstance(x, dict | list | tuple) for x in d) and len(d) <= 8:
            yield prefix, ", ".join(_fmt(x) for x in d)
        else:
            yield prefix, f"[{len(d)} items]"
    else:
        yield prefix, _fmt(d)


def _num(x: Any) -> str:
    return f"{x:.2f}" if isinstance(x, int | float) and not isinstance(x, bool) else "–"


def _fmt(x: Any) -> str:
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


@contextmanager
def _spinner(what: str) -> Iterator[Callable[[str], None]]:
    """A progress indicator on stderr for work whose length we do not know; yields a describer."""
    with Progress(SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn(),
                  console=err, transient=True) as progress:
        task = progress.add_task(what, total=None)
        yield lambda text: progress.update(task, description=f"{what}: {text}")


def _progress_bar() -> Progress:
    return Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                    TimeElapsedColumn(), console=err, transient=True)


ReportsDir = Annotated[Path | None, typer.Option("--reports-dir", help="Where reports go "
                                                  "(default: reports/ beside raw_logs/, or $HHVALID_REPORTS).")]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print the JSON result on stdout.")]
VehicleOpt = Annotated[str | None, typer.Option("--vehicle", help="Vehicle: built-in id or a vehicle .toml file "
                                                  "(default: the campaign's).")]
Campaign = Annotated[Path, typer.Argument(help="Campaign folder, e.g. raw_logs/<campaign>.", exists=False)]


def _campaign(path: Path) -> Path:
    if not path.is_dir():
        raise HhvalidError("campaign folder not found", file=path, hint="give raw_logs/<campaign>")
    return path


# -- commands ---------------------------------------------------------------------------------------
@app.command()
@_one_line_errors
def check(campaign: Campaign, as_json: JsonFlag = False) -> None:
    """Can this campaign be reported? Manifest, channels, files, flags, clock offsets, fuel fit."""
    func = stage_function("check")
    with _spinner(f"checking {campaign}"):
        result = func(_campaign(campaign))
    if as_json:
        _emit(result, True, "")
    else:
        _print_check(result)
    if not result.get("ok", False):
        for reason in result.get("reasons", []):
            err.print(f"not reportable: {reason}", markup=False, soft_wrap=True)
        raise typer.Exit(EXIT_NOT_OK)


def _print_check(result: dict[str, Any]) -> None:
    """The data-quality summary a test engineer reads right after copying the logs."""
    name = result.get("campaign", result.get("campaign_dir", ""))
    out.print(f"campaign {name}: {'reportable' if result.get('ok') else 'NOT reportable'}", markup=False)
    for w in result.get("warnings", []):
        out.print(f"  warning: {w}", markup=False, soft_wrap=True)
    for what, inp in (result.get("inputs") or {}).items():
        state = "loads" if inp.get("ok") else f"FAILS: {inp.get('reason', '')}"
        out.print(f"  {what.replace('_', ' ')} {inp.get('source', '')}: {state}", markup=False, soft_wrap=True)
    sessions = Table(title=escape("sessions (duration [s], CAN clock offset [s])"), header_style="bold")
    sessions.add_column("session", no_wrap=True)
    for col in ("config", "duration", "signals", "flagged", "CAN offset"):
        sessions.add_column(col)
    for sid, s in (result.get("sessions") or {}).items():
        co = s.get("clock_offset") or {}
        offset = f"{co['offset_s']:+.4f} ± {co.get('u_s', float('nan')):.4f}" if "offset_s" in co else "–"
        sessions.add_row(sid, str(s.get("configuration", "")), _fmt(s.get("duration_s", "")),
                         str(len(s.get("signals", []))), str(sum((s.get("flags") or {}).values())), offset)
    out.print(sessions)
    cycles = Table(title=escape("cycles: SAE J2951 indices [%], RMSSE [km/h], lag [s], measured fuel [g]"),
                   header_style="bold")
    rows = result.get("cycles", [])
    left_out = any(c.get("quarantined") or c.get("excluded") for c in rows)
    keys = ("ER_pct", "DR_pct", "EER_pct", "ASCR_pct", "IWR_pct", "RMSSE_kmh")
    cycles.add_column("cycle", no_wrap=True)
    for col in ("used", "lag", *(k.split("_")[0] for k in keys), "fuel", *(("left out because",) if left_out else ())):
        cycles.add_column(col)
    for c in rows:
        j = c.get("j2951") or {}
        fuel = c.get("measured_fuel_kg")
        used = "warm-up" if c.get("index") == 0 else ("yes" if c.get("usable") else "no")
        cycles.add_row(str(c.get("key")), used, _num(c.get("lag_s")), *(_num(j.get(k)) for k in keys),
                       "" if fuel is None else f"{1e3 * fuel:.1f}",
                       *((str(c.get("quarantined") or c.get("excluded") or ""),) if left_out else ()))
    out.print(cycles)
    _print_buses(result.get("can_buses") or {})
    fit = result.get("fuel_fit")
    if isinstance(fit, dict) and "a" in fit:
        ci = fit.get("a_ci") or [float("nan")] * 2
        out.print(f"fuel fit: a = {fit['a']:.4f} (95% CI {ci[0]:.4f}–{ci[1]:.4f}), b kept: {fit.get('b_kept')} "
                  f"— {fit.get('b_test', '')}", markup=False, soft_wrap=True)


def _print_buses(buses: dict[str, Any]) -> None:
    """Per session and bus: what the CAN log holds and how much of it the DBC knows."""
    if not buses:
        return
    table = Table(title=escape("CAN buses (frames; the decoded bus marked *)"), header_style="bold")
    for col in ("session", "bus", "frames", "matched", "unknown ids", "error frames", "remote frames"):
        table.add_column(col, no_wrap=col == "session")
    for sid, entry in buses.items():
        for bus, b in (entry.get("buses") or {}).items():
            mark = "*" if str(entry.get("decoded_bus")) == str(bus) else ""
            table.add_row(sid, f"{bus}{mark}", str(b.get("frames", "")), str(b.get("matched", "")),
                          str(b.get("n_unknown_ids", "")), str(b.get("error", "")), str(b.get("remote", "")))
    out.print(table)


@app.command()
@_one_line_errors
def report(
    target: Annotated[Path, typer.Argument(help="raw_logs/<campaign>, or raw_logs/ for every campaign.")],
    vehicle: VehicleOpt = None,
    variant: Annotated[str, typer.Option(help="Model variant validated against the test.")] = "hybrid-improved",
    reports_dir: ReportsDir = None,
    pdf: Annotated[bool, typer.Option("--pdf", help="Also print the report to reports/<campaign>/report.pdf "
                                                    "(Chromium, the page's print layout).")] = False,
    as_json: JsonFlag = False,
) -> None:
    """Write the HTML report(s): reports/<campaign>/index.html, one page per session, JSON results."""

    if not target.is_dir():
        raise HhvalidError("folder not found", file=target, hint="give raw_logs/<campaign> or raw_logs/")
    from hhvalid.report.fastpath import unchanged_campaign_report  # late: the CLI starts without the stages
    # nothing changed since the last report: answered before the pipeline is even imported
    _, current = unchanged_campaign_report(target, vehicle=vehicle, variant=variant, reports_root=reports_dir) \
        if (target / "campaign.toml").is_file() else (None, None)
    with _progress_bar() as progress:
        task = progress.add_task(f"report {target.name}", total=None)

        def tick(what: str, done: int, total: int) -> None:
            progress.update(task, description=what, completed=done, total=total)

        if current is not None:
            result = current
        else:
            from hhvalid.report.build import (  # late: the CLI starts without the stages
                build_all_reports,
                build_campaign_report,
                is_campaign,
            )

            if is_campaign(target):
                result = build_campaign_report(target, vehicle=vehicle, variant=variant, reports_root=reports_dir,
                                               progress=tick)
            else:
                result = build_all_reports(target, vehicle=vehicle, variant=variant, reports_root=reports_dir,
                                           progress=tick)
    if pdf:
        index = Path(result["index"])
        with _spinner("printing the PDF"):
            from hhvalid.report.pdf import write_pdf  # late: the CLI starts without the stages

            result["pdf"] = str(write_pdf(index, index.with_name("report.pdf")))
    if as_json:
        _emit(result, True, "")
    else:
        out.print(f"wrote {result['index']}" + (f" and {result['pdf']}" if pdf else ""), markup=False,
                  soft_wrap=True)
        for line in result.get("problems", []):
            err.print(f"section not available: {line}", markup=False, soft_wrap=True)


@app.command()
@_one_line_errors
def validate(campaign: Campaign, variant: str = "hybrid-improved", vehicle: VehicleOpt = None,
             reports_dir: ReportsDir = None, as_json: JsonFlag = False) -> None:
    """The paper's validation tables (test vs model, with ASME V&V 20 uncertainty) → validation.json."""
    func = stage_function("validate_command")
    with _spinner(f"validating {campaign.name} against {variant}"):
        result = func(_campaign(campaign), variant, vehicle, reports_dir)
    _emit(result, as_json, f"validation {campaign.name} ({variant})")


@app.command()
@_one_line_errors
def calibrate(
    campaign: Campaign,
    param: Annotated[list[str] | None, typer.Option("--param", help="NAME[=lo:hi], repeatable "
                                                     "(default: the documented set).")] = None,
    variant: str = "hybrid-improved", vehicle: VehicleOpt = None, reports_dir: ReportsDir = None,
    as_json: JsonFlag = False,
) -> None:
    """Least-squares calibration of named parameters, with CIs → calibration.json + calibrated vehicle."""
    func = stage_function("calibrate_command")
    with _spinner(f"calibrating {campaign.name}"):
        result = func(_campaign(campaign), list(param or []), variant, vehicle, reports_dir)
    _emit(result, as_json, f"calibration {campaign.name}")


@app.command()
@_one_line_errors
def discover(
    campaign: Campaign,
    from_variant: Annotated[str | None, typer.Option(
        "--from-variant", help="Variant preset the search starts from (default: the vehicle file as "
                               "stated; the paper's story starts from hybrid-initial).")] = None,
    vehicle: VehicleOpt = None,
    detectability: Annotated[bool, typer.Option("--detectability", help="Smallest detectable amplitude "
                                                "per mechanism for this campaign's design.")] = False,
    reports_dir: ReportsDir = None, as_json: JsonFlag = False,
) -> None:
    """What the model gets wrong, the named cause, and the held-out gain of each fix → findings.json."""
    func = stage_function("discover_command")
    with _spinner(f"discovering on {campaign.name}"):
        result = func(_campaign(campaign), from_variant, vehicle, detectability, reports_dir)
    _emit(result, as_json, f"findings {campaign.name}")


@app.command()
@_one_line_errors
def simulate(
    cycle: Annotated[str, typer.Option(help="Built-in cycle id or a cycle CSV.")] = "je05-midtown",
    vehicle: Annotated[str, typer.Option(help="Built-in vehicle id or a vehicle .toml file.")] = "paper-truck",
    variant: str = "hybrid-improved",
    stop_start: Annotated[bool, typer.Option("--stop-start", help="Engine stop-start.")] = False,
    out_file: Annotated[Path | None, typer.Option("--out", help="Write the time series (.parquet or .csv).")
                        ] = None,
    as_json: JsonFlag = False,
) -> None:
    """Charge-sustaining simulation of one cycle: km/l, fuel, accumulator energy, trace misses."""
    func = stage_function("simulate_command")
    result = func(cycle, vehicle, variant, stop_start, out_file)
    _emit(result, as_json, f"simulate {cycle} {variant}")


@app.command()
@_one_line_errors
def paper(
    as_json: JsonFlag = False,
    explain: Annotated[bool, typer.Option("--explain", help="Decompose every predictive row: fuel by phase, "
                                          "engine-off time, accumulator energy, friction braking, pressures.")
                       ] = False,
    cycle: Annotated[Path | None, typer.Option("--cycle", help="The official JE05 trace (CSV time_s,speed_kmh) "
                                               "instead of the stand-in; midtown = its 644-1409 s.")] = None,
) -> None:
    """The paper's modelled numbers beside this model's, with the gap."""
    func = stage_function("paper_command")
    with _spinner("reproducing the paper's modelled results") as describe:
        result = func(describe, explain, cycle)
    if as_json:
        _emit(result, True, "")
        return
    cols = ("id", "paper", "model", "gap", "unit", "notes")
    table = Table(title="paper vs model", header_style="bold")
    for col in cols:
        table.add_column(col, overflow="fold")
    for row in result.get("rows", []):
        table.add_row(*(_fmt(row.get(c, "")) for c in cols[:-1]), _paper_note(row))
    out.print(table)
    for lim in result.get("limits", []):
        out.print(f"limit: {lim['description']}: {lim['model']:.1f} {lim['unit']} (row {lim['row']}), "
                  f"accumulator {lim['acc_delivered_mj']:.2f} MJ delivered, {lim['friction_brake_mj']:.2f} MJ "
                  "still braked by friction", markup=False, soft_wrap=True)
    if result.get("cycle_note"):
        out.print(f"cycle note: {result['cycle_note']}", markup=False, soft_wrap=True)
    assumed = result.get("assumed") or []
    if assumed:
        out.print("assumed (not stated by the paper):", markup=False)
    for a in assumed:
        line = f"{a.get('what')} = {a.get('value')}: {a.get('why')}" if isinstance(a, dict) else str(a)
        out.print(f"  - {line}", markup=False, soft_wrap=True)
    for ex in result.get("explain", []):
        m = ex["model"]
        phases = ", ".join(f"{k} {v:.1f}" for k, v in m["fuel_by_phase_g"].items())
        out.print(f"explain {ex['row']} ({ex['run']} vs {ex['reference']}, {ex['cycle']}): fuel {m['fuel_g']:.1f} g "
                  f"= {phases}", markup=False, soft_wrap=True)
        for line in ex["reading"]:
            out.print(f"  - {line}", markup=False, soft_wrap=True)


def _paper_note(row: dict[str, Any]) -> str:
    """A row's notes for the terminal table: the stand-in caveat, which the JSON repeats in full on every
    JE05 row, shortened to a pointer at the cycle note printed below the table."""
    from hhvalid.model.paper import STAND_IN_NOTE  # late: the CLI starts without the model (numba)

    notes = str(row.get("notes", ""))
    if row.get("stand_in") and notes.startswith(STAND_IN_NOTE):
        own = notes[len(STAND_IN_NOTE):].lstrip("; ")
        return "STAND-IN JE05 trace (cycle note below)" + (f"; {own}" if own else "")
    return notes


@app.command()
@_one_line_errors
def sweep(
    cycle: Annotated[str, typer.Option(help="Built-in cycle id or a cycle CSV.")] = "je05",
    precharge_bar: Annotated[str, typer.Option("--precharge-bar", help="a:b:step [bar], both ends included.")
                             ] = "150:300:10",
    volume_l: Annotated[str, typer.Option("--volume-l", help="a:b:step [l], both ends included.")] = "20:50:5",
    displacement_cc: Annotated[str, typer.Option("--displacement-cc", help="comma list [cc/rev].")
                               ] = "60,80,96",
    scheduler: Annotated[str | None, typer.Option(help="Dask scheduler address (default: local processes).")
                         ] = None,
    out_dir: Annotated[Path | None, typer.Option("--out-dir", help="Where the table and plot go.")] = None,
    vehicle: Annotated[str, typer.Option(help="Built-in vehicle id or a vehicle .toml file.")] = "paper-truck",
    variant: Annotated[str, typer.Option(help="Variant swept (default: the paper's specification model).")
                       ] = "hybrid-initial",
    as_json: JsonFlag = False,
) -> None:
    """The paper's Figure 7: fuel saving vs pre-charge and volume, per displacement (charge-sustaining)."""
    func = stage_function("sweep_command")
    parse_range(precharge_bar, "--precharge-bar")  # fail fast with a clear message
    parse_range(volume_l, "--volume-l")
    parse_list(displacement_cc, "--displacement-cc")
    with _spinner("sweeping"):
        result = func(cycle, precharge_bar, volume_l, displacement_cc, scheduler, out_dir, vehicle, variant)
    if out_dir is not None:
        from hhvalid.report.sweep_page import write_sweep_page  # late: the CLI starts without the stages
        result["files"].update(write_sweep_page(result, out_dir))
    _emit(result, as_json, f"sweep {cycle}")


@app.command()
@_one_line_errors
def synth(
    out_dir: Annotated[Path, typer.Argument(help="Folder for the new campaign.")],
    seed: int = 0,
    effect: Annotated[list[str] | None, typer.Option("--effect", help="ID[:k=v,...], repeatable.")] = None,
    rate_hz: Annotated[float, typer.Option("--rate-hz", help="Logger sample rate [Hz].")] = 100.0,
    can_format: Annotated[str, typer.Option("--can-format", help="blf | asc | mf4")] = "blf",
    sessions: Annotated[str, typer.Option(help="Comma list of configurations.")] = "baseline,hybrid",
    cycles: Annotated[int, typer.Option(help="Cycles per session after the warm-up.")] = 2,
    cycle: Annotated[str, typer.Option(help="je05-midtown or a cycle CSV.")] = "je05-midtown",
    truth: Annotated[Path | None, typer.Option(help="Truth JSON (default beside OUT_DIR).")] = None,
    plant: Annotated[str, typer.Option(help="shared (default) | independent (another truck, its own physics "
                                            "and J1939 bus)")] = "shared",
    vehicle: Annotated[str | None, typer.Option(help="Vehicle id or file (default: the plant's truck).")] = None,
    pto_position: Annotated[str | None, typer.Option(
        "--pto-position", help="gearbox_input | gearbox_output (independent plant).")] = None,
    no_clutch_switch: Annotated[bool, typer.Option(
        "--no-clutch-switch", help="Send the clutch switch as J1939 'not available' (independent plant).")] = False,
    coast_down: Annotated[bool, typer.Option(
        "--coast-down", help="End each session with the dyno coast-down (80 km/h, neutral, to 10 km/h).")] = False,
    as_json: JsonFlag = False,
) -> None:
    """A realistic virtual campaign from the rig, optionally with hidden effects."""
    if can_format not in ("blf", "asc", "mf4"):
        raise HhvalidError(f"unknown CAN format {can_format!r}", field="--can-format", hint="use blf, asc or mf4")
    if plant not in ("shared", "independent"):
        raise HhvalidError(f"unknown plant {plant!r}", field="--plant", hint="use shared or independent")
    func = stage_function("synth_command")
    with _spinner(f"driving the virtual rolling road into {out_dir}"):
        result = func(out_dir, seed, list(effect or []), rate_hz, can_format,
                      [x.strip() for x in sessions.split(",") if x.strip()], cycles, cycle, truth,
                      plant, vehicle, pto_position, not no_clutch_switch, coast_down)
    _emit(result, as_json, f"synth {out_dir}")


@app.command()
@_one_line_errors
def export(campaign: Campaign,
           out_dir: Annotated[Path, typer.Option("--out", help="Folder for the Parquet and CSV files.")],
           as_json: JsonFlag = False) -> None:
    """The aligned cycles (canonical signals, SI, flags) as Parquet and CSV."""

    with _spinner(f"exporting {campaign.name}"):
        from hhvalid.export import export_campaign  # late: the CLI starts without the stages
        result = export_campaign(_campaign(campaign), out_dir)
    _emit(result, as_json, f"export {campaign.name}")


# -- vehicle files -----------------------------------------------------------------------------------
vehicle_app = typer.Typer(help="Vehicle files: write a commented template, check one against its data.",
                          no_args_is_help=True)
app.add_typer(vehicle_app, name="vehicle")


@vehicle_app.command("new")
@_one_line_errors
def vehicle_new(
    file: Annotated[Path, typer.Argument(help="The vehicle .toml to write (not overwritten).")],
    from_vehicle: Annotated[str, typer.Option("--from", help="Built-in vehicle id or a .toml to start from.")
                            ] = "paper-truck",
) -> None:
    """Write a vehicle file with every field's unit and meaning, values from --from."""

    if file.suffix != ".toml":
        raise HhvalidError("a vehicle file ends in .toml", file=file)
    if file.exists():
        raise HhvalidError("file exists; not overwritten", file=file, hint="give a new name or delete it first")
    from hhvalid.vehicle import load_vehicle  # late: the CLI starts without the stages
    from hhvalid.vehicletemplate import vehicle_template  # late: the CLI starts without the stages
    text = vehicle_template(load_vehicle(from_vehicle), file.parent)
    atomic_write_text(file, text)
    out.print(f"wrote {file}; edit it, then: hhvalid vehicle check {file}", markup=False, soft_wrap=True)


@vehicle_app.command("check")
@_one_line_errors
def vehicle_check(
    file: Annotated[str, typer.Argument(help="Vehicle .toml file or built-in id.")],
    campaign: Annotated[Path | None, typer.Option("--campaign", help="Campaign whose logged operating points "
                                                  "are checked against the map.")] = None,
    html_out: Annotated[Path | None, typer.Option("--html", help="Write the map page (one offline HTML file).")
                        ] = None,
    as_json: JsonFlag = False,
) -> None:
    """Validate a vehicle file and its data files; print what it implies. Bad data: exit 2 with the row."""

    with _spinner(f"checking {file}"):
        from hhvalid.report.vehicle_page import (
            vehicle_check_command,  # late: the CLI starts without the stages
        )
        result = vehicle_check_command(file, None if campaign is None else _campaign(campaign), html_out)
    if as_json:
        _emit(result, True, "")
        return
    e, lines = result["engine"], [f"vehicle {result['vehicle']} ({file}): valid"]
    lines.append(f"  map {e['map_file']} ({e['scheme']})")
    lines.append(f"  idle fuel at {e['idle_speed_rpm']:.0f} rpm: {e['idle_fuel_g_per_h']:.0f} g/h = "
                 f"{e['idle_fuel_l_per_h']:.2f} l/h bare, {e['idle_fuel_with_accessories_l_per_h']:.2f} l/h "
                 "with the accessory load")
    lines.append(f"  best BSFC {e['best_bsfc_g_per_kwh']:.0f} g/kWh at {e['best_bsfc_speed_rpm']:.0f} rpm, "
                 f"{e['best_bsfc_torque_nm']:.0f} N·m (efficiency {e['best_efficiency']:.1%}); peak torque "
                 f"{e['peak_torque_nm']:.0f} N·m at {e['peak_torque_speed_rpm']:.0f} rpm; rated "
                 f"{e['rated_power_kw']:.1f} kW at {e['rated_speed_rpm']:.0f} rpm")
    for g in result["gears"]:
        lines.append(f"  gear {g['gear']}: ratio {g['total_ratio']:.3f}, top speed {g['top_speed_km_h']:.1f} km/h "
                     f"({g['limited_by']}; governor {g['governor_speed_km_h']:.1f} km/h)")
    for r in result["road_load"]:
        lines.append(f"  road load at {r['speed_km_h']:.0f} km/h: {r['force_n']:.0f} N, {r['power_kw']:.1f} kW "
                     f"at the wheels, {r['engine_power_kw']:.1f} kW at the engine")
    if result["accumulator"]:
        a = result["accumulator"]
        lines.append(f"  accumulator: {a['usable_energy_kj']:.0f} kJ between p_min {a['p_min_bar']:.0f} bar and "
                     f"p_max {a['p_max_bar']:.0f} bar")
    if "campaign" in result and result["campaign"]["n_points"]:
        c = result["campaign"]
        lines.append(f"  campaign: {c['outside_stated_share']:.1%} of {c['n_points']} logged operating points "
                     f"outside the map's stated points, {c['above_full_load_share']:.1%} above full load")
    if "html" in result:
        lines.append(f"  wrote {result['html']}")
    out.print("\n".join(lines), markup=False, soft_wrap=True)


# -- argument grammar --------------------------------------------------------------------------------
def parse_range(text: str, flag: str) -> list[float]:
    """``a:b:step`` → [a, a+step, ..., b] with both ends included (docs/design.md §1)."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return [float(parts[0])]
        if len(parts) != 3:
            raise ValueError
        a, b, step = (float(p) for p in parts)
    except ValueError:
        raise HhvalidError(f"{text!r} is not a range", field=flag, hint="write a:b:step, e.g. 150:300:10") from None
    if step <= 0 or b < a:
        raise HhvalidError(f"{text!r}: need a <= b and step > 0", field=flag)
    n = int(math.floor((b - a) / step + 1e-9))
    values = [a + i * step for i in range(n + 1)]
    if not math.isclose(values[-1], b, rel_tol=0, abs_tol=1e-9 * max(1.0, abs(b))):
        values.append(b)  # both ends are always included, even when step does not divide the span
    return values


def parse_list(text: str, flag: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise HhvalidError(f"{text!r} is not a comma list of numbers", field=flag,
                           hint="e.g. 60,80,96") from None


def main() -> None:  # pragma: no cover - console entry for python -m
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
