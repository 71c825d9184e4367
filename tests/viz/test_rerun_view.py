"""The view's drawing, without a browser: a short run's log replayed into an in-memory Rerun
recording draws every drawn channel that the log has, thinned on the messages' own clock."""

from __future__ import annotations

from collections import Counter

import pytest

from evaluation.mission_log import iter_events
from runtime.services import SERVICES
from viz.scene import DRAWN_CHANNELS, MIN_INTERVAL_S

rr = pytest.importorskip(
    "rerun", reason="the `viewer` extra (rerun-sdk) is not installed: pip install -e '.[viewer]'"
)


def test_replay_draws_every_channel_and_thins_the_busy_ones(short_log):
    from viz.rerun_view import RerunView

    rec = rr.RecordingStream("guide_dog_test")
    rec.memory_recording()
    view = RerunView(rec)
    seen, drawn = Counter(), Counter()
    first, last = {}, {}
    for event in iter_events(short_log):
        if event.channel not in DRAWN_CHANNELS:
            continue
        msg = SERVICES[event.channel].msg_type.decode(event.data)
        seen[event.channel] += 1
        first.setdefault(event.channel, msg.utime)
        last[event.channel] = msg.utime
        drawn[event.channel] += view.handle(event.channel, msg)
    assert set(seen) >= {"map", "hybrid_state", "lidar_scan", "depth_image", "local_plan"}
    assert set(drawn) == set(seen) and all(drawn[c] > 0 for c in seen)
    for channel, interval in MIN_INTERVAL_S.items():
        if channel in seen:
            span = (last[channel] - first[channel]) * 1e-6
            assert drawn[channel] <= span / interval + 1 < seen[channel]
    assert view.drawn == sum(drawn.values())
