"""The fallback structural check finds what a JSON-schema validator finds in these schemas."""

from __future__ import annotations

from tests.viz.schema_check import structural_problems
from viz import foxglove_schemas as fx
from viz.mcap_export import _pose_in_frame


def test_a_good_message_passes_and_broken_ones_are_named():
    good = _pose_in_frame(1_500_000, 1.0, 2.0, 0.5)
    assert structural_problems(fx.POSE_IN_FRAME, good) == []
    missing = {k: v for k, v in good.items() if k != "frame_id"}
    assert structural_problems(fx.POSE_IN_FRAME, missing) == ["$.frame_id: missing"]
    wrong = {**good, "timestamp": {"sec": -1, "nsec": 2_000_000_000}}
    assert len(structural_problems(fx.POSE_IN_FRAME, wrong)) == 2
    assert structural_problems(fx.GRID, {**good})[0].endswith("missing")
