"""The component steps of the compiled core loop (:func:`hhvalid.model.core.run_core`), one module each.

The core calls them in a fixed order for every interval of the trace:

    limits     :mod:`.limits`      gear (hysteresis, shift timer), clutch, engine speed, DDPM speed and pressure
    demand     :mod:`.demand`      torque at the DDPM reference shaft, the engine's overrun drag
    split      :func:`hhvalid.model.controller.split`  the controller law
    solve      :mod:`.solve_ddpm`  DDPM displacement within the pressure limits;
               :mod:`.solve_engine` engine torque, stop-start restart, trace miss, friction brakes, fuel
    integrate  :mod:`.integrate`   accumulator gas, timers, energy counters, the output record

Each step is a numba function of the typed parameter record (:class:`hhvalid.model.core.CoreParams`,
by value), the run's record of arrays (:class:`.record.CoreRecord`) and scalars; it returns its results
as a small NamedTuple of scalars, and the state the loop carries from one interval to the next is one
too (:class:`.integrate.Carry`). Only the integrate step writes results. The steps are compiled
``forceinline``: the loop runs as one function, as fast as when it was written as one.
"""
