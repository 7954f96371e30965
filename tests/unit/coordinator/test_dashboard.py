"""The dashboard: its state is a function of the messages fed to it, its view a pure function of
the state. Views are checked as the text a recording console exports, never as escape codes."""

from __future__ import annotations

import dataclasses
import io
import math

import numpy as np
import pytest
from rich.console import Console, RenderableType

from common.config import MissionConfig, load_config
from common.grid import Cell
from common.messages import (
    AgentStatus,
    DroneState,
    MapUpdate,
    MissionEvent,
    MissionStatus,
    WorldEvent,
)
from coordinator.dashboard.drones import TRAIL_POINTS, Link, Role, airspace_wait
from coordinator.dashboard.events import TIME_COLUMN, event_log
from coordinator.dashboard.glyphs import COVERAGE_BG, legend_items
from coordinator.dashboard.state import DashboardState
from coordinator.dashboard.view import (
    MIN_EVENTS_WIDTH,
    MapCanvas,
    map_canvas,
    map_layout,
    render,
    status_line,
)

KEY = "sar/test/any"  # the state takes the key but reads the message


@pytest.fixture
def cfg() -> MissionConfig:
    return load_config()  # 30 m x 30 m, 0.1 m map, 10 x 10 cells of 3 m; d1..d3 and r1


def drone_state(drone: str, sim_time: float, position: tuple[float, float, float],
                velocity: tuple[float, float, float] = (0.0, 0.0, 0.0),
                failsafe: bool = False) -> DroneState:
    return DroneState("world", drone, round(sim_time * 48), sim_time, position,
                      (0.0, 0.0, 0.0, 1.0), velocity, (0.0, 0.0, 0.0), failsafe)


def agent_status(drone: str, sim_time: float, mode: str, replans: int = 0,
                 detail: str = "") -> AgentStatus:
    return AgentStatus(drone, round(sim_time * 48), sim_time, mode, (5.0, 5.0, 3.0), False,
                       detail, 1, 0, (), replans)


def mission_status(sim_time: float, scanned: int, unreachable: int = 0,
                   phase: str = "scanning", drone_cells: tuple[int, ...] | None = None,
                   persons: tuple[int, int] = (0, 0), detail: str = "") -> MissionStatus:
    cells = np.zeros(100, np.uint8)
    cells[:scanned] = 1
    cells[100 - unreachable:] = 2
    per_drone = drone_cells if drone_cells is not None else (scanned, 0, 0)
    return MissionStatus("coordinator", sim_time, phase, 100, scanned, unreachable, detail,
                         cells.tobytes(), ("d1", "d2", "d3"), per_drone, *persons)


def event(kind: str, sim_time: float, drone: str = "", person: int = 0,
          position: tuple[float, float, float] = (0.0, 0.0, 0.0),
          detail: str = "") -> MissionEvent:
    return MissionEvent("coordinator", sim_time, kind, drone, person, position, detail)


def map_update(seq: int, cells: np.ndarray, states: np.ndarray) -> MapUpdate:
    return MapUpdate("coordinator", seq, 1.0, np.asarray(cells, "<u4").tobytes(),
                     np.asarray(states, np.uint8).tobytes())


def text_of(renderable: RenderableType, width: int = 140) -> str:
    console = Console(record=True, width=width, file=io.StringIO())
    console.print(renderable)
    return console.export_text()


def line_with(text: str, needle: str) -> str:
    lines = [line for line in text.splitlines() if needle in line]
    assert lines, f"no line with {needle!r} in\n{text}"
    return lines[0]


def cells_of(text: str, needle: str) -> list[str]:
    """The words of the first line with ``needle``, panel borders left out."""
    return line_with(text, needle).replace("│", " ").split()


