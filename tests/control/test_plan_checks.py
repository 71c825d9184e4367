"""Every reason `control.safety.check_plan` rejects a plan for, and the configuration's checks."""

from __future__ import annotations

import math

import pytest

from control.config import ControlConfig
from control.plan_follower import Plan
from control.safety import check_plan
from domain.config import ConfigError, from_dict
from domain.model import ModelParams
from tests.control.peers import make_plan

NOW = 10_000_000  # [us]
T = [0.0, 0.5, 1.0]
ARRAYS = ("t", "x", "y", "theta", "phi", "l", "force", "vx", "vy", "omega")


def _set(**fields):
    def edit(msg):
        for name, value in fields.items():
            setattr(msg, name, value)
        return msg

    return edit


CASES = {
    "a good plan": (_set(), None),
    "missing entries": (_set(vx=[0.1, 0.1]), "shape"),
    "one knot to follow": (_set(num_knots=1, **{f: [0.0] for f in ARRAYS}, mode=[1]), "shape"),
    "NaN state": (_set(x=[0.0, math.nan, 0.0]), "non_finite"),
    "inf cost": (_set(cost=math.inf), "non_finite"),
    "unknown status": (_set(status=7), "status"),
    "marked invalid": (_set(valid=False), "invalid"),
    "from the future": (_set(utime=NOW + 200_000), "time"),
    "repeated knot time": (_set(t=[0.0, 0.5, 0.5]), "time"),
    "negative first time": (_set(t=[-0.1, 0.5, 1.0]), "time"),
    "horizon too long": (_set(t=[0.0, 5.0, 30.0]), "time"),
    "mode 2": (_set(mode=[1, 2, 1]), "bounds"),
    "too fast": (_set(vx=[1.0, 1.0, 1.0], vy=[0.3, 0.3, 0.3]), "bounds"),  # |v| = 1.04 m/s
    "too much lateral": (_set(vy=[0.0, -0.5, 0.0]), "bounds"),
    "too much yaw": (_set(omega=[0.0, 1.3, 1.3]), "bounds"),
}


@pytest.mark.parametrize("case", CASES)
def test_check_plan(case):
    edit, kind = CASES[case]
    msg = edit(make_plan(NOW - 50_000, T, [0.5, 0.5, 0.5], plan_id=3))
    rejection = check_plan(msg, NOW, None, ModelParams(), ControlConfig())
    assert (rejection and rejection.kind) == kind
    if rejection is not None:
        assert str(rejection).startswith("plan 3 rejected: ")


def test_stop_plans_may_have_no_knots_and_older_plans_are_rejected():
    cfg, params = ControlConfig(), ModelParams()
    empty = make_plan(NOW, [], [], status=3)
    assert check_plan(empty, NOW, None, params, cfg) is None
    current = Plan.from_msg(make_plan(NOW, T, [0.5] * 3, plan_id=8), NOW)
    older = make_plan(NOW - 1, T, [0.5] * 3, plan_id=9)
    assert check_plan(older, NOW, current, params, cfg).kind == "order"


def test_config_from_a_scenario_section_and_its_errors():
    cfg = from_dict(ControlConfig, {"max_accel": 0.5, "tension_comfort": 45}, "s.yaml: control")
    assert cfg.max_accel == 0.5 and cfg.tension_comfort == 45.0 and cfg.period_s == 0.01
    with pytest.raises(ConfigError, match=r"control\.max_acel: unknown key"):
        from_dict(ControlConfig, {"max_acel": 0.5}, "s.yaml: control")
    with pytest.raises(ConfigError, match="max_plan_age_s must be positive"):
        from_dict(ControlConfig, {"max_plan_age_s": 0}, "s.yaml: control")
