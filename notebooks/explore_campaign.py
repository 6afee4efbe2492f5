# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Exploring a campaign
#
# From raw logs to aligned, fuel-calibrated cycles: what was logged, what the quality checks flagged,
# how the cycles were cut, how the CAN fuel rate was calibrated against the dispensed fuel, and where
# the fuel's energy went. Everything here is a call into `hhvalid`; the notebook holds no logic of its own.
#
# Set `HHVALID_CAMPAIGN` to explore another campaign folder.

# %% tags=["parameters"]
import os
from pathlib import Path

CAMPAIGN = Path(os.environ.get("HHVALID_CAMPAIGN", "../raw_logs/sample-je05-midtown"))

# %%
from hhvalid.pipeline import prepare_campaign

prep = prepare_campaign(CAMPAIGN)  # decoded sessions come from the Parquet cache after the first run
print(f"campaign {prep.manifest.campaign}: {len(prep.sessions)} sessions, "
      f"{len(prep.usable_cycles())} usable cycles")
for q in prep.quarantine:  # sessions or cycles left out, with the reason
    print("left out:", q.what, q.reason)

# %% [markdown]
# ## Sessions, clock offsets and quality flags
# Flags mark samples; nothing is removed.

# %%
from hhvalid.report.sections import flag_counts

for s in prep.sessions:
    co = s.clock_offset
    print(s.session_id, s.configuration, f"{len(s.frame)} samples at {s.raster_s} s,",
          "CAN offset", "n/a" if co is None else f"{co.offset_s:+.3f} ± {co.u_s:.3f} s ({co.method})")
    for signal, reason, n, share in flag_counts(s):
        print(f"    {signal}: {reason}: {n} samples ({share:.2f} %)")

# %% [markdown]
# ## Cycles: segmentation, J2951 drive quality, fuel

# %%
from hhvalid.export import cycle_index

cycles = cycle_index(prep)
cycles[["key", "usable", "quarantined", "excluded", "measured_fuel_kg", "lag_s"]
       + [c for c in cycles.columns if c.startswith("j2951_")]]

# %% [markdown]
# ## Fuel fit: dispensed = a · ∫CAN dt + b · T

# %%
from hhvalid.report import figures

fit = prep.fuel_fit
print(f"a = {fit.a:.4f} (95% CI {fit.a_ci[0]:.4f}–{fit.a_ci[1]:.4f}), b kept: {fit.b_kept} ({fit.b_test})")
pts = fit.points
figures.fuel_fit(pts["can_integral_kg"].to_numpy(), pts["dispensed_kg"].to_numpy(), pts["fitted_kg"].to_numpy(),
                 [str(k) for k in pts.get("key", pts.index)], fit.a, fit.a_ci, "Fuel fit")

# %% [markdown]
# ## Speed demand vs measured, first hybrid cycle

# %%
c = prep.usable_cycles("hybrid")[0]
figures.speed_trace(c.frame.index.to_numpy(), c.frame["demand_speed_m_per_s"].to_numpy(),
                    c.frame["vehicle_speed_m_per_s"].to_numpy(), c.key)

# %% [markdown]
# ## Energy flow per configuration (from the logs)

# %%
from hhvalid.report.energy_flow import NODES, sankey_links
from hhvalid.report.sections import configuration_flows
from hhvalid.units import MJ

for conf, (flow, n) in configuration_flows(prep).items():
    print(f"{conf} ({n} cycles): fuel {flow.fuel_j / MJ:.2f} MJ, engine work {flow.engine_work_j / MJ:.2f} MJ, "
          f"accumulator delivered {flow.accumulator_delivered_j / MJ:.2f} MJ ({flow.accumulator_basis})")
flows = configuration_flows(prep)
conf = "hybrid" if "hybrid" in flows else next(iter(flows))
figures.sankey(NODES, [(s, d, v / MJ) for s, d, v in sankey_links(flows[conf][0])], f"{conf}: energy flow", "MJ")
