"""Calibration: least squares over named model parameters shared across cycles, with CIs and a split.

``calibrate_campaign(prep, params=None, variant="hybrid-improved", split=None) -> CalibrationResult``
(:mod:`hhvalid.calibrate.campaign`, default parameter set and split rule there);
``fit_parameters(prep, cycles, params, base_vehicles, residual_fn=None) -> FitResult``
(:mod:`hhvalid.calibrate.fit`, the machinery discovery reuses); the model-free optimiser with its
intervals is :mod:`hhvalid.stats.least_squares`. ``hhvalid.calibrate.commands.calibrate_command``
writes ``reports/<campaign>/calibration.json`` and ``calibrated-vehicle.toml``. The results are frozen
records (``CalibrationResult`` with its ``Holdout`` and ``HoldoutScore``, ``FitResult`` with a ``CycleFit``
per cycle); ``to_json()`` writes the keys below.

``calibration.json`` keys (``schema_version`` 1): ``campaign``, ``variant``, ``calibration_level``
(FASTSim: 0 parameters only, 1 cycle aggregates, 2 time-resolved traces, 3 with thermal) and
``calibration_level_text``; ``parameters.<name>.{value, ci, se, stated, bounds, at_bound,
identifiable}``; ``split.{calibration, validation}`` (cycle keys); ``holdout.{cycles, before, after,
improved}`` (``cost_per_cycle``, ``fuel_rms_error_pct``, ``fuel_error_pct`` per cycle, before and after
calibration); ``fit.{cov, level, cycles, residuals, success, message, nfev, n_eff, s2, ci_method}``;
``notes``; ``vehicle_file``.
"""

from hhvalid.calibrate.campaign import DEFAULT_PARAMETERS, CalibrationResult, calibrate_campaign
from hhvalid.calibrate.fit import FitResult, fit_parameters

__all__ = ["DEFAULT_PARAMETERS", "CalibrationResult", "FitResult", "calibrate_campaign", "fit_parameters"]
