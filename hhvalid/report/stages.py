"""Late binding to the pipeline stages, and running them so that one failure does not stop a report.

The report and the command line call each stage through :func:`stage_function`, which imports it when it
is first needed. A stage that is not installed (its module or function is missing) raises
:class:`StageUnavailable`, a :class:`~hhvalid.errors.HhvalidError` with a one-line reason; any other
import error inside a stage is a real bug and propagates.
"""

from __future__ import annotations

import importlib
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

from hhvalid.errors import HhvalidError

Status = Literal["ok", "unavailable", "failed", "skipped"]

#: stage name → (module, function); the public entry points the stages promise (docs/architecture.md)
STAGES: dict[str, tuple[str, str]] = {
    "check": ("hhvalid.check", "check_campaign"),
    "prepare": ("hhvalid.pipeline", "prepare_campaign"),
    "validate": ("hhvalid.validate", "validate_campaign"),
    "validate_command": ("hhvalid.validate.commands", "validate_command"),
    "calibrate": ("hhvalid.calibrate", "calibrate_campaign"),
    "calibrate_command": ("hhvalid.calibrate.commands", "calibrate_command"),
    "discover": ("hhvalid.discover", "discover_campaign"),
    "discover_command": ("hhvalid.discover.commands", "discover_command"),
    "simulate_command": ("hhvalid.model.commands", "simulate_command"),
    "paper_command": ("hhvalid.model.commands", "paper_command"),
    "sweep_command": ("hhvalid.model.commands", "sweep_command"),
    "synth_command": ("hhvalid.rig.commands", "synth_command"),
}


class StageUnavailable(HhvalidError):
    """A pipeline stage is not part of this installation yet."""


def stage_function(name: str) -> Callable[..., Any]:
    """The callable behind stage ``name``; :class:`StageUnavailable` when it is not installed."""
    module_name, func_name = STAGES[name]
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        # only a missing stage module means "not available"; a missing third-party package inside a
        # present stage is an installation problem and says so
        missing = exc.name or ""
        if module_name == missing or module_name.startswith(missing + "."):
            raise StageUnavailable(f"{module_name}.{func_name} is not available yet",
                                   hint="this stage is not part of this installation") from None
        raise HhvalidError(f"{module_name} needs the package {missing!r}",
                           hint='run pip install -e ".[test]"') from exc
    func = getattr(module, func_name, None)
    if func is None:
        raise StageUnavailable(f"{module_name}.{func_name} is not available yet",
                               hint="this stage is not part of this installation")
    return func  # type: ignore[no-any-return]


def stage_available(name: str) -> bool:
    try:
        stage_function(name)
    except HhvalidError:
        return False
    return True


@dataclass(frozen=True)
class StageOutcome:
    """What one stage gave the report: its value, or why there is none."""

    stage: str
    status: Status
    value: Any = None
    reason: str | None = None
    seconds: float = float("nan")
    detail: str | None = field(default=None, repr=False)  # traceback, for -v

    @property
    def ok(self) -> bool:
        return self.status == "ok"


def run_stage(stage: str, func: Callable[[], Any]) -> StageOutcome:
    """Run ``func`` and wrap its result; a user error or a bug becomes a failed outcome, not a crash."""
    t0 = time.perf_counter()
    try:
        value = func()
    except StageUnavailable as exc:
        return StageOutcome(stage, "unavailable", reason=exc.one_line(), seconds=time.perf_counter() - t0)
    except HhvalidError as exc:
        return StageOutcome(stage, "failed", reason=exc.one_line(), seconds=time.perf_counter() - t0,
                            detail=traceback.format_exc())
    except Exception as exc:  # a stage bug must not cost the user the rest of the report
        return StageOutcome(stage, "failed", reason=f"{type(exc).__name__}: {exc}".splitlines()[0],
                            seconds=time.perf_counter() - t0, detail=traceback.format_exc())
    return StageOutcome(stage, "ok", value=value, seconds=time.perf_counter() - t0)


def skipped(stage: str, because: StageOutcome) -> StageOutcome:
    """The outcome of a stage that could not run because an earlier one did not."""
    return StageOutcome(stage, "skipped", reason=f"needs {because.stage}: {because.reason}")
