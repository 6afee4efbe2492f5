"""The virtual rolling road: a forward-facing truck with hidden effects, writing real campaign files.

``synth_campaign`` writes a campaign folder (MDF4, CAN log, DBC, fuel sheet, vehicle file, manifest)
and its truth JSON outside it; ``EFFECTS`` is the registry of hidden effects (docs/design.md §5).
"""

from hhvalid.rig.effects import EFFECTS

__all__ = ["EFFECTS", "synth_campaign"]


def __getattr__(name: str):  # lazy: importing the registry must not compile the plant
    if name == "synth_campaign":
        from hhvalid.rig.campaign import synth_campaign  # late: the registry alone must not load the plant

        return synth_campaign
    raise AttributeError(name)
