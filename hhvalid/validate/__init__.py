"""Validation: the paper's tables from test data, with ASME V&V 20 uncertainty.

``validate_campaign(prep, variant="hybrid-improved", vehicle=None) -> ValidationResult``
(:mod:`hhvalid.validate.campaign`), a frozen record whose blocks are the typed records of
:mod:`hhvalid.validate.records` (each comparison a :class:`~hhvalid.stats.comparison.VV20`);
``ValidationResult.to_json()`` is ``validation.json`` and
``ValidationResult.traces`` holds, per cycle key, a frame of ``time_s``, ``test_fuel_kg``/``model_fuel_kg``
(cumulative), ``test_hp_pressure_pa``/``model_hp_pressure_pa``, ``test_gear``/``model_gear``,
``test_speed_m_per_s`` for the report. ``hhvalid.validate.commands.validate_command`` writes the file.

Each cycle is simulated on its measured speed, the campaign's dyno coefficients, the model's own gear
strategy and from the measured start pressure (:mod:`hhvalid.validate.simulation`). E = S − D and
u_val = √(u_num² + u_input² + u_D²); "resolved" means |E| > 2·u_val; all three are computed by
:class:`~hhvalid.stats.comparison.VV20` alone.

``validation.json`` keys (``schema_version`` 1); percentages are of the test value; null = not available:

- ``schema_version``, ``campaign``, ``variant``, ``vehicle``, ``calibration_level`` (0: the vehicle's
  parameters as given), ``fuel_fit`` (a, a_se, b_kg_per_s, b_kept, b_test, n, residual_se_kg).
- ``configurations.<baseline|hybrid>``: ``test_km_per_l``, ``model_km_per_l`` (means over cycles),
  ``error_pct`` (model vs test), ``u_val_pct`` with ``u_D_pct``, ``u_input_pct``, ``u_num_pct``,
  ``resolved``, ``n_cycles``, ``repeatability_cov_pct`` (CoV of test km/l), ``distance_cov_pct``;
  hybrid: ``corrected.{test_km_per_l, model_km_per_l, error_pct}`` (zero net stored-energy change,
  SAE J2711 style); ``cycles[]`` one row per cycle: ``key``, ``session``, ``cycle``, ``distance_m``,
  ``test_fuel_kg``, ``model_fuel_kg``, ``test_km_per_l``, ``model_km_per_l``, ``error_pct``,
  ``u_val_pct``, ``u_D_pct``, ``u_input_pct``, ``u_num_pct``, ``resolved``, ``model_downshifts``,
  ``test_downshifts``, ``trace_miss_s``, ``j2951``; hybrid rows add ``corrected`` (with the test and model
  ``*_stored_change_j``) and ``accumulator`` (``method``, ``test_|model_delivered_j``,
  ``test_|model_absorbed_j``, ``u_D_j``, ``u_input_j``, ``u_num_j``, ``test_|model_closure_pct``).
- ``improvement``: ``test_pct``, ``model_pct`` (FE_h/FE_b − 1 of the means), ``error_points``
  (model − test), ``error_rel_pct`` ((model − test)/test), ``u_val_pct`` (points) with its parts,
  ``u_test_pct`` and ``test_ci_pct`` (±2u, with the cycle-to-cycle scatter), ``resolved``,
  ``corrected.{test_pct, model_pct, error_points, error_rel_pct}``.
- ``accumulator_energy``: energy delivered by the accumulator (motoring), mean per hybrid cycle:
  ``test_mj``, ``model_mj``, ``error_pct``, ``u_val_pct``, ``resolved``, ``method`` ("hydraulic ∫Δp·Q",
  or "shaft ∫T·ω (only torque logged)", the model then read at its DDPM shaft too),
  ``absorbed.{test_mj, model_mj, error_pct}`` (regeneration),
  ``closure.{test_pct, model_pct}`` ((absorbed − delivered − Δstored)/absorbed).
- ``cooling``: ``tau_s``, ``tau_ci_s`` (pooled over the hybrid sessions), ``model_tau_s``, ``method``,
  ``sessions[]`` (``session``, ``tau_s``, ``tau_ci_s``, ``wall_temp_k``, ``n_windows``,
  ``rms_residual_bar``, ``windows[]`` with ``t_start_s``, ``t_end_s``, ``p_start_bar``, ``sag_test_bar``,
  ``sag_fit_bar``, ``sag_model_bar``, ``p_inf_bar``, ``gas_temp_start_k``), ``windows[]`` (plot arrays:
  ``session``, ``t_start_s``, ``time_s``, ``test_pa``, ``model_pa``), ``precharge[]`` (per session:
  ``estimate_bar``, ``ci_bar``, ``stated_bar``, ``n_events``, ``differs``, ``per_event_bar``).
- ``repeatability.<configuration>.{fe_cov_pct, distance_cov_pct}``.
"""

from hhvalid.validate.campaign import SCHEMA_VERSION, ValidationResult, validate_campaign
from hhvalid.validate.simulation import cycle_vehicle, simulate_cycle

__all__ = ["SCHEMA_VERSION", "ValidationResult", "cycle_vehicle", "simulate_cycle", "validate_campaign"]