def flying_state(cfg: MissionConfig, wall: float = 0.0) -> DashboardState:
    """Three scouts flying and the rescue drone waiting at the base, all heard at ``wall``."""
    state = DashboardState(cfg)
    for i, d in enumerate(cfg.drone_ids):
        state.on_alive("agent", d, True, wall)
        state.on_message(KEY, drone_state(d, 10.0, (4.0 + 6 * i, 7.0, 3.0 + 0.5 * i),
                                          (1.2, 0.5, 0.1)), wall)
        state.on_message(KEY, agent_status(d, 10.0, "flying"), wall)
    state.on_alive("agent", "r1", True, wall)
    state.on_message(KEY, drone_state("r1", 10.0, (1.0, 1.6, 0.01)), wall)
    state.on_message(KEY, agent_status("r1", 10.0, "idle"), wall)
    return state


def test_every_drone_gets_a_row_with_role_mode_position_speed_and_cell(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, mission_status(10.0, 7, drone_cells=(4, 2, 1)), 0.0)
    text = text_of(render(state, 0.5, 140, 40))
    assert cells_of(text, "d2 2") == ["d2", "2", "scout", "flying", "10.0", "7.0", "3.50",
                                      "1.30", "(3,", "2)", "2", "0", "alive"]
    r1 = line_with(text, "r1 R")
    assert "rescue" in r1 and "idle" in r1 and "(0, 0)" in r1
    row = {r.drone_id: r for r in state.rows(0.5)}["d1"]
    assert row.speed == pytest.approx(math.hypot(1.2, 0.5)) and row.altitude == 3.0
    assert row.cell == (1, 2) and row.cells_done == 4 and row.role is Role.SCOUT


def test_a_drone_waiting_for_clear_airspace_says_for_what_in_its_mode(cfg) -> None:
    assert airspace_wait("waiting for a clear column: d1 is 0.46 m from the column at 3.0 m") \
        == "column: d1"
    assert airspace_wait("waiting for a clear column: its request is not heard yet") == "column"
    assert airspace_wait("stopped short of r2's column (0.36 m)") == "column: r2"
    assert airspace_wait("no path found within the planning budget (5 attempts)") == ""
    state = flying_state(cfg)
    state.on_message(KEY, agent_status("d2", 10.0, "holding", detail="waiting for a clear "
                                       "column: d3 flies a column 0.40 m away"), 0.0)
    state.on_message(KEY, agent_status("d3", 10.0, "flying",
                                       detail="stopped short of d1's column (0.30 m)"), 0.0)
    text = text_of(render(state, 0.5, 160, 40))
    assert "holding for column: d3" in line_with(text, "d2 2")
    assert "flying for column: d1" in line_with(text, "d3 3")
    assert "for column" not in line_with(text, "d1 1")


def test_coverage_counts_the_scanned_share_of_the_reachable_cells(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, mission_status(10.0, 30, unreachable=10, drone_cells=(10, 10, 10)),
                     0.0)
    assert state.coverage() == pytest.approx(30 / 90)
    text = text_of(render(state, 0.5, 140, 40))
    assert "33.3 %  30/90 cells  10 unreachable" in line_with(text, "coverage")
    assert "coverage 33.3 %" in status_line(state, 0.5)


def test_real_time_factor_is_sim_seconds_per_wall_second_and_falls_when_sim_stops(cfg) -> None:
    state = DashboardState(cfg)
    for i in range(200):  # sim runs at twice the wall clock, 20 states a wall second
        state.on_message(KEY, drone_state("d1", 0.1 * i, (1.0, 1.0, 0.0)), 0.05 * i)
    now = 0.05 * 199
    assert state.rtf(now) == pytest.approx(2.0, rel=0.02)
    assert "RTF 2.00x" in text_of(render(state, now, 140, 40))
    assert state.wall_elapsed(now) == pytest.approx(now)
    assert state.rtf(now + 30.0) < 0.01  # nothing new for longer than the window


