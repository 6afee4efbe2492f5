"""The shared plant's controller through a shift: leave the mode and re-enter past the hysteresis, or
resume it after the neutral phase (``shift_resume``: the paper's DDPM controller adjusts its valve timing
ahead of predicted gear shifts: doi 10.1177/09544070211026196, on the DDPM's control)."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.cycles import load_cycle
from hhvalid.errors import HhvalidError
from hhvalid.model.variants import apply_variant
from hhvalid.rig import plant as P
from hhvalid.rig import session, synth_campaign
from hhvalid.rig.truck import P_P_MAX, build_truck
from hhvalid.vehicle import load_vehicle


def _braking_shifts(resume: bool) -> tuple[int, int, float]:
    """(regenerating shifts still braking below p_max after the neutral phase, of them regenerating again
    5 ms later, energy absorbed [J]) over one JE05-midtown cycle."""
    veh = apply_variant(load_vehicle("paper-truck"), "hybrid-improved")
    truck = build_truck(veh, "hybrid", logger_power_w=300.0, shift_resume=resume)
    run = session.run_session(truck, load_cycle("je05-midtown"), 1, 0.005, np.random.default_rng(3), warmup=False)
    s = run.states
    mode, neutral = s[:, P.O_MODE], s[:, P.O_SHIFTING] == 2
    assert np.all(mode[neutral] == P.MODE_IDLE)  # the DDPM idles with the clutch open, either way
    starts = np.flatnonzero(neutral[1:] & ~neutral[:-1]) + 1
    ends = np.flatnonzero(~neutral[1:] & neutral[:-1]) + 1
    braking = resumed = 0
    for a, b in zip(starts, ends):
        k = b + 1
        if mode[a - 1] == P.MODE_REGEN and s[k, P.O_F_CMD] < -2000.0 and s[k, P.O_P_HP] < truck.params[P_P_MAX]:
            braking += 1
            resumed += int(mode[k] == P.MODE_REGEN)
    return braking, resumed, float(s[-1, P.O_E_ABSORBED])


def test_a_resuming_controller_regenerates_again_after_every_braking_shift():
    n_drop, back_drop, e_drop = _braking_shifts(False)
    n_keep, back_keep, e_keep = _braking_shifts(True)
    assert n_keep >= 10 and back_keep == n_keep
    # leaving the mode, the controller stays idle after a shift near the top of the pressure window
    assert back_drop < n_drop
    assert e_keep > 1.01 * e_drop  # 3.7 % more absorbed on this cycle


def test_shift_resume_is_the_shared_plants_setting(tmp_path):
    with pytest.raises(HhvalidError, match="shift_resume"):
        synth_campaign(tmp_path / "c", plant="independent", shift_resume=True)
