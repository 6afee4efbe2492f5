"""The core loop calls its component steps in the stated order (limits → demand → split → solve →
integrate) and holds no physics of its own (hhvalid.model.core, hhvalid.model.steps)."""

from __future__ import annotations

import ast
import inspect
import json
import os
import subprocess
import sys
import textwrap

import numpy as np

from hhvalid.model import apply_variant, core, simulate
from hhvalid.model.steps import integrate

# the order docs/architecture.md and the core's docstring state, as the names the loop calls
STATED_ORDER = ("gear_step", "pm_limits",    # limits
                "demand_step",               # demand
                "split",                     # split (the controller)
                "ddpm_step", "engine_step",  # solve
                "integrate_step")            # integrate


def _loop_calls(source: str) -> list[str]:
    """Names of the functions the ``for`` loop of ``run_core`` in ``source`` calls, in source order."""
    fn = next(n for n in ast.walk(ast.parse(source)) if isinstance(n, ast.FunctionDef) and n.name == "run_core")
    loop = next(n for n in fn.body if isinstance(n, ast.For))
    calls = [n for stmt in loop.body for n in ast.walk(stmt) if isinstance(n, ast.Call)]
    calls.sort(key=lambda c: (c.lineno, c.col_offset))
    return [c.func.id if isinstance(c.func, ast.Name) else ast.unparse(c.func) for c in calls]


def test_loop_source_calls_only_the_steps_in_order() -> None:
    source = textwrap.dedent(inspect.getsource(core))
    # nothing but the steps: no table lookup, gas step or other physics in the orchestrator
    assert _loop_calls(source) == list(STATED_ORDER)


def test_order_check_fails_on_a_reordered_loop() -> None:
    """Control: the check above sees a loop that solves before the controller has split the demand."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(core)))
    fn = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "run_core")
    body = next(n for n in fn.body if isinstance(n, ast.For)).body
    i_split, i_ddpm = (next(i for i, st in enumerate(body) if f"{name}(" in ast.unparse(st))
                       for name in ("split", "ddpm_step"))
    body[i_split], body[i_ddpm] = body[i_ddpm], body[i_split]
    assert _loop_calls(ast.unparse(tree)) != list(STATED_ORDER)


_RECORD_CALLS = """
import json, sys
import numpy as np
from hhvalid.model import apply_variant, core, simulate
from hhvalid.vehicle import load_vehicle

calls = []
def recording(name, fn):
    def wrapped(*args):
        calls.append(name)
        return fn(*args)
    return wrapped
for name in {names!r}:
    setattr(core, name, recording(name, getattr(core, name)))
t = np.arange(0.0, 40.05, 0.5)
v = np.clip(np.minimum(0.6 * t, 9.0) - np.clip(t - 25.0, 0.0, None) * 0.8, 0.0, None)
res = simulate(apply_variant(load_vehicle("paper-truck"), "hybrid-improved"), t, v, initial_pressure_pa=250e5)
json.dump({{"calls": calls, "series": {{c: res.series[c].astype(float).tolist() for c in res.series.columns}}}},
          sys.stdout)
"""


def test_steps_run_in_the_stated_order_every_interval(truck) -> None:  # noqa: ANN001
    """The pure-Python loop (numba's JIT off) records each step call: per interval the stated order, once
    each; and it computes what the compiled loop computes."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", _RECORD_CALLS.format(names=STATED_ORDER)], env=env,
                         capture_output=True, text=True, check=True)
    got = json.loads(out.stdout)
    t = np.arange(0.0, 40.05, 0.5)
    n = t.size - 1
    assert got["calls"] == list(STATED_ORDER) * n
    v = np.clip(np.minimum(0.6 * t, 9.0) - np.clip(t - 25.0, 0.0, None) * 0.8, 0.0, None)
    res = simulate(apply_variant(truck, "hybrid-improved"), t, v, initial_pressure_pa=250e5)
    series = res.series
    assert (series["mode"] == 1).any() and (series["mode"] == 2).any()  # the trace regenerates and motors
    assert series["downshift"].any()
    for col in series.columns:
        # the same IEEE operations in the same order; 1e-12 relative covers a libm exp/pow that Python and
        # LLVM may call through different entry points (last-bit differences, not model differences)
        np.testing.assert_allclose(got["series"][col], series[col].astype(float).to_numpy(), rtol=1e-12,
                                   atol=1e-12, err_msg=col)


def test_output_rows_are_named_once() -> None:
    assert len(integrate.OUT_NAMES) == len(set(integrate.OUT_NAMES)) == 16
    assert core.OUT_NAMES is integrate.OUT_NAMES
    assert len(integrate.TOTAL_NAMES) == 8