def test_eta_comes_from_the_recent_scan_rate_and_the_real_time_factor(cfg) -> None:
    state = DashboardState(cfg)
    for k in range(41):  # 2 Hz status, one cell per sim second, sim twice as fast as wall
        t = 0.5 * k
        state.on_message(KEY, mission_status(t, math.floor(t)), t / 2)
    assert state.scan_rate() == pytest.approx(1.0)
    assert state.eta_sim_s() == pytest.approx(80.0)  # 80 cells left at 1 cell/s
    text = text_of(render(state, 10.0, 140, 40))
    assert "ETA 1 min 20 s sim (~40 s wall)" in line_with(text, "coverage")
    state.on_message(KEY, mission_status(21.0, 100), 10.5)
    assert state.eta_sim_s() == 0.0 and "done" in status_line(state, 10.5)


def test_no_status_means_no_coverage_and_no_eta(cfg) -> None:
    state = DashboardState(cfg)
    assert state.coverage() is None and state.eta_sim_s() is None and state.rtf(1.0) is None
    assert "no mission status yet" in text_of(render(state, 1.0, 120, 30))
    assert status_line(state, 1.0).startswith("no status | sim 0.0 s | coverage - | ETA -")


def test_events_are_logged_with_their_sim_time(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, agent_status("d1", 11.0, "flying", replans=1), 1.0)
    state.on_message(KEY, agent_status("d2", 11.0, "flying", replans=2,
                                       detail="new trunk on the path"), 1.0)
    state.on_message(KEY, event("person_found", 12.0, "d2", 1, (14.0, 7.5, 0.0),
                                "person 1 at (14.00, 7.50)"), 1.0)
    state.on_message(KEY, event("rescue_dispatched", 12.0, "r1", 1, (14.0, 7.5, 0.0)), 1.0)
    state.on_message(KEY, event("cell_unreachable", 13.0, position=(28.5, 4.5, 0.0),
                                detail="cell (9, 1): inside obstacles"), 1.0)
    state.on_message(KEY, event("drone_lost", 14.0, "d3",
                                detail="d3 lost with 5 cells left; re-splitting"), 1.0)
    state.on_message(KEY, WorldEvent("world", 700, 14.5, "collision", "d1", "hit tree 12"), 1.0)
    state.on_message(KEY, event("relief_delivered", 20.0, "r1", 1, (14.0, 7.5, 0.0)), 1.0)
    text = text_of(render(state, 1.5, 160, 40))
    for expected in ("11.0 s  d1 replanned (1 so far)",
                     "11.0 s  d2 replanned 2 times (2 so far): new trunk on the path",
                     "12.0 s  person 1 found by d2 at (14.0, 7.5)",
                     "12.0 s  r1 dispatched to person 1",
                     "13.0 s  cell (9, 1) unreachable: inside obstacles",
                     "14.0 s  scout d3 lost: d3 lost with 5 cells left; re-splitting",
                     "14.5 s  d1 collision: hit tree 12",
                     "20.0 s  relief delivered to person 1 by r1"):
        assert expected in text, expected
    assert state.persons[1].status == "served"


def test_the_event_log_keeps_the_last_lines_only(cfg) -> None:
    state = DashboardState(cfg, event_lines=5)
    for i in range(1, 13):
        state.on_message(KEY, agent_status("d1", float(i), "flying", replans=i), 0.0)
    assert len(state.events) == 5 and state.events[-1].text == "d1 replanned (12 so far)"
    assert state.events[0].sim_time == 8.0


def test_link_is_lost_when_the_token_goes_and_stale_when_states_stop(cfg) -> None:
    state = flying_state(cfg, wall=100.0)
    state.on_alive("agent", "d2", False, 100.5)
    state.on_message(KEY, drone_state("d1", 12.0, (4.0, 7.0, 3.0)), 101.5)
    links = {r.drone_id: r.link for r in state.rows(103.0)}
    assert links == {"d1": Link.ALIVE, "d2": Link.LOST, "d3": Link.STALE, "r1": Link.STALE}
    text = text_of(render(state, 103.0, 140, 40))
    assert cells_of(text, "d2 2")[-1] == "lost"
    assert cells_of(text, "d3 3")[-1] == "stale"
    assert cells_of(text, "d1 1")[-1] == "alive"
    assert "d2: liveliness token withdrawn" in text


