from pathlib import Path

import pytest

from hhvalid.errors import VehicleError
from hhvalid.vehicle import (
    MECHANISM_PARAMETERS,
    builtin_vehicle_ids,
    load_vehicle,
    parameter_names,
    save_vehicle,
)


def test_builtin_paper_truck_loads():
    assert "paper-truck" in builtin_vehicle_ids()
    v = load_vehicle("paper-truck")
    assert v.vehicle.id == "paper-truck"
    assert len(v.driveline.gear_ratios) == 6          # the paper's 6-speed AMT
    assert v.ddpm.displacement_m3_per_rev == pytest.approx(80e-6)  # paper: 80 cc/rev
    assert v.accumulator.volume_m3 == pytest.approx(35e-3)         # paper: 35 l
    assert v.accumulator.precharge_pa == pytest.approx(200e5)      # paper: 200 bar pre-charge


def test_every_mechanism_parameter_exists():
    v = load_vehicle("paper-truck")
    names = set(parameter_names(v))
    for mechanism, params in MECHANISM_PARAMETERS.items():
        for p in params:
            assert p in names, (mechanism, p)


def test_overrides_return_new_vehicle_and_validate():
    v = load_vehicle("paper-truck")
    w = v.with_overrides({"accumulator.tau_s": 60.0, "engine.downshift_fuel_g": 1.5})
    assert w.accumulator.tau_s == 60.0 and w.engine.downshift_fuel_g == 1.5
    assert v.accumulator.tau_s != 60.0                 # the input is not mutated
    with pytest.raises(VehicleError, match="accumulator.tau_s"):
        v.with_overrides({"accumulator.tau_s": -1.0})  # τ must be > 0
    with pytest.raises(VehicleError, match="unknown vehicle parameter 'accumulator.tau'"):
        v.with_overrides({"accumulator.tau": 60.0})


def test_save_and_reload_round_trip(tmp_path):
    v = load_vehicle("paper-truck").with_overrides({"road_load.f0_scale": 1.07})
    out = tmp_path / "sub" / "calibrated.toml"
    save_vehicle(v, out)
    w = load_vehicle(str(out))
    assert w.road_load.f0_scale == pytest.approx(1.07)
    strip = {"base_dir": True, "engine": {"map_file"}}
    assert w.model_dump(exclude=strip) == v.model_dump(exclude=strip)
    wm, vm = w.map_path(), v.map_path()
    if isinstance(vm, Path):  # a file map: the path is rewritten relative to the new file
        assert isinstance(wm, Path) and wm.resolve() == vm.resolve()
    else:
        assert wm == vm
    assert (out.stat().st_mode & 0o777) != 0o600      # readable like any other report file


def test_unknown_builtin_and_bad_file(tmp_path):
    with pytest.raises(VehicleError, match="unknown built-in vehicle 'no-such-truck'"):
        load_vehicle("no-such-truck")
    bad = tmp_path / "bad.toml"
    bad.write_text("schema_version = 1\n[vehicle]\nid = 'x'\n")
    with pytest.raises(VehicleError, match="bad.toml"):
        load_vehicle(str(bad))
