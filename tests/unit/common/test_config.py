from __future__ import annotations

from pathlib import Path

import pytest

from common.config import ConfigError, DroneParams, load_config


def test_defaults_are_the_paper_drone_and_48_hz_frames() -> None:
    cfg = load_config()
    assert cfg.drone.mass_kg == 0.027 and cfg.sim.frame_hz == 48
    assert DroneParams().hover_rpm == pytest.approx(14468, abs=1)


def test_toml_and_overrides_merge(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_text('name = "alpha"\ndrones = 3\n[sim]\ncmd_timeout_s = 0.2\n')
    cfg = load_config(path, {"sim.stale_frames": 4})
    assert (cfg.name, cfg.drones, cfg.sim.cmd_timeout_s, cfg.sim.stale_frames) == (
        "alpha", 3, 0.2, 4)


@pytest.mark.parametrize("overrides, field", [
    ({"drones": 0}, "drones: 0 is outside the allowed range"),
    ({"drones": 1.5}, "drones: expected an integer"),
    ({"sim.physics_hz": "fast"}, "sim.physics_hz: expected an integer"),
    ({"sim.lockstep": 1}, "sim.lockstep: expected true or false"),
    ({"sim.bogus": 1}, "sim.bogus: unknown field"),
    ({"control.max_tilt_deg": 90}, r"control\.max_tilt_deg: 90.0 is outside .*\[1, 80\]"),
    ({"name": "a/b"}, "name: 'a/b' must be"),
    ({"sim": 3}, "sim: expected a table"),
])
def test_bad_values_name_the_field(overrides: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field):
        load_config(None, overrides)


def test_a_broken_file_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("drones = = 3")
    with pytest.raises(ConfigError, match=r"bad\.toml"):
        load_config(path)
    with pytest.raises(ConfigError, match=r"missing\.toml"):
        load_config(tmp_path / "missing.toml")