def test_a_silent_agent_shows_until_it_is_back_and_a_token_gone_after_the_end_left(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, WorldEvent("world", 500, 10.5, "agent_silent", "d3", "no command"),
                     0.5)
    assert state.link("d3", 1.0) is Link.SILENT
    state.on_message(KEY, WorldEvent("world", 520, 11.0, "agent_back", "d3", ""), 0.6)
    assert state.link("d3", 1.0) is Link.ALIVE
    state.on_message(KEY, mission_status(30.0, 100, phase="complete", detail="all scanned"),
                     2.0)
    state.on_alive("agent", "d3", False, 2.1)
    assert state.link("d3", 2.2) is Link.LEFT and state.finished_wall_s == 2.0
    assert "all scanned" in text_of(render(state, 2.2, 140, 40))


def test_drones_and_tokens_outside_the_mission_are_counted_not_shown(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, drone_state("d9", 10.0, (5.0, 5.0, 3.0)), 0.0)
    state.on_message(KEY, agent_status("x1", 10.0, "flying"), 0.0)
    state.on_alive("agent", "d9", True, 0.0)
    assert [r.drone_id for r in state.rows(0.0)] == ["d1", "d2", "d3", "r1"]
    assert state.ignored["unknown drone"] == 3
    text = text_of(render(state, 0.0, 140, 40))
    assert "d9" not in text and "ignored 3" in text


def test_only_the_newest_state_and_a_sparse_bounded_trail_are_kept(cfg) -> None:
    state = DashboardState(cfg)
    for frame in range(48 * 60):  # a minute at 48 Hz, moving east at 0.4 m/s
        t = frame / 48
        state.on_message(KEY, drone_state("d1", t, (1.0 + 0.4 * t, 2.0, 3.0)), t)
    for frame in range(48 * 60, 48 * 70):  # then ten seconds of hovering
        state.on_message(KEY, drone_state("d1", frame / 48, (25.0, 2.0, 3.0)), frame / 48)
    track = state.drones["d1"]
    assert len(track.trail) == TRAIL_POINTS and track.trail[-1] == (25.0, 2.0)
    xs = [p[0] for p in track.trail]
    assert np.allclose(np.diff(xs), 0.2, atol=0.01)  # a point every 0.5 sim s
    assert track.state is not None and track.state.sim_time == pytest.approx(70 - 1 / 48)


def test_map_updates_fill_the_grid_in_order_and_gaps_are_counted(cfg) -> None:
    state = DashboardState(cfg)
    nx = state.map_geometry.nx
    state.on_message(KEY, map_update(1, [0, 1], [Cell.FREE, Cell.OCCUPIED]), 0.0)
    state.on_message(KEY, map_update(1, [0], [Cell.OCCUPIED]), 0.0)  # a duplicate: ignored
    state.on_message(KEY, map_update(3, [nx + 2], [Cell.OCCUPIED]), 0.0)
    assert state.map_grid[0, :3].tolist() == [Cell.FREE, Cell.OCCUPIED, Cell.UNKNOWN]
    assert state.map_grid[1, 2] == Cell.OCCUPIED
    assert (state.map_seq, state.map_gaps) == (3, 1)


def test_an_occupied_cell_is_drawn_where_it_lies_north_up(cfg) -> None:
    state = DashboardState(cfg)
    g = state.map_geometry
    state.map_grid[:] = Cell.FREE
    # a trunk at (12.25, 20.55) m: map cell (column 122, row 205)
    state.on_message(KEY, map_update(1, [205 * g.nx + 122], [Cell.OCCUPIED]), 0.0)
    canvas = MapCanvas(state, 60, 30)  # a character is 0.5 m wide, 1 m tall
    lines = canvas.lines()
    assert len(lines) == 30 and all(len(line) == 60 for line in lines)
    hits = [(r, c) for r, line in enumerate(lines) for c, ch in enumerate(line) if ch == "█"]
    assert hits == [(30 - 1 - 20, 24)]  # row 20 from the south, column 24 from the west


