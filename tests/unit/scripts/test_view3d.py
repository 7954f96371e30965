"""The 3D view: its scene is a function of the messages fed to it, its Foxglove messages a
function of the scene, each topic logged at its own sim-time cadence; the animation's frames
see every message up to their time."""

from __future__ import annotations

import json

import foxglove
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory

from common.config import MissionConfig, load_config
from common.grid import Cell, CellStatus
from common.messages import MissionEventKind
from scripts.export_foxglove import main as export_main
from scripts.view3d import draw
from scripts.view3d.animate import moments
from scripts.view3d.layout import LAYOUT, layout
from scripts.view3d.publish import SCENE_TOPICS, Publisher
from scripts.view3d.scene import TRAIL_EVERY_S, PersonState, Scene
from tests.unit.coordinator.test_dashboard import (
    agent_status,
    drone_state,
    event,
    map_update,
    mission_status,
)


def read(msg):
    """A Foxglove SDK message (write-only) as the protobuf message a client decodes."""
    schema = type(msg).get_schema()
    decode = DecoderFactory().decoder_for("protobuf", Schema(
        id=1, name=schema.name, encoding=schema.encoding, data=schema.data))
    return decode(msg.encode())


@pytest.fixture
def cfg() -> MissionConfig:
    return load_config()  # 30 m x 30 m, 0.1 m map, 10 x 10 cells of 3 m; d1..d3 and r1


def test_a_drone_is_drawn_where_its_last_state_puts_it_with_a_sampled_trail(cfg) -> None:
    scene = Scene(cfg)
    for k in range(50):  # 1 s of states at 50 Hz
        scene.on_message(drone_state("d1", k * 0.02, (1.0 + 0.1 * k, 2.0, 3.0)))
    view = scene.drones["d1"]
    assert view.state.position == (5.9, 2.0, 3.0) and scene.sim_time == 0.98
    times = [t for t, *_ in view.trail]
    assert len(times) == 4 and all(b - a >= TRAIL_EVERY_S - 1e-9
                                   for a, b in zip(times, times[1:]))
    (entity,) = read(draw.drones(scene)).entities  # only drones the world reported
    body = entity.cubes[0].pose.position
    assert (entity.id, body.x, body.y, body.z) == ("d1", 5.9, 2.0, 3.0)
    assert entity.timestamp.seconds == 0 and entity.timestamp.nanos == 980_000_000
    alphas = [c.a for c in entity.lines[0].colors]
    assert alphas == sorted(alphas) and alphas[0] < 0.1 < 0.9 <= alphas[-1] + 1e-6


def test_a_drone_s_mode_comes_from_its_agent_the_world_and_the_coordinator(cfg) -> None:
    scene = Scene(cfg)
    scene.on_message(drone_state("d2", 1.0, (1.0, 1.0, 3.0)))
    assert scene.drones["d2"].mode == "unknown"
    scene.on_message(agent_status("d2", 1.0, "holding", detail="waiting for a clear column"))
    assert scene.drones["d2"].mode == "holding"
    assert read(draw.drone_color(scene.drones["d2"])).g == pytest.approx(0.85)
    scene.on_message(event(MissionEventKind.DRONE_LOST, 2.0, "d2"))
    assert scene.drones["d2"].mode == "lost"
    scene.on_message(agent_status("d2", 3.0, "flying"))  # it answers again
    assert scene.drones["d2"].mode == "flying"
    scene.on_message(drone_state("d2", 4.0, (1.0, 1.0, 3.0), failsafe=True))
    assert scene.drones["d2"].mode == "failsafe"
    scene.on_message(drone_state("d9", 4.0, (1.0, 1.0, 3.0)))  # no such drone
    assert scene.invalid == 1 and "d9" not in scene.drones


