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
# # Calibrating the model on a campaign
#
# Least squares over named model parameters shared across cycles, with bounds and confidence intervals;
# the calibration and validation cycles are disjoint and named. Then the model is validated again with
# the calibrated vehicle. `HHVALID_CAMPAIGN` selects the campaign.

# %% tags=["parameters"]
import os
from pathlib import Path

CAMPAIGN = Path(os.environ.get("HHVALID_CAMPAIGN", "../raw_logs/sample-je05-midtown"))
VARIANT = "hybrid-improved"
PARAMS = None  # None: the documented default set; or e.g. ["road_load.f0_scale=0.8:1.2"]

# %%
from hhvalid.calibrate import calibrate_campaign
from hhvalid.pipeline import prepare_campaign

prep = prepare_campaign(CAMPAIGN)
cal = calibrate_campaign(prep, PARAMS, variant=VARIANT)
result = cal.to_json()
print("keys:", sorted(result))

# %% [markdown]
# ## Fitted parameters with their confidence intervals

# %%
params = result.get("parameters", [])
if isinstance(params, dict):
    params = [{"name": k, **v} for k, v in params.items()]
for p in params:
    print(p)

# %% [markdown]
# ## Calibration / validation split

# %%
print(result.get("split"))

# %% [markdown]
# ## Held-out cycles before and after calibration
# `cal.vehicle` is the calibrated vehicle; `hhvalid report` writes it as
# `reports/<campaign>/calibrated-vehicle.toml`, which `validate`, `simulate` and `report` take with `--vehicle`.

# %%
hold = result.get("holdout", {})
print("held out:", hold.get("cycles"))
for cyc, before in hold.get("before", {}).get("fuel_error_pct", {}).items():
    after = hold.get("after", {}).get("fuel_error_pct", {}).get(cyc)
    print(f"{cyc}: model error {before:+.2f} % → {after:+.2f} %")