def test_the_rendered_map_shows_trunks_drones_trails_and_persons_in_place(cfg) -> None:
    state = DashboardState(cfg)
    g = state.map_geometry
    state.map_grid[:] = Cell.FREE
    state.on_message(KEY, map_update(1, [250 * g.nx + 50], [Cell.OCCUPIED]), 0.0)  # (5, 25) m
    for k in range(10):  # d2 flew east along y = 10 m
        state.on_message(KEY, drone_state("d2", 0.5 * k, (10.0 + k, 10.0, 3.0)), 0.0)
    state.on_message(KEY, event("person_found", 5.0, "d2", 1, (25.0, 5.0, 0.0)), 0.0)
    text = text_of(render(state, 0.0, 120, 50), width=120)
    lines = text.splitlines()
    top = next(i for i, line in enumerate(lines) if line.startswith("╭─ map"))
    width = lines[top].index("╮") - 1
    inside = next(i for i in range(top + 1, len(lines)) if lines[i].startswith("╰")) - top - 1
    cols, rows, legend = map_layout(state, state.rows(0.0), 120 - MIN_EVENTS_WIDTH - 4, inside)
    assert width == cols and rows + len(legend) <= inside and legend
    drawn = [line[1:1 + width] for line in lines[top + 1:top + 1 + rows]]
    canvas = MapCanvas(state, width, rows)

    def at(x: float, y: float) -> str:
        col, row = canvas.char_of(x, y)  # type: ignore[misc]
        return drawn[row][col]

    assert at(5.05, 25.05) == "█" and at(19.0, 10.0) == "2" and at(25.0, 5.0) == "P"
    assert at(12.0, 10.0) == "·" and "".join(drawn).count("█") == 1


def test_the_rescue_trail_is_drawn_apart_from_the_scouts(cfg) -> None:
    state = DashboardState(cfg)
    for k in range(6):
        state.on_message(KEY, drone_state("r1", 0.5 * k, (5.0 + 2 * k, 20.0, 3.0)), 0.0)
        state.on_message(KEY, drone_state("d1", 0.5 * k, (5.0 + 2 * k, 10.0, 3.0)), 0.0)
    rows = state.rows(0.0)
    canvas = MapCanvas(state, 60, 30)
    lines = map_canvas(state, rows, 60, 30).lines()
    r1_row, d1_row = canvas.char_of(5.0, 20.0)[1], canvas.char_of(5.0, 10.0)[1]  # type: ignore[index]
    assert "•" in lines[r1_row] and "·" not in lines[r1_row] and "R" in lines[r1_row]
    assert "·" in lines[d1_row] and "•" not in lines[d1_row] and "1" in lines[d1_row]


def test_the_view_fits_the_height_it_is_given(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, mission_status(10.0, 7), 0.0)
    for width, height in ((120, 50), (100, 30), (80, 24), (80, 12)):
        lines = text_of(render(state, 0.5, width, height), width=width).splitlines()
        assert len(lines) <= height and all(len(line) <= width for line in lines)
    assert "events" not in text_of(render(state, 0.5, 80, 12), width=80)


def test_status_line_gives_phase_time_coverage_flying_persons_and_rtf(cfg) -> None:
    state = flying_state(cfg, wall=4.0)
    state.on_message(KEY, drone_state("d1", 0.0, (1.0, 1.0, 0.0)), 0.0)  # an older frame
    state.on_message(KEY, mission_status(10.0, 20, persons=(1, 0)), 4.0)
    line = status_line(state, 5.0)
    assert line.startswith("scanning | sim 10.0 s | coverage 20.0 % | ETA -")
    assert line.endswith("| flying 3/4 | sep 145.56 (d1-d2 at 10.0 s) | persons 1 found 0 "
                         "served | rtf - | dropped 0")


