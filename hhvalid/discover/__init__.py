"""Discovery: where the model is wrong, the physical cause, the extended model and its held-out gain.

``discover_campaign(prep, from_variant=None, vehicle=None) -> DiscoveryResult`` (None: start from the
vehicle file as stated; the paper's story starts from ``"hybrid-initial"``); the
mechanism catalogue is :data:`hhvalid.discover.catalogue.CATALOGUE`.
"""

from __future__ import annotations

from typing import Any

__all__ = ["discover_campaign", "DiscoveryResult"]


def __getattr__(name: str) -> Any:  # lazy: importing the statistics must not import the model
    if name == "discover_campaign":
        from hhvalid.discover.engine import discover_campaign  # late: discover.stats alone loads no model

        return discover_campaign
    if name == "DiscoveryResult":
        from hhvalid.discover.result import DiscoveryResult  # late: as above

        return DiscoveryResult
    raise AttributeError(name)
