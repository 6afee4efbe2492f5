"""Campaign data made by the model itself (known parameters), on the measured speed of a rig campaign.

The rig campaign supplies the manifest, the sessions and real measured speed traces; each usable
cycle's fuel rate, HP pressure and measured fuel are replaced by the model's for a vehicle with known
parameters, plus measurement noise (fuel per cycle σ = 3 g, as the manifest's dispensed-fuel
uncertainty; pressure σ = 0.3 bar).
"""

import dataclasses

import numpy as np

from hhvalid.validate.simulation import cycle_vehicle, simulate_cycle


def model_campaign(prep, overrides, variant="hybrid-improved", seed=0, fuel_sigma_kg=3e-3, p_sigma_pa=0.3e5):
    rng = np.random.default_rng(seed)
    cycles = []
    for c in prep.cycles:
        if not c.usable or c.measured_fuel_kg is None:
            cycles.append(c)
            continue
        veh = cycle_vehicle(prep, c.configuration, variant)
        hyd = {k: v for k, v in overrides.items()
               if c.configuration == "hybrid" or k.split(".")[0] not in ("ddpm", "accumulator", "controller")}
        sim = simulate_cycle(veh.with_overrides(hyd) if hyd else veh, c)
        frame = c.frame.copy()
        ser = sim.series
        frame["fuel_rate_kg_per_s"] = np.interp(frame.index.to_numpy(float), ser.index.to_numpy(float),
                                                ser["fuel_rate_kg_per_s"].to_numpy(float))
        if c.configuration == "hybrid":
            frame["hp_pressure_pa"] = ser["hp_pressure_pa"].to_numpy(float) + rng.normal(0, p_sigma_pa, len(frame))
        fuel = sim.summary.fuel_kg + rng.normal(0, fuel_sigma_kg)
        cycles.append(dataclasses.replace(c, frame=frame, measured_fuel_kg=fuel, logger_fuel_kg=0.0))
    return dataclasses.replace(prep, cycles=tuple(cycles), fuel_fit=None)