def test_the_lowest_separation_of_one_frame_shows_and_turns_red_below_1(cfg) -> None:
    state = flying_state(cfg)  # scouts 6 m apart, r1 on the ground (the rule spares it)
    assert state.separation.pair == ("d1", "d2")
    state.on_message(KEY, drone_state("d1", 11.0, (9.0, 7.0, 3.5)), 1.0)
    state.on_message(KEY, drone_state("r1", 11.0, (9.1, 7.0, 3.3)), 1.0)
    assert state.separation.minimum == pytest.approx(0.1**2 / 0.25 + 0.2**2 / 0.16)
    state.on_message(KEY, drone_state("d2", 12.0, (9.1, 7.0, 3.5)), 1.0)  # a frame alone
    assert state.separation.pair == ("d1", "r1") and state.separation.sim_time == 11.0
    header = render(state, 1.0, 160, 40).renderables[0].renderable
    assert "sep 0.29 (d1-r1 at 11.0 s)" in header.plain
    assert any("red" in str(span.style) for span in header.spans
               if header.plain[span.start:span.end].startswith("  sep"))


def test_the_drops_each_process_counted_show_in_the_event_log_and_the_plain_line(
        cfg: MissionConfig) -> None:
    state = DashboardState(cfg)
    state.on_message(KEY, dataclasses.replace(mission_status(1.0, 3), dropped=7), 0.5)
    state.on_message(KEY, dataclasses.replace(agent_status("d2", 1.0, "flying"), dropped=3), 0.5)
    assert state.dropped_by()["coordinator"] == 7 and state.dropped_by()["d2"] == 3
    assert "dropped 10" in status_line(state, 1.0)
    assert "dropped coordinator 7 d2 3" in text_of(render(state, 1.0, 140, 60))


def test_flying_leaves_out_drones_landed_or_on_the_failsafe(cfg) -> None:
    state = flying_state(cfg)  # three scouts flying, r1 idle at the base
    assert state.airborne() == 3 and "flying 3/4 |" in status_line(state, 0.5)
    # d3's agent died: its last status still says flying, but the world flies the failsafe
    state.on_message(KEY, drone_state("d3", 11.0, (16.0, 7.0, 3.0), failsafe=True), 0.6)
    assert state.airborne() == 2 and state.in_failsafe() == 1
    assert "flying 2/4 (1 failsafe) |" in status_line(state, 0.7)
    assert "persons 0 found / 0 served  flying 2/4 (1 failsafe)" in text_of(
        render(state, 0.7, 160, 40), width=160)  # the header
    state.on_message(KEY, WorldEvent("world", 700, 14.6, "failsafe_landed", "d3", ""), 0.8)
    assert state.airborne() == 2 and state.in_failsafe() == 0
    state.on_message(KEY, agent_status("d2", 15.0, "landed"), 0.9)
    assert "flying 1/4 |" in status_line(state, 1.0)
    state.on_message(KEY, WorldEvent("world", 800, 16.0, "agent_back", "d3", ""), 1.0)
    state.on_message(KEY, drone_state("d3", 16.1, (16.0, 7.0, 0.3)), 1.0)
    state.on_message(KEY, agent_status("d3", 16.1, "takeoff"), 1.0)
    assert state.airborne() == 2  # back under its agent, taking off again


def test_a_loss_names_the_drones_role_at_the_time(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, event("drone_lost", 11.0, "r1", detail="token withdrawn"), 0.1)
    state.on_message(KEY, event("rescue_dispatched", 11.5, "d1", 1, (5.0, 5.0, 0.0)), 0.1)
    state.on_message(KEY, event("drone_lost", 12.0, "d1", detail="token withdrawn"), 0.1)
    state.on_message(KEY, event("drone_lost", 13.0, "d2", detail="silent"), 0.1)
    state.on_message(KEY, event("drone_lost", 14.0, "d3", detail="scout d3 lost (token "
                                "withdrawn) with 5 cells left; re-split: d1 3, d2 2"), 0.1)
    texts = [e.text for e in state.events if e.kind == "drone_lost"]
    assert texts == ["rescue drone r1 lost: token withdrawn",
                     "scout standing in as rescue drone d1 lost: token withdrawn",
                     "scout d2 lost: silent",  # the coordinator's own words, named already:
                     "scout d3 lost (token withdrawn) with 5 cells left; re-split: d1 3, d2 2"]


