"""A stuck lidar driver (issue 12): it keeps sending its last scan with fresh stamps, or with
the old stamp. Perception must notice at the first repeated scan, never match it (the pose
coasts on odometry and ages out, so the hybrid state goes invalid and control stops), say so
in its status, and take the lidar back as soon as it is live again."""

from __future__ import annotations

import json

from domain.scenario import Scenario
from lcmtypes.lidar_scan_lcmt import lidar_scan_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt
from perception.config import HybridConfig
from perception.node import PerceptionNode
from runtime.lockstep import LockstepRuntime
from runtime.node import NodeState
from tests.conftest import SCENARIOS
from tests.perception.test_perception_node import Recorder, World

SCAN_PERIOD_S = 0.1  # the synthetic world's lidar runs at 10 Hz


class StuckLidarWorld(World):
    """The synthetic walk, with a lidar driver that can get stuck on its last scan."""

    def __init__(self, scenario: Scenario) -> None:
        super().__init__(scenario)
        self.stuck = ""  # "", "fresh_stamp" or "old_stamp"
        self.last_scan: lidar_scan_lcmt | None = None

    def publish(self, channel: str, msg) -> None:
        if channel == "lidar_scan":
            if self.stuck and self.last_scan is not None:
                held = lidar_scan_lcmt.decode(self.last_scan.encode())
                if self.stuck == "fresh_stamp":
                    held.utime = self.now_utime()
                msg = held
            else:
                self.last_scan = msg
        super().publish(channel, msg)


def _first_flag_s(node: PerceptionNode, rt: LockstepRuntime, limit_s: float) -> float | None:
    """Run until perception flags the lidar; the time that took [s] (None if never)."""
    t = 0.0
    while t < limit_s:
        rt.run_for(0.01)
        t += 0.01
        if node.lidar_fault:
            return t
    return None


def _pose_count(rec: Recorder) -> int:
    return len(rec.msgs["robot_pose"])


def test_a_frozen_scan_is_seen_at_the_first_repeat_and_never_matched():
    scenario = Scenario.load(SCENARIOS / "paper_doorway")
    world = StuckLidarWorld(scenario)
    node = PerceptionNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([world, node])
    rec = Recorder(rt)
    rt.run_for(3.0)
    assert rec.last("hybrid_state").valid and not node.lidar_fault
    for mode in ("fresh_stamp", "old_stamp"):
        world.stuck = mode
        poses = _pose_count(rec)
        seen_after = _first_flag_s(node, rt, 1.0)
        assert seen_after is not None and seen_after <= SCAN_PERIOD_S + 0.011, (mode, seen_after)
        assert "frozen" in node.lidar_fault
        # No pose is published from a stuck scan; the fix ages out: the hybrid state is
        # invalid within the pose age limit (plus a scan period), and perception is degraded.
        rt.run_for(HybridConfig().pose_max_age + SCAN_PERIOD_S)
        assert _pose_count(rec) == poses, mode
        last = rec.last("hybrid_state")
        assert not last.valid and last.pose_age > HybridConfig().pose_max_age, mode
        rt.run_for(1.0)
        status = rec.last("status_perception")
        assert status.state == NodeState.DEGRADED and "frozen" in status.last_error, mode
        assert json.loads(status.detail)["stale_scans"] >= 10, mode
        # The driver recovers: the next live scan is matched again, the state is valid.
        world.stuck = ""
        rt.run_for(1.0)
        assert not node.lidar_fault and rec.last("hybrid_state").valid, mode
        assert _pose_count(rec) > poses, mode


def test_a_still_robot_in_a_noiseless_world_is_not_a_frozen_lidar():
    """Identical scans from a robot that did not move are what a noiseless lidar sees."""
    scenario = Scenario.load(SCENARIOS / "paper_doorway")

    class StillWorld(StuckLidarWorld):
        def truth(self, t=None):
            return super().truth(0.0)

        def odometry(self) -> None:
            msg = state_estimator_lcmt()
            msg.quat = [1.0, 0.0, 0.0, 0.0]
            self.publish("state_estimator", msg)

    world = StillWorld(scenario)
    node = PerceptionNode.from_scenario(scenario, seed=0)
    rt = LockstepRuntime([world, node])
    rec = Recorder(rt)
    rt.run_for(3.0)
    assert node.counts["stale_scans"] == 0 and not node.lidar_fault
    assert _pose_count(rec) >= 29