def test_a_person_goes_from_found_to_served_and_the_rescue_flight_is_kept(cfg) -> None:
    scene = Scene(cfg)
    scene.on_message(drone_state("r1", 9.0, (1.0, 1.0, 2.0)))
    scene.on_message(event(MissionEventKind.PERSON_FOUND, 10.0, "d1", 0, (20.0, 21.0, 0.0)))
    scene.on_message(event(MissionEventKind.PERSON_FOUND, 11.0, "d2", 1, (5.0, 25.0, 0.0)))
    assert [p.state for p in scene.persons.values()] == [PersonState.FOUND] * 2
    scene.on_message(event(MissionEventKind.RESCUE_DISPATCHED, 12.0, "r1", 0, (20.0, 21.0, 0.0)))
    (rescue,) = scene.rescues
    assert rescue.start == (1.0, 1.0, 2.0) and rescue.goal == (20.0, 21.0, 0.0)
    for k in range(1, 5):
        scene.on_message(drone_state("r1", 12.0 + k * 0.5, (1.0 + k, 1.0 + k, 2.0)))
    assert len(rescue.flown) == 4
    scene.on_message(event(MissionEventKind.RELIEF_DELIVERED, 15.0, "r1", 0))
    scene.on_message(event(MissionEventKind.PERSON_UNREACHABLE, 16.0, "", 1, (5.0, 25.0, 0.0)))
    assert rescue.done and scene.persons[0].state == PersonState.SERVED
    assert scene.persons[1].state == PersonState.UNREACHABLE
    scene.on_message(drone_state("r1", 17.0, (9.0, 9.0, 2.0)))
    assert len(rescue.flown) == 4  # a flight done takes no more points
    spheres = read(draw.persons(scene.persons, 16.0)).entities[0].spheres
    np.testing.assert_allclose([(s.color.r, s.color.g) for s in spheres], [
        draw.PERSON_RGB[PersonState.SERVED][:2], draw.PERSON_RGB[PersonState.UNREACHABLE][:2]])


def test_the_map_shows_occupied_cells_and_a_bad_update_changes_nothing(cfg) -> None:
    scene = Scene(cfg)
    scene.on_message(map_update(1, [0, 301, 302], [Cell.OCCUPIED, Cell.FREE, Cell.OCCUPIED]))
    assert scene.map_version == 1
    np.testing.assert_allclose(scene.occupied_centers(), [[0.05, 0.05], [0.25, 0.15]])
    scene.on_message(map_update(2, [301], [Cell.FREE]))  # no occupied cell changed
    assert scene.map_version == 1
    scene.on_message(map_update(3, [10**7], [Cell.OCCUPIED]))  # outside the map
    assert scene.invalid == 1 and len(scene.occupied_centers()) == 2
    cubes = read(draw.mapped(scene.occupied_centers(), 0.1, 1.0)).entities[0].cubes
    np.testing.assert_allclose([(c.pose.position.x, c.size.x) for c in cubes],
                               [(0.05, 0.1), (0.25, 0.1)])


