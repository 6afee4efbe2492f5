"""An independent plant for the rig: another truck the project's model has never seen.

Its own physics in every part (nothing here imports :mod:`hhvalid.model` nor the shared plant,
:mod:`hhvalid.rig.plant` / :mod:`hhvalid.rig.truck`; ``tests/rig/test_independent_imports.py`` keeps it so):

* :mod:`.nitrogen`: N2 from the Span et al. (2000) reference equation of state (CoolProp, tabulated once)
  with a natural + forced-convection wall heat transfer;
* :mod:`.hydraulics`: a Wilson-type loss law, leakage ∝ Δpⁿ with a speed term, an isolation valve that
  closes after the unit idles, displacement lag;
* :mod:`.engine`: its own map reading and spline interpolation, boost lag;
* :mod:`.loop`: driver, load-dependent AMT schedule through neutral, clutch, PTO on the gearbox input or
  output (hydraulic launch, torque fill), a controller law of its own, cooling with a fan;
* :mod:`.j1939`: the bus as an AMT truck sends it (current gear 0 through shifts, selected gear, brake and
  clutch switches, coolant temperature, sensor errors);
* :mod:`.campaign`: the campaign files, written as :func:`hhvalid.rig.synth_campaign` writes them
  (``synth_campaign(..., plant="independent")``).
"""
