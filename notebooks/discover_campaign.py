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
print("accepted:", result.mechanisms or "none")

# %% [markdown]
# ## Accepted mechanisms, their fitted parameter and held-out gain

# %%
for f in result.findings:
    p, g = f.parameter, f.gain
    print(f"{f.mechanism}: {p.name} {p.from_value} → {p.value} (95 % interval {p.ci}); "
          f"held-out {g.metric} {g.before} → {g.after}")

# %% [markdown]
# ## Rejected candidates and why

# %%
for r in result.rejected:
    print(f"{r.mechanism}: {r.why}")

# %% [markdown]
# ## Measurement chain (CAN clock, CAN fuel gain, logger power)

# %%
for m in result.measurement:
    print(f"{m.id}: estimate {m.estimate} vs stated {m.stated} [{m.unit}], CI {m.ci}, significant: {m.significant}")

# %% [markdown]
# ## Residual structure no mechanism explains

# %%
for u in result.unexplained:
    print(u.statement)

# %% [markdown]
# ## The evidence plots, as in the report

# %%
from hhvalid.report.sections_results import evidence_blocks

blocks = evidence_blocks(result.evidence, set(result.mechanisms))
figs = [b.figure for b in blocks if hasattr(b, "figure")]
figs[0] if figs else print("no epoch evidence")
