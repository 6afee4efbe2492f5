"""The datalogger's fuel share the fuel stage books, against each rig plant's own truth.

Both plants charge the logger as their engine burns it: the fuel map at the operating point with and
without the logger's torque. The independent plant reads the vehicle file's map through its own smoothing
spline, the model through its bilinear grid, so only the independent plant can show a booking that merely
repeats the model's engine.
"""

from __future__ import annotations

import pytest

from hhvalid.pipeline import prepare_campaign

#: measured over seeds 0 and 1: shared 0.5–2.4 % (the fuelled samples within one 1 % torque bit of the
#: motoring curve, booked as cut), independent 0.4–3.5 % (its ECU's torque estimate, 0.98 × the truth
#: + 1 %, read into the map, and the map's two readings). The Willans line was 2.3–3.7 % low on the shared
#: plant and 13–15 % high on the independent one; the map read with cuts at one bit above the stated
#: motoring curve, which that ECU's offset hides, 3.9–5.4 % high
TOLERANCE = {"shared": 0.03, "independent": 0.05}


@pytest.mark.parametrize("plant", ["shared", "independent"])
def test_the_loggers_fuel_agrees_with_the_plants_truth(plant, rig_campaign, ingest_cache):
    folder, truth = rig_campaign(effects={}, seed=0, plant=plant)
    prep = prepare_campaign(folder, cache_dir=ingest_cache / folder.name)
    tc = {(sid, c["index"]): c for sid, s in truth["sessions"].items() for c in s["cycles"]}
    measured = [c for c in prep.cycles if c.index > 0 and c.logger_fuel_kg is not None]
    assert len(measured) == 4
    for c in measured:
        t = tc[(c.session_id, c.index)]["logger_fuel_kg"]
        assert c.logger_fuel_kg == pytest.approx(t, rel=TOLERANCE[plant]), (c.key, c.logger_fuel_kg, t)
