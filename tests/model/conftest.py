"""Shared fixtures for the model tests: the shipped truck and the JE05-midtown stand-in at 10 Hz."""

from __future__ import annotations

import numpy as np
import pytest

from hhvalid.cycles import load_cycle, resample
from hhvalid.vehicle import Vehicle, load_vehicle


@pytest.fixture(scope="session")
def truck() -> Vehicle:
    return load_vehicle("paper-truck")


@pytest.fixture(scope="session")
def midtown() -> tuple[np.ndarray, np.ndarray]:
    c = resample(load_cycle("je05-midtown"), 0.1)
    return np.asarray(c.time_s), np.asarray(c.speed_m_per_s)


def ramp_trace(v_max: float = 10.0, accel: float = 0.5, cruise_s: float = 30.0, stop_s: float = 60.0,
               step_s: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """Accelerate, cruise, brake to a stop and stand still: a short synthetic trace."""
    t_acc = v_max / accel
    t = np.arange(0.0, 2 * t_acc + cruise_s + stop_s + step_s / 2, step_s)
    v = np.clip(np.minimum(t * accel, v_max), 0, None)
    t_brake = t_acc + cruise_s
    v = np.where(t > t_brake, np.clip(v_max - (t - t_brake) * accel, 0.0, None), v)
    return t, v


def default_map_slope(speed_rpm):  # noqa: ANN001, ANN201
    """Willans slope e(n) of the default map: 0.41 up to 1000 rpm, rising linearly to 0.45 at 2200 rpm
    (hhvalid/data/engine/make_default_map.py, ``willans_slope``), before its 7 % drop at full BMEP."""
    return 0.41 + 0.04 * np.clip((np.asarray(speed_rpm, float) - 1000.0) / 1200.0, 0.0, 1.0)


@pytest.fixture(scope="session")
def map_slope():  # noqa: ANN201
    """:func:`default_map_slope` handed over as a fixture."""
    return default_map_slope


def default_map_friction_pa(speed_rpm):  # noqa: ANN001, ANN201
    """Friction mean effective pressure of the default map: 0.68 bar + 0.06 bar·(n/1000 rpm)²
    (make_default_map.py, ``friction_mep_pa``)."""
    return 0.68e5 + 0.06e5 * (np.asarray(speed_rpm, float) / 1000.0) ** 2


@pytest.fixture(scope="session")
def map_friction():  # noqa: ANN201
    """:func:`default_map_friction_pa` handed over as a fixture."""
    return default_map_friction_pa


@pytest.fixture(scope="session")
def make_ramp():  # noqa: ANN201
    """The :func:`ramp_trace` builder (test modules are not a package, so it is handed over as a fixture)."""
    return ramp_trace
