"""The example missions in configs/missions load, and each sets what its comments say."""
from pathlib import Path

import pytest
import yaml

from dapcf.fly import effective_mission_yaml, parse_args

MISSIONS = sorted((Path(__file__).resolve().parents[2] / "configs" / "missions").glob("*.yaml"))


def test_there_are_example_missions():
    assert len(MISSIONS) >= 3


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.stem)
def test_mission_loads_and_resolves(path):
    given = yaml.safe_load(path.read_text())
    _, cfg = parse_args(["--mission", str(path)])
    flown = yaml.safe_load(effective_mission_yaml(cfg))
    for key in ("tunnel", "controller", "speed_policy", "seed", "v_fixed_m_s"):
        if key in given:
            assert flown[key] == given[key], key
    for section, values in (given.get("params") or {}).items():
        for k, v in values.items():
            assert flown["params"][section][k] == v, (section, k)
    assert cfg.log_format == given.get("log_format", "mcap")
