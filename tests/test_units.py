import numpy as np
import pytest

from hhvalid import units as u
from hhvalid.errors import ChannelError


@pytest.mark.parametrize(
    "value, unit, dim, expected",
    [
        (36.0, "km/h", u.SPEED, 10.0),                 # 1 km/h = 1/3.6 m/s (exact)
        (1.0, "bar", u.PRESSURE, 1.0e5),               # 1 bar = 1e5 Pa (exact)
        (1.0, "psi", u.PRESSURE, 6894.757293168),      # NIST SP 811: 1 psi = 6894.757 Pa
        (60.0, "rpm", u.ANGULAR_SPEED, 2 * np.pi),     # 1 rpm = 2π/60 rad/s
        (3.6, "l/h", u.VOLUME_FLOW, 1.0e-6),           # 3.6 l/h = 1 ml/s
        (20.0, "degC", u.TEMPERATURE, 293.15),         # 0 °C = 273.15 K (exact)
        (50.0, "%", u.FRACTION, 0.5),
        (1.0, "[ N*m ]", u.TORQUE, 1.0),
    ],
)
def test_to_si(value, unit, dim, expected):
    assert u.to_si(value, unit, dim) == pytest.approx(expected, rel=1e-12)


def test_round_trip_from_si():
    x = np.array([0.0, 12.5, 33.3])
    for unit, dim in (("km/h", u.SPEED), ("bar", u.PRESSURE), ("degC", u.TEMPERATURE), ("rpm", u.ANGULAR_SPEED)):
        assert np.allclose(u.from_si(u.to_si(x, unit, dim), unit, dim), x)


def test_wrong_dimension_names_channel():
    with pytest.raises(ChannelError, match="hp_pressure_pa.*km/h.*speed"):
        u.to_si(1.0, "km/h", u.PRESSURE, where="hp_pressure_pa")


def test_unknown_unit():
    with pytest.raises(ChannelError, match="unknown unit 'furlong/fortnight'"):
        u.to_si(1.0, "furlong/fortnight", u.SPEED, where="vehicle_speed_m_per_s")
