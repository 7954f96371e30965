from __future__ import annotations

from pathlib import Path

import pytest

from common.config import ConfigError, DroneParams, in_file, is_field, load_config, number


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
    ({"control.max_tilt_deg": 90}, r"control\.max_tilt_deg: 90 is outside .* 1\.\.80$"),
    ({"name": "a/b"}, "name: 'a/b' must be"),
    ({"sim": 3}, "sim: expected a table"),
])
def test_bad_values_name_the_field(overrides: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=field) as caught:
        load_config(None, overrides)
    assert caught.value.field == next(iter(overrides))


@pytest.mark.parametrize("overrides, message", [
    ({"drones": 0}, "drones: 0 is outside the allowed range 1..64"),
    ({"drones": 65}, "drones: 65 is outside the allowed range 1..64"),
    ({"seed": -1}, "seed: -1 is outside the allowed range 0..4294967295"),
    ({"forest.trees": 100_001}, "forest.trees: 100001 is outside the allowed range 0..100000"),
    ({"sim.physics_hz": 30.0}, "sim.physics_hz: 30 is outside the allowed range 60..2000"),
    ({"sim.max_sim_time_s": 0.05}, "sim.max_sim_time_s: 0.05 is outside the allowed range "
                                   "0.1..1000000"),
    ({"drone.ixx": 0.0}, "drone.ixx: 0 is outside the allowed range 1e-09..100"),
])
def test_ranges_print_integers_as_integers_and_numbers_exactly(overrides: dict,
                                                                message: str) -> None:
    with pytest.raises(ConfigError) as caught:
        load_config(None, overrides)
    assert str(caught.value) == message


def test_numbers_in_messages() -> None:
    assert [number(v, int) for v in (1, 64.0, 2**32 - 1, 100_000)] == [
        "1", "64", "4294967295", "100000"]
    assert [number(v) for v in (1.0, 0.5, 1e6, 1e-9, 0.027, 2.0**0.5)] == [
        "1", "0.5", "1000000", "1e-09", "0.027", "1.4142135623730951"]


def refusal(path: Path | None, overrides: dict | None = None) -> str:
    """The message ``load_config`` refuses ``path`` and ``overrides`` with."""
    with pytest.raises(ConfigError) as caught:
        load_config(path, overrides)
    return str(caught.value)


def test_a_bad_value_from_the_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "scenario.toml"
    path.write_text("drones = 2\n[forest]\ntrees = -5\n")
    assert refusal(path) == f"{path}: forest.trees: -5 is outside the allowed range 0..100000"
    path.write_text("[forest]\nleaves = 3\n")
    assert refusal(path).startswith(f"{path}: forest.leaves: unknown field (known: width_m, ")
    path.write_text("bogus = 3\n")
    assert refusal(path).startswith(f"{path}: bogus: unknown field")
    path.write_text("[forest]\nradius_max_m = 0.1\n")  # checked against a default
    assert refusal(path) == (f"{path}: forest.radius_min_m: 0.15 is larger than radius_max_m "
                             "0.1")


def test_a_bad_override_is_not_blamed_on_the_file(tmp_path: Path) -> None:
    path = tmp_path / "scenario.toml"
    path.write_text("[forest]\ntrees = 50\n")
    assert refusal(path, {"forest.trees": -5}) == (
        "forest.trees: -5 is outside the allowed range 0..100000")
    assert refusal(path, {"forest.radius_min_m": 0.5}) == (
        "forest.radius_min_m: 0.5 is larger than radius_max_m 0.35")


def test_errors_found_after_loading_name_the_file_only_for_its_fields(tmp_path: Path) -> None:
    path = Path("scenario.toml")
    trees = ConfigError("forest.trees: only 3 of 9 trunks fit")
    assert str(in_file(trees, path)) == "scenario.toml: forest.trees: only 3 of 9 trunks fit"
    assert in_file(trees, path, {"forest.trees": 9}) is trees  # the override's value
    assert in_file(trees, path, {"forest": {"trees": 9}}) is trees
    assert in_file(trees, None) is trees
    goto = ConfigError("--goto: (100.0, 5.0) is outside the 30 x 30 m area")
    assert in_file(goto, path) is goto  # an option, not a field of the file
    assert is_field("forest.trees") and is_field("drones") and is_field("sim")
    assert not is_field("forest.leaves") and not is_field("drones.x") and not is_field("--id")


def test_a_broken_file_is_a_config_error_naming_it(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text("drones = = 3")
    assert refusal(path).startswith(f"{path}: not valid TOML: ")
    assert refusal(tmp_path / "missing.toml") == (
        f"{tmp_path / 'missing.toml'}: cannot read it: No such file or directory")
    path.write_bytes(b"\xff\xfe drones")
    assert refusal(path) == f"{path}: not a text file"
    path = tmp_path / "mission.json"
    path.write_text("[1, 2]")
    assert refusal(path) == f"{path}: not a table of fields"


def test_no_drone_flies_at_or_above_the_trunks() -> None:
    """A horizontal lidar above the trunks sees none, and its misses would clear them from the
    shared map (the first twenty-scout flight hit trees that way)."""
    assert load_config(None, {"drones": 9}).altitude(9) == 7.5  # 9 scouts and r1: below 8 m
    message = refusal(None, {"drones": 10})
    assert message.startswith("coverage.altitude_step_m: the highest of the 11 drones would fly "
                              "at 8 m, not below the 8 m trunks (forest.tree_height_m)")
    assert load_config(None, {"drones": 10, "forest.tree_height_m": 8.5}).drones == 10
    assert load_config(None, {"drones": 10, "coverage.altitude_step_m": 0.45}).drones == 10


def test_every_scout_sees_a_whole_cell_around_it() -> None:
    """The detector's footprint shrinks again above its range's reach: the highest scout of 20
    at 12.5 m sees no ground with the default 8 m range (the first twenty-scout flight's top
    ten scouts claimed cells they never saw)."""
    cfg = load_config(None)
    assert cfg.sensors.footprint_m(3.0) == pytest.approx(3.0)  # the 45-degree cone
    assert cfg.sensors.footprint_m(7.5) == pytest.approx((8.0**2 - 7.5**2) ** 0.5)  # the range
    assert cfg.sensors.footprint_m(8.0) == 0.0
    assert cfg.pass_radius(7.5) == pytest.approx((8.0**2 - 7.5**2) ** 0.5 - 3.0 / 2**0.5)
    message = refusal(None, {"drones": 20, "forest.tree_height_m": 15.0})
    assert message.startswith("coverage.altitude_step_m: at 12.5 m the detector sees 0.00 m")
    assert load_config(None, {"drones": 20, "forest.tree_height_m": 15.0,
                              "sensors.detector_range_m": 16.0}).drones == 20


def test_the_drones_altitudes_are_further_apart_than_they_keep_clear() -> None:
    """Cruising drones keep apart by their altitudes alone (agents/airspace.py)."""
    assert refusal(None, {"coverage.altitude_step_m": 0.4}).startswith(
        "coverage.altitude_step_m: 0.4 m between the drones' altitudes is not more than the "
        "0.4 m they keep clear of each other vertically")
    assert load_config(None, {"coverage.altitude_step_m": 0.41}).coverage.altitude_step_m == 0.41
    assert load_config(None, {"drones": 1, "rescuers": 0,
                              "coverage.altitude_step_m": 0.1}).drones == 1
