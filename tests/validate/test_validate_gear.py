"""validate counts logged downshifts as an AMT's ETC2 current gear sends them (0 through each shift)."""

from dataclasses import replace

import numpy as np

from hhvalid.drivesignals import shift_events
from hhvalid.validate.cycle import validate_cycle
from hhvalid.validate.simulation import cycle_vehicle

#: an AMT's torque interruption (the neutral the current gear reads through a shift), 0.3-1.5 s
NEUTRAL_S = 0.6


def _with_neutral_shifts(frame, neutral_s: float = NEUTRAL_S):
    """The logged gear with `neutral_s` of 0 at the start of every gear change, as SPN 523 reads."""
    g = frame["gear"].to_numpy(float).copy()
    t = frame.index.to_numpy(float)
    change = np.flatnonzero(np.diff(g) != 0) + 1
    for i in change:
        j = np.searchsorted(t, t[i] + neutral_s)
        g[i:j] = 0.0
    out = frame.copy()
    out["gear"] = g
    return out


def test_downshifts_through_neutral_counted_once(clean_prep):
    prep, _ = clean_prep
    cyc = prep.usable_cycles("baseline")[0]
    veh = cycle_vehicle(prep, "baseline")
    g = cyc.frame["gear"].to_numpy(float)
    assert not (g == 0).any()         # the existing plant logs no neutral: the control
    # the logged downshifts of the clean plant (direct gear changes) are the reference
    direct = shift_events(cyc.frame.index.to_numpy(float), g, cyc.frame["vehicle_speed_m_per_s"].to_numpy(float))
    n_ref = int(np.sum(np.diff(g[np.isfinite(g)]) < 0))
    assert direct.n_downshifts == n_ref > 10 and direct.n_upshifts > 10
    clean = validate_cycle(prep, cyc, veh, sensitivity=False).record
    assert clean.test_downshifts == n_ref

    neutral = replace(cyc, frame=_with_neutral_shifts(cyc.frame))
    gn = neutral.frame["gear"].to_numpy(float)
    # the old count (every drop of the logged gear) reads every upshift through neutral as a downshift
    assert int(np.sum(np.diff(gn) < 0)) >= n_ref + direct.n_upshifts
    rec = validate_cycle(prep, neutral, veh, sensitivity=False).record
    assert rec.test_downshifts == n_ref