def test_events_are_listed_in_sim_time_order_whatever_order_they_came_in(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, WorldEvent("world", 700, 14.5, "collision", "d1", "hit tree 12"), 1.0)
    state.on_message(KEY, event("person_found", 12.0, "d2", 1, (14.0, 7.5, 0.0)), 1.1)
    state.on_message(KEY, agent_status("d3", 13.0, "flying", replans=1), 1.2)
    state.on_message(KEY, event("relief_delivered", 12.0, "r1", 1, (14.0, 7.5, 0.0)), 1.3)
    assert [e.sim_time for e in state.events] == [12.0, 12.0, 13.0, 14.5]
    assert state.events[0].kind == "person_found"  # of the same time, first come first
    text = text_of(render(state, 1.5, 160, 40), width=160)
    at = [text.index(s) for s in ("person 1 found by d2", "relief delivered to person 1",
                                  "d3 replanned", "d1 collision")]
    assert at == sorted(at)
    small = DashboardState(cfg, event_lines=3)
    for t in (5.0, 1.0, 4.0, 2.0, 3.0):
        small.on_message(KEY, WorldEvent("world", round(t * 48), t, "collision", "d1", ""), 0.0)
    assert [e.sim_time for e in small.events] == [3.0, 4.0, 5.0]  # the latest three


def test_a_long_event_wraps_under_its_text_instead_of_being_cut(cfg) -> None:
    state = flying_state(cfg)
    detail = " ".join(f"word{i:02d}" for i in range(40))  # 279 characters
    state.on_message(KEY, event("drone_lost", 20.0, "d2", detail=detail), 0.1)
    state.on_message(KEY, event("person_found", 21.0, "d1", 2, (3.0, 3.0, 0.0)), 0.1)
    width = 60
    lines = text_of(event_log(state, width, 20), width=width).splitlines()
    body = [line[2:-2] for line in lines[1:-1]]  # inside the borders and padding
    assert "…" not in "".join(lines) and all(len(line) <= width for line in lines)
    first = next(i for i, line in enumerate(body) if "scout d2 lost" in line)
    assert body[first].startswith("   20.0 s  scout d2 lost: word00")
    rest = [line for line in body[first + 1:] if line.strip()][:-1]  # up to person 2's
    assert rest and all(line.startswith(" " * TIME_COLUMN) for line in rest)
    words = " ".join(line.strip() for line in body[first:first + 1 + len(rest)]).split()
    assert words[words.index("word00"):] == detail.split()
    assert "21.0 s  person 2 found by d1" in body[first + 1 + len(rest)]


def test_the_map_legend_explains_the_cell_colours_and_the_drone_markers(cfg) -> None:
    state = flying_state(cfg)
    state.on_message(KEY, mission_status(10.0, 30, unreachable=5), 0.0)
    text = text_of(render(state, 0.5, 160, 60), width=160)
    for entry in ("█ trunk", "░ unknown", "cell scanned", "cell unreachable", "1 scout d1",
                  "2 scout d2", "3 scout d3", "R rescue r1", "· trail", "• rescue trail",
                  "P person found", "+ served", "X unreachable person"):
        assert entry in text, entry
    items = {label: (glyph, style) for glyph, style, label in legend_items(state.rows(0.5))}
    assert items["cell scanned"][1] == COVERAGE_BG[1]  # the backgrounds the map draws
    assert items["cell unreachable"][1] == COVERAGE_BG[2]
    _, _, legend = map_layout(state, state.rows(0.5), 60, 40)
    assert 1 <= len(legend) <= 4 and all(line.cell_len <= 60 for line in legend)


def test_a_small_map_keeps_a_compact_legend_of_the_cell_colours_and_markers(cfg) -> None:
    state = flying_state(cfg)
    text = text_of(render(state, 0.5, 80, 30), width=80)
    for entry in ("scanned", "unreachable", "1 d1", "2 d2", "3 d3", "R r1"):
        assert entry in text, entry
    assert "rescue trail" not in text  # the whole legend does not fit
