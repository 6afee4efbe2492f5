"""The one place where units are converted to SI.

Every unit string found in a logger file, a DBC or a manifest goes through :func:`to_si`. Unit strings
are normalised (case of prefixes kept, spaces and brackets dropped) and looked up in ``_UNITS``, which
maps each to its SI dimension, a factor and an offset: ``si = value * factor + offset``.
"""

from __future__ import annotations

import numpy as np

from hhvalid.errors import ChannelError

# dimension names used by hhvalid.signals
SPEED = "speed"
ANGULAR_SPEED = "angular_speed"
PRESSURE = "pressure"
TORQUE = "torque"
VOLUME_FLOW = "volume_flow"
MASS_FLOW = "mass_flow"
TEMPERATURE = "temperature"
VOLTAGE = "voltage"
CURRENT = "current"
FRACTION = "fraction"
DIMENSIONLESS = "dimensionless"
TIME = "time"
MASS = "mass"
VOLUME = "volume"
POWER = "power"
ENERGY = "energy"
LENGTH = "length"

# Conversion factors, one table. Sources: SI brochure (BIPM 2019) and exact definitions
# (1 km/h = 1/3.6 m/s; 1 bar = 1e5 Pa; 1 psi = 6894.757293168 Pa; 1 rpm = 2*pi/60 rad/s).
KMH = 1.0 / 3.6
RPM = 2.0 * np.pi / 60.0
BAR = 1.0e5
PSI = 6894.757293168
L_PER_H = 1.0e-3 / 3600.0
ML = 1.0e-6
LITRE = 1.0e-3
CC = 1.0e-6
ZERO_CELSIUS_K = 273.15
G = 1.0e-3
MJ = 1.0e6
KW = 1.0e3
# the same factors the other way round, for the numbers people read (exact where the forward factor is not)
G_PER_KG = 1.0e3
L_PER_M3 = 1.0e3
M_PER_KM = 1.0e3
KMH_PER_M_PER_S = 3.6
G_PER_H_PER_KG_PER_S = 3.6e6
S_PER_H = 3600.0

_UNITS: dict[str, tuple[str, float, float]] = {
    # speed
    "m/s": (SPEED, 1.0, 0.0), "km/h": (SPEED, KMH, 0.0), "kph": (SPEED, KMH, 0.0), "kmh": (SPEED, KMH, 0.0),
    "mph": (SPEED, 0.44704, 0.0),
    # angular speed
    "rad/s": (ANGULAR_SPEED, 1.0, 0.0), "rpm": (ANGULAR_SPEED, RPM, 0.0), "1/min": (ANGULAR_SPEED, RPM, 0.0),
    "min-1": (ANGULAR_SPEED, RPM, 0.0), "u/min": (ANGULAR_SPEED, RPM, 0.0),
    # pressure
    "pa": (PRESSURE, 1.0, 0.0), "kpa": (PRESSURE, 1.0e3, 0.0), "mpa": (PRESSURE, 1.0e6, 0.0),
    "bar": (PRESSURE, BAR, 0.0), "mbar": (PRESSURE, 100.0, 0.0), "psi": (PRESSURE, PSI, 0.0),
    # torque
    "nm": (TORQUE, 1.0, 0.0), "n*m": (TORQUE, 1.0, 0.0), "n.m": (TORQUE, 1.0, 0.0), "n m": (TORQUE, 1.0, 0.0),
    "knm": (TORQUE, 1.0e3, 0.0),
    # flows
    "l/h": (VOLUME_FLOW, L_PER_H, 0.0), "m3/s": (VOLUME_FLOW, 1.0, 0.0), "l/min": (VOLUME_FLOW, 1.0e-3 / 60.0, 0.0),
    "ml/s": (VOLUME_FLOW, ML, 0.0),
    "kg/s": (MASS_FLOW, 1.0, 0.0), "g/s": (MASS_FLOW, G, 0.0), "kg/h": (MASS_FLOW, 1.0 / 3600.0, 0.0),
    "g/h": (MASS_FLOW, G / 3600.0, 0.0),
    # temperature
    "k": (TEMPERATURE, 1.0, 0.0), "degc": (TEMPERATURE, 1.0, ZERO_CELSIUS_K), "°c": (TEMPERATURE, 1.0, ZERO_CELSIUS_K),
    "c": (TEMPERATURE, 1.0, ZERO_CELSIUS_K), "deg c": (TEMPERATURE, 1.0, ZERO_CELSIUS_K),
    # electrical
    "v": (VOLTAGE, 1.0, 0.0), "mv": (VOLTAGE, 1.0e-3, 0.0), "a": (CURRENT, 1.0, 0.0), "ma": (CURRENT, 1.0e-3, 0.0),
    # fraction / dimensionless
    "%": (FRACTION, 0.01, 0.0), "-": (DIMENSIONLESS, 1.0, 0.0), "": (DIMENSIONLESS, 1.0, 0.0),
    "1": (DIMENSIONLESS, 1.0, 0.0),
    # others
    "s": (TIME, 1.0, 0.0), "ms": (TIME, 1.0e-3, 0.0),
    "kg": (MASS, 1.0, 0.0), "g": (MASS, G, 0.0),
    "l": (VOLUME, LITRE, 0.0), "ml": (VOLUME, ML, 0.0), "m3": (VOLUME, 1.0, 0.0), "cc": (VOLUME, CC, 0.0),
    "w": (POWER, 1.0, 0.0), "kw": (POWER, KW, 0.0),
    "j": (ENERGY, 1.0, 0.0), "kj": (ENERGY, 1.0e3, 0.0), "mj": (ENERGY, MJ, 0.0),
    "m": (LENGTH, 1.0, 0.0), "km": (LENGTH, 1.0e3, 0.0),
}


