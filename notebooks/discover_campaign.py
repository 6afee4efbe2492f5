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
# # Discovering what the model gets wrong
#
# Residuals of the model against the test, screened against the mechanism catalogue; a mechanism is
# accepted only when it improves held-out cycles, has the physical sign, beats its placebo and survives
# the Holm correction. Measurement-chain effects are reported apart. `HHVALID_CAMPAIGN` selects the campaign.

# %% tags=["parameters"]
import os
from pathlib import Path

CAMPAIGN = Path(os.environ.get("HHVALID_CAMPAIGN", "../raw_logs/sample-je05-midtown"))
FROM_VARIANT = "hybrid-initial"

# %%
from hhvalid.discover import discover_campaign
from hhvalid.pipeline import prepare_campaign

prep = prepare_campaign(CAMPAIGN)
result = discover_campaign(prep, from_variant=FROM_VARIANT)
findings = result.to_json()
print("accepted:", [f["mechanism"] for f in findings["findings"]] or "none")

# %% [markdown]
# ## Accepted mechanisms, their fitted parameter and held-out gain

# %%
for f in findings["findings"]:
    print(f["mechanism"], f.get("parameter"), f.get("gain"))

# %% [markdown]
# ## Rejected candidates and why

# %%
for r in findings.get("rejected", []):
    print(f"{r.get('mechanism', r.get('candidate'))}: {r.get('why')}")

# %% [markdown]
# ## Measurement chain (CAN clock, CAN fuel gain, logger power)

# %%
for m in findings.get("measurement", []):
    print(f"{m['id']}: estimate {m['estimate']:.4g} vs stated {m['stated']:.4g}, CI {m['ci']}, "
          f"significant: {m['significant']}")

# %% [markdown]
# ## Residual structure no mechanism explains

# %%
for u in findings.get("unexplained", []):
    print(u.get("statement", u))

# %% [markdown]
# ## The evidence plots, as in the report

# %%
from hhvalid.report.sections_results import evidence_blocks

blocks = evidence_blocks(findings.get("evidence"), {f["mechanism"] for f in findings["findings"]})
figs = [b.figure for b in blocks if hasattr(b, "figure")]
figs[0] if figs else print("no epoch evidence")
