"""The tracker against false detections and occlusion (issue 14): a panel taken for a person
cannot capture the track, a hidden person is declared lost within `lost_after` and re-acquired
from detections consistent with the leash, normal dropouts never lose the track, and the
gimbal searches where the person was last seen."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.config import GimbalPointingConfig, TrackingConfig
from perception.gimbal_pointing import aim_at, search_pattern
from perception.person_tracking import COASTING, LOST, TENTATIVE, TRACKING, PersonTracker

L0 = 1.2
DT = 1.0 / 15.0  # camera period [s]
SPEED = 0.5  # the robot walks +x, the person a taut leash behind [m/s]


def _us(t: float) -> int:
    return round(t * 1e6)


def _pair(t: float, stop: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Robot and person at `t`, the pair standing from `stop` on."""
    robot = np.array([SPEED * min(t, stop), 0.0])
    return robot, robot - np.array([L0, 0.0])


def _run(tr, t0, t1, *, person_seen, panel=None, taut=True, log=None, stop=math.inf):
    """Frames from t0 to t1: the person detected when `person_seen(t)`, a panel's false
    detection at a fixed world point in every frame."""
    for k in range(round((t1 - t0) / DT)):
        t = t0 + k * DT
        robot, person = _pair(t, stop)
        dets = [person] if person_seen(t) else []
        if panel is not None:
            dets.append(np.asarray(panel))
        taut_length = tr.taut_length(0.0) if taut else None
        tr.update(_us(t), np.array(dets).reshape(-1, 2), tuple(robot), taut_length)
        if taut and tr.state(_us(t)) in (TRACKING, COASTING):
            tr.taut_update(_us(t), tuple(robot), 0.0)
        if log is not None:
            log.append((t, tr.estimate(_us(t)), tr.describe(_us(t))))


def _tracker() -> PersonTracker:
    tr = PersonTracker(TrackingConfig(), L0)
    tr.set_guess(-L0, 0.0)
    return tr


@pytest.mark.parametrize("taut", [True, False])
def test_a_panel_on_the_leash_cannot_capture_the_track(taut):
    """A door panel detected 0.7 m beside the person (inside the leash circle) in every
    frame: it never takes the track, neither while the person is seen nor while hidden."""
    tr = _tracker()
    log: list = []
    _run(tr, 0.0, 2.0, person_seen=lambda t: True, taut=taut)
    robot, _ = _pair(2.0)
    panel = robot + np.array([-0.6, 0.6])  # 0.85 m from the robot: inside the leash's reach
    # The person hidden from 2.5 s on, the pair standing from then (planning stops).
    seen = 2.5
    _run(tr, 2.0, 3.5, person_seen=lambda t: t < seen, panel=panel, taut=taut, log=log, stop=seen)
    for _, est, _ in log:
        if est.track_state in (TRACKING, COASTING):
            assert math.hypot(est.x - panel[0], est.y - panel[1]) > 0.4
    assert log[-1][1].track_state == LOST
    assert tr.associated == round(seen / DT)  # the person's frames only


def test_a_taut_leash_keeps_a_panel_from_restarting_a_lost_track():
    """Lost while the leash is taut, with a panel at 0.7 m from the robot in view for 3 s:
    a taut leash puts the person at l0 + F / k, so the panel never starts a track."""
    tr = _tracker()
    _run(tr, 0.0, 2.0, person_seen=lambda t: True)
    robot, _ = _pair(2.0)
    panel = robot + np.array([-0.5, 0.5])
    _run(tr, 2.0, 5.0, person_seen=lambda t: False, panel=panel, stop=2.0)
    assert tr.state(_us(5.0)) == LOST and tr.reacquired == 0


def test_an_occluded_person_is_lost_quickly_then_reacquired_on_the_leash():
    cfg = TrackingConfig()
    assert cfg.lost_after < 1.5  # faster than the 1.5 s issue 12 measured
    tr = _tracker()
    log: list = []
    hidden = (2.0, 4.0)
    _run(tr, 0.0, 6.0, person_seen=lambda t: not hidden[0] <= t < hidden[1], log=log)
    lost_at = next(t for t, est, _ in log if est.track_state == LOST)
    assert hidden[0] < lost_at <= hidden[0] + cfg.lost_after + DT
    assert any(d.startswith("person lost") and "searching" in d for t, _, d in log)
    back = [(t, est) for t, est, _ in log if t >= hidden[1]]
    assert back[0][1].track_state == TENTATIVE
    assert any(d.startswith("re-acquiring the person") for _, _, d in log)
    tracked_again = next(t for t, est in back if est.track_state == TRACKING)
    assert tracked_again <= hidden[1] + cfg.confirm_hits * DT
    t, est = back[-1]
    _, person = _pair(t)
    assert math.hypot(est.x - person[0], est.y - person[1]) < 0.1
    assert (tr.losses, tr.reacquired) == (1, 1)


def test_reacquisition_stays_near_where_the_person_was_last_seen():
    """A detection on the leash but farther from the last fix than the person can have walked
    does not restart the track; the person close to where they vanished does."""
    tr = _tracker()
    _run(tr, 0.0, 2.0, person_seen=lambda t: True, taut=False)
    t = 2.0 + TrackingConfig().lost_after + DT
    robot, person = _pair(2.0)  # the robot stopped at t = 2 s
    far = robot + np.array([0.0, -1.2])  # on the leash circle, 1.7 m from the person
    assert not tr.update(_us(t), far[None], tuple(robot))
    assert tr.update(_us(t + DT), (person + np.array([0.1, 0.1]))[None], tuple(robot))


def test_normal_dropouts_never_lose_the_track():
    """A frame in five missed, and runs of up to 3 in a row: coasting, never lost."""
    rng = np.random.default_rng(4)
    missed = set(np.flatnonzero(rng.random(600) < 0.2))
    missed |= {100, 101, 102, 300, 301, 302}
    tr = _tracker()
    log: list = []
    _run(tr, 0.0, 40.0, person_seen=lambda t: round(t / DT) not in missed, log=log)
    states = {est.track_state for t, est, _ in log if t > 1.0}
    assert LOST not in states and COASTING in states and tr.losses == 0


def test_the_gimbal_searches_where_the_person_was_last_seen():
    cfg = GimbalPointingConfig()
    mount = (-0.1, 0.0, 0.45)
    robot = (0.0, 0.0, math.pi / 2)  # turned left at a junction; the person was behind-right
    last = (-0.9, -0.8)
    centre = aim_at(robot, last, mount, cfg, current_pan=2.4)
    pans = [search_pattern(t, cfg, 2.4, True, centre)[0] for t in np.arange(0, 4, 0.1)]
    assert min(pans) == pytest.approx(centre[0] - cfg.sweep_amplitude, abs=0.05)
    assert max(pans) == pytest.approx(centre[0] + cfg.sweep_amplitude, abs=0.05)
    assert search_pattern(1.0, cfg, 2.4, True, centre)[1] == centre[1]
    home = search_pattern(0.0, cfg, 3.0, True)
    assert home == (pytest.approx(cfg.home_pan), cfg.home_tilt)  # before any track