def normalise_unit(unit: str | None) -> str:
    """Lower-case, strip brackets and whitespace: ``'[ km/h ]'`` → ``'km/h'``."""
    if unit is None:
        return ""
    u = str(unit).strip().strip("[]()").strip().lower()
    u = u.replace("·", "*").replace("³", "3").replace("µ", "u")
    return u


def dimension_of(unit: str | None) -> str | None:
    """The SI dimension of a unit string, or None when unknown."""
    entry = _UNITS.get(normalise_unit(unit))
    return entry[0] if entry else None


def to_si(values: np.ndarray | float, unit: str | None, dimension: str, *, where: str = "") -> np.ndarray:
    """Convert ``values`` in ``unit`` to SI for a signal of ``dimension``.

    Raises :class:`ChannelError` naming ``where`` when the unit is unknown or of the wrong dimension.
    """
    key = normalise_unit(unit)
    entry = _UNITS.get(key)
    if entry is None:
        raise ChannelError(f"unknown unit {unit!r}", field=where or None,
                           hint="state the unit in the manifest channel map, e.g. unit = \"bar\"")
    dim, factor, offset = entry
    if dim != dimension and not (dimension == FRACTION and dim == DIMENSIONLESS):
        raise ChannelError(f"unit {unit!r} is a {dim}, expected a {dimension}", field=where or None,
                           hint="fix the channel map or the unit in the manifest")
    return np.asarray(values, dtype=float) * factor + offset


def si_factor(unit: str, dimension: str) -> tuple[float, float]:
    """(factor, offset) of a unit of ``dimension`` — for writers (the rig) going SI → file units."""
    key = normalise_unit(unit)
    entry = _UNITS.get(key)
    if entry is None or entry[0] != dimension:
        raise ChannelError(f"unit {unit!r} is not a {dimension}")
    return entry[1], entry[2]


def from_si(values: np.ndarray | float, unit: str, dimension: str) -> np.ndarray:
    """SI → ``unit`` (the inverse of :func:`to_si`)."""
    factor, offset = si_factor(unit, dimension)
    return (np.asarray(values, dtype=float) - offset) / factor
