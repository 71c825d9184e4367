"""Typed configuration and scenarios: defaults, overrides, and errors that name file and key."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from domain.config import ConfigError, from_dict
from domain.model import ModelParams
from domain.scenario import Scenario


@dataclass(frozen=True)
class Lidar:
    num_beams: int = 360
    max_range: float = 12.0


@dataclass(frozen=True)
class Sim:
    lidar: Lidar = field(default_factory=Lidar)
    seed: int | None = None
    gains: tuple[float, float] = (1.0, 2.0)


def test_defaults_and_overrides():
    cfg = from_dict(Sim, {"lidar": {"max_range": 8}, "gains": [3, 4]}, "s.yaml: sim")
    assert cfg.lidar == Lidar(360, 8.0) and cfg.gains == (3.0, 4.0) and cfg.seed is None


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"lidar": {"num_beams": "abc"}}, r"s.yaml: sim.lidar.num_beams: expected an integer"),
        ({"lidar": {"beams": 3}}, r"s.yaml: sim.lidar.beams: unknown key"),
        ({"gains": [1.0]}, r"s.yaml: sim.gains: expected 2 values"),
        ({"lidar": 5}, r"s.yaml: sim.lidar: expected a mapping"),
    ],
)
def test_errors_name_the_file_and_key(data, message):
    with pytest.raises(ConfigError, match=message):
        from_dict(Sim, data, "s.yaml: sim")


def test_model_params_from_yaml_keep_paper_defaults():
    p = from_dict(ModelParams, {"beta1": 100.0}, "x: model")
    assert p.beta1 == 100.0 and p.alpha == (0.8, 0.8, 0.6, 0.8) and p.f_bar == 12.0
    with pytest.raises(ConfigError, match="x: model: alpha"):
        from_dict(ModelParams, {"alpha": [2.0, 0.8, 0.6, 0.8]}, "x: model")


def test_scenario_errors(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("map: nothere.yaml\nstart: {x: 0, y: 0}\ngoal: {x: 1, y: 1}\n")
    with pytest.raises(ConfigError, match=r"s\.yaml: map: no such file"):
        Scenario.load(bad)
    bad.write_text("start: {x: 0, y: 0}\ngoal: {x: 1, y: 1}\n")
    with pytest.raises(ConfigError, match=r"s\.yaml\.map: missing required key"):
        Scenario.load(bad)
    bad.write_text("map: [unclosed\n")
    with pytest.raises(ConfigError, match=r"s\.yaml: not valid YAML"):
        Scenario.load(bad)
