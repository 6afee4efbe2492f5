"""The one calibration / held-out split rule (hhvalid.pipeline.split_cycles), used by calibrate and discover."""

from __future__ import annotations

import pandas as pd
import pytest

from hhvalid.calibrate.campaign import choose_split
from hhvalid.contracts import CycleData
from hhvalid.errors import HhvalidError
from hhvalid.pipeline import split_cycles


def _cycle(session: str, index: int) -> CycleData:
    empty = pd.DataFrame()
    return CycleData(session_id=session, configuration="hybrid" if session.startswith("h") else "baseline",
                     index=index, t_start_logger_s=0.0, t_end_logger_s=1.0, frame=empty, flags=empty, j2951={},
                     lag_s=0.0)


def _keys(cycles: list[CycleData]) -> list[str]:
    return [c.key for c in cycles]


def test_last_cycle_of_each_session_is_held_out_whatever_the_input_order() -> None:
    cycles = [_cycle("h1", 2), _cycle("b1", 3), _cycle("h1", 1), _cycle("b1", 1), _cycle("b1", 2), _cycle("h1", 3)]
    cal, held = split_cycles(cycles)
    assert _keys(held) == ["h1#3", "b1#3"]                      # sessions in order of first appearance
    assert _keys(cal) == ["h1#1", "h1#2", "b1#1", "b1#2"]        # by index within a session
    assert sorted(_keys(cal) + _keys(held)) == sorted(_keys(cycles))


def test_a_single_cycle_session_calibrates_only() -> None:
    cal, held = split_cycles([_cycle("b1", 1), _cycle("h1", 1), _cycle("h1", 2)])
    assert _keys(held) == ["h1#2"] and _keys(cal) == ["b1#1", "h1#1"]


def test_one_cycle_per_session_holds_out_the_last_session() -> None:
    cal, held = split_cycles([_cycle("b1", 1), _cycle("h1", 1)])
    assert _keys(cal) == ["b1#1"] and _keys(held) == ["h1#1"]


def test_a_lone_cycle_is_never_held_out() -> None:
    cal, held = split_cycles([_cycle("h1", 1)])
    assert _keys(cal) == ["h1#1"] and held == []


def test_calibrate_default_split_is_the_rule_and_a_named_split_is_obeyed() -> None:
    cycles = [_cycle("b1", 1), _cycle("b1", 2), _cycle("h1", 1), _cycle("h1", 2)]
    assert choose_split(cycles, None) == split_cycles(cycles)
    cal, val = choose_split(cycles, {"validation": ["b1#1"]})
    assert _keys(val) == ["b1#1"] and _keys(cal) == ["b1#2", "h1#1", "h1#2"]
    with pytest.raises(HhvalidError, match="not usable"):
        choose_split(cycles, ["x#9"])