def logged(tmp_path, feed) -> dict[str, int]:
    """Messages per topic that a ``Publisher`` logs into an MCAP file while ``feed(scene,
    publisher)`` runs."""
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(tmp_path / "v.mcap"), context=context)
    scene = Scene(load_config())
    publisher = Publisher(scene, context, np.array([[5.0, 5.0, 0.3]]))
    feed(scene, publisher)
    writer.close()
    with (tmp_path / "v.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    counts = summary.statistics.channel_message_counts
    out = {summary.channels[c].topic: n for c, n in counts.items()}
    assert out == {t: n for t, n in publisher.counts.items() if n}
    return out


def test_each_topic_is_logged_at_its_own_sim_time_cadence(tmp_path) -> None:
    def feed(scene, publisher):
        for k in range(200):  # 4 s of sim time at 50 Hz, two drones
            for d in ("d1", "d2"):
                scene.on_message(drone_state(d, k * 0.02, (1.0, 1.0 + k * 0.01, 3.0)))
                publisher.emit()
            if k in (50, 60):  # the same cells twice, then new ones
                scene.on_message(mission_status(k * 0.02, 3))
            if k == 150:
                scene.on_message(mission_status(k * 0.02, 5))
            if k == 100:
                scene.on_message(map_update(1, [7], [Cell.OCCUPIED]))
            publisher.emit()

    counts = logged(tmp_path, feed)
    assert counts["/scene/drones"] == counts["/tf"] == 40  # every 0.1 s of sim time
    assert counts["/drones"] == 8  # every 0.5 s
    assert counts["/scene/area"] == counts["/scene/trunks_true"] == 1  # every 10 s
    assert counts["/mission/status"] == 3 and counts["/scene/cells"] == 2
    assert counts["/scene/map"] == 1


def test_cells_are_tinted_by_their_state(cfg) -> None:
    scene = Scene(cfg)
    scene.on_message(mission_status(5.0, 3, unreachable=2))
    tiles = read(draw.cells(scene.cell_geometry, scene.status.cell_array, 5.0)).entities[0].cubes
    assert len(tiles) == 100
    tints = [(t.color.r, t.color.g, t.color.b, t.color.a) for t in tiles]
    assert tints[:3] == [pytest.approx(draw.CELL_RGBA[CellStatus.SCANNED])] * 3
    assert tints[-1] == pytest.approx(draw.CELL_RGBA[CellStatus.UNREACHABLE])
    assert tints[50] == pytest.approx(draw.CELL_RGBA[CellStatus.PENDING])
    first = tiles[0].pose.position
    assert (first.x, first.y) == (1.5, 1.5)  # cell (0, 0) at the base corner


def test_an_animation_frame_sees_every_message_up_to_its_time(cfg) -> None:
    scene = Scene(cfg)
    messages = [drone_state("d1", k * 0.1, (k * 0.1, 0.0, 1.0)) for k in range(26)]
    seen = [(t, scene.drones["d1"].state.sim_time) for t in moments(scene, iter(messages), 1.0)]
    assert [t for t, _ in seen] == [0.0, 1.0, 2.0, 3.0]
    assert all(last <= t + 1e-9 and t - last < 0.1 + 1e-9 for t, last in seen[:3])
    assert seen[-1][1] == pytest.approx(2.5)  # the last frame holds everything


def test_the_shipped_layout_is_the_one_the_code_builds_for_the_view_s_topics() -> None:
    shipped = json.loads(LAYOUT.read_text())
    assert shipped == json.loads(layout().to_json())
    panels = shipped["content"]["items"]
    three_d = panels[0]["content"]
    assert three_d["panelType"] == "ThreeDee"
    assert set(three_d["config"]["topics"]) == set(SCENE_TOPICS)
    text = LAYOUT.read_text()
    assert '"panelType":"Table"' in text and "/drones.drones" in text
    assert '"panelType":"Plot"' in text and "/mission/status.coverage" in text


def test_export_of_a_directory_without_a_recording_says_so_and_exits_2(tmp_path, capsys
                                                                        ) -> None:
    assert export_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("export_foxglove: error: ") and "recording.mcap" in err


def test_a_rescue_flight_shows_the_path_its_agent_planned(cfg) -> None:
    from common.messages import PlannedPath
    scene = Scene(cfg)
    scene.on_message(drone_state("r1", 9.0, (1.0, 1.0, 2.0)))
    scene.on_message(event(MissionEventKind.RESCUE_DISPATCHED, 10.0, "r1", 0, (20.0, 21.0, 0.0)))
    path = np.array([[1.0, 1.0], [10.0, 12.0], [20.0, 21.0]], "<f4")
    plan = PlannedPath("r1", 480, 10.0, 7, 3.5, path.tobytes())
    scene.on_message(plan)
    scene.on_message(PlannedPath("d9", 480, 10.0, 7, 3.5, path.tobytes()))  # no such drone
    assert scene.invalid == 1
    assert scene.drones["r1"].path is plan and scene.rescues[0].planned is plan
    lines = read(draw.rescues(scene.rescues, 10.0)).entities[0].lines
    planned = [(p.x, p.y, p.z) for p in lines[1].points]
    np.testing.assert_allclose(planned, [(1, 1, 3.5), (10, 12, 3.5), (20, 21, 3.5)])
    scene.on_message(agent_status("r1", 10.0, "flying"))
    body_lines = read(draw.drones(scene)).entities[0].lines  # and beside the drone itself
    assert len(body_lines[0].points) == 3
