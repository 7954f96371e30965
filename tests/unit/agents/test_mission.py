"""The task flight frame by frame: an ideal drone that is wherever its last setpoint put it (and
never below the ground), no processes, no physics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from agents.flight import TaskAnswer
from agents.mission import TaskFlight
from common.config import load_config
from common.control import Setpoint
from common.grid import GridGeometry
from common.messages import COORDINATOR, AgentMode, Task, TaskKind
from common.occupancy import blocked_from_circles

CFG = load_config()
DT = 1 / 48
REST = CFG.drone.height_m / 2
HOME = (1.0, 1.0)
EMPTY = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), np.zeros((0, 3)), 0.25)
PASS = 0.4 * CFG.pass_radius(3.0)


def make_task(kind: TaskKind, assignment: int, waypoints=(), altitude: float = 3.0) -> Task:
    points = np.asarray(waypoints, "<f4").reshape(-1, 2)
    cells = np.arange(len(points), dtype="<u4") if kind is TaskKind.SCAN else np.zeros(0, "<u4")
    return Task(COORDINATOR, "d1", assignment, kind.value, altitude, points.tobytes(),
                cells.tobytes())


class Drone:
    """Flies ``flight`` perfectly: each frame it is at the previous frame's setpoint."""

    def __init__(self, flight: TaskFlight, xy=HOME) -> None:
        self.flight = flight
        self.position = np.array([xy[0], xy[1], REST])
        self.velocity = np.zeros(3)
        self.t = 0.0
        self.track: list[tuple[float, np.ndarray, AgentMode]] = []
        self.drops: list[float] = []

    def frame(self) -> Setpoint | None:
        sp = self.flight.update(self.t, self.position.copy(), self.velocity.copy(), DT)
        if self.flight.take_drop():
            self.drops.append(self.t)
        if sp is None:
            self.velocity = np.zeros(3)
        else:
            new = sp.position.copy()
            new[2] = max(new[2], REST)  # the ground
            self.velocity, self.position = (new - self.position) / DT, new
        self.t += DT
        self.track.append((self.t, self.position.copy(), self.flight.mode))
        return sp

    def fly(self, frames: int, until=None) -> int:
        """Up to ``frames`` frames, or until ``until(flight)``; the frames flown."""
        for k in range(1, frames + 1):
            self.frame()
            if until is not None and until(self.flight):
                return k
        return frames


def scout() -> TaskFlight:
    flight = TaskFlight(CFG.flight, CFG.control, CFG.planning, CFG.coverage.speed_mps,
                        CFG.coverage.accel_mps2, REST, np.random.default_rng(0), PASS,
                        CFG.rescue)
    flight.update_map(EMPTY, EMPTY)
    return flight


def rescuer() -> TaskFlight:
    flight = TaskFlight(CFG.flight, CFG.control, CFG.planning, CFG.rescue.speed_mps,
                        CFG.rescue.accel_mps2, REST, np.random.default_rng(0), 0.0, CFG.rescue)
    flight.update_map(EMPTY, EMPTY)
    return flight


TOUR = ((4.0, 1.0), (7.0, 1.0), (7.0, 4.0), (4.0, 4.0))


def test_without_a_task_it_waits_on_the_ground_with_the_motors_off() -> None:
    drone = Drone(scout())
    for _ in range(48):
        assert drone.frame() is None
    fl = drone.flight
    assert fl.mode is AgentMode.IDLE and not fl.arrived and fl.assignment == 0
    assert fl.progress == 0 and fl.skipped == () and fl.detail == ""
    assert fl.target == (HOME[0], HOME[1], REST)  # where it is
    assert np.allclose(drone.position, (*HOME, REST))
    assert fl.ended(drone.t) is None and not drone.drops


def test_a_scan_takes_off_straight_up_to_its_altitude_before_flying() -> None:
    drone = Drone(scout())
    assert drone.flight.assign(make_task(TaskKind.SCAN, 1, TOUR, altitude=3.5)) is \
        TaskAnswer.TAKEN
    drone.frame()
    assert drone.flight.mode is AgentMode.TAKEOFF and drone.flight.assignment == 1
    drone.fly(48 * 10, until=lambda f: f.mode is not AgentMode.TAKEOFF)
    climb = [p for _, p, mode in drone.track if mode is AgentMode.TAKEOFF]
    assert drone.flight.mode is AgentMode.FLYING
    assert all(np.allclose(p[:2], HOME) for p in climb)  # vertical
    assert all(b[2] >= a[2] for a, b in zip(climb, climb[1:]))  # only up
    assert climb[-1][2] == pytest.approx(3.5, abs=1e-3)  # the top, at the leg's end
    assert drone.position[2] == pytest.approx(3.5)  # and on at that altitude
    speed = max(b[2] - a[2] for a, b in zip(climb, climb[1:])) / DT
    assert speed <= min(CFG.coverage.speed_mps, CFG.control.max_climb_mps) + 1e-9


def test_a_scan_passes_near_every_waypoint_in_order_at_its_altitude_then_holds() -> None:
    drone = Drone(scout())
    drone.flight.assign(make_task(TaskKind.SCAN, 1, TOUR))
    passed_at = {}
    for _ in range(48 * 30):
        drone.frame()
        passed_at.setdefault(drone.flight.progress, drone.t)
        if drone.flight.arrived:
            break
    fl = drone.flight
    assert fl.arrived and fl.mode is AgentMode.HOLDING and fl.progress == len(TOUR)
    assert fl.skipped == () and fl.detail == ""
    assert sorted(passed_at) == list(range(len(TOUR) + 1))  # one waypoint after the other
    flying = [p for _, p, mode in drone.track if mode is AgentMode.FLYING]
    assert all(p[2] == pytest.approx(3.0) for p in flying)
    for k, goal in enumerate(TOUR):  # it went near each, before the next one counted
        before = [p for t, p, _ in drone.track if t <= passed_at[k + 1]]
        assert min(math.dist(p[:2], goal) for p in before) <= 2 * PASS
    x, y, z = fl.target
    assert math.dist((x, y), TOUR[-1]) <= PASS and z == 3.0
    held = drone.position.copy()
    drone.fly(48)
    assert np.allclose(drone.position, held) and fl.mode is AgentMode.HOLDING
    assert fl.record().legs >= 1 and fl.record().replans == 0 and fl.ended(drone.t) is None


def test_a_newer_task_replaces_the_current_one_at_once_and_an_older_one_is_ignored() -> None:
    drone = Drone(scout())
    drone.flight.assign(make_task(TaskKind.SCAN, 1, TOUR))
    drone.fly(48 * 30, until=lambda f: f.progress == 1)
    fl = drone.flight
    assert fl.mode is AgentMode.FLYING and fl.assignment == 1
    other = ((2.0, 8.0), (5.0, 8.0))
    assert fl.assign(make_task(TaskKind.SCAN, 3, other, altitude=3.5)) is TaskAnswer.TAKEN
    assert fl.assign(make_task(TaskKind.SCAN, 2, TOUR)) is TaskAnswer.STALE  # behind the pending
    assert fl.assignment == 1  # taken on at the next update
    drone.frame()
    assert fl.assignment == 3 and fl.progress == 0 and fl.mode is AgentMode.TAKEOFF
    climb_from = drone.position.copy()  # a new altitude: straight up to it first, where it is
    drone.fly(48 * 5, until=lambda f: f.mode is not AgentMode.TAKEOFF)
    assert fl.mode is AgentMode.FLYING
    assert np.allclose(drone.position, (*climb_from[:2], 3.5), atol=0.01)
    assert fl.assign(make_task(TaskKind.SCAN, 3, TOUR)) is TaskAnswer.STALE
    assert fl.assign(make_task(TaskKind.SCAN, 1, TOUR)) is TaskAnswer.STALE
    start = len(drone.track)
    drone.fly(48 * 30, until=lambda f: f.arrived)
    assert fl.arrived and fl.assignment == 3 and fl.progress == len(other)
    later = [p for _, p, _ in drone.track[start:]]
    assert math.dist(later[-1][:2], other[-1]) <= PASS and later[-1][2] == pytest.approx(3.5)
    assert min(math.dist(p[:2], TOUR[2]) for p in later) > 2.0  # the old tour was dropped
    assert fl.planning_totals()["legs"] >= 2  # the first task's legs still count


def test_a_return_flies_home_and_lands_with_the_motors_off() -> None:
    drone = Drone(scout())
    drone.flight.assign(make_task(TaskKind.SCAN, 1, TOUR[:2]))
    drone.fly(48 * 30, until=lambda f: f.arrived)
    drone.flight.assign(make_task(TaskKind.RETURN, 2, (HOME,)))
    drone.fly(48 * 30, until=lambda f: f.mode is AgentMode.LANDING)
    fl = drone.flight
    assert fl.mode is AgentMode.LANDING and not fl.arrived
    assert math.dist(drone.position[:2], HOME) <= CFG.flight.arrive_radius_m + 0.05
    drone.fly(48 * 30, until=lambda f: f.mode is AgentMode.LANDED)
    assert fl.mode is AgentMode.LANDED and fl.arrived
    assert drone.position[2] == pytest.approx(REST)
    assert drone.frame() is None and fl.mode is AgentMode.LANDED  # stays down
    assert fl.ended(drone.t) is None  # the mission ends it, not the flight


def test_a_new_task_after_landing_takes_off_again() -> None:
    drone = Drone(scout())
    drone.flight.assign(make_task(TaskKind.RETURN, 1, (HOME,)))
    drone.fly(48 * 20, until=lambda f: f.mode is AgentMode.LANDED)
    assert drone.flight.mode is AgentMode.LANDED
    drone.flight.assign(make_task(TaskKind.SCAN, 2, TOUR[:1]))
    drone.frame()
    assert drone.flight.mode is AgentMode.TAKEOFF


def test_hold_hovers_where_it_is_and_land_lands_there() -> None:
    drone = Drone(scout())
    drone.flight.assign(make_task(TaskKind.HOLD, 1))
    drone.fly(10)
    assert drone.flight.mode is AgentMode.IDLE and drone.flight.arrived is False  # on the ground
    drone.flight.assign(make_task(TaskKind.SCAN, 2, TOUR))
    drone.fly(48 * 30, until=lambda f: f.progress == 2)
    drone.flight.assign(make_task(TaskKind.HOLD, 3))
    drone.frame()
    held = drone.position.copy()
    drone.fly(48)
    assert drone.flight.mode is AgentMode.HOLDING and drone.flight.arrived
    assert np.allclose(drone.position, held)
    drone.flight.assign(make_task(TaskKind.LAND, 4))
    drone.fly(48 * 20, until=lambda f: f.mode is AgentMode.LANDED)
    assert drone.flight.mode is AgentMode.LANDED and drone.flight.arrived
    assert np.allclose(drone.position[:2], held[:2]) and drone.position[2] == pytest.approx(REST)


def test_a_rescue_descends_over_the_person_and_releases_the_package_once() -> None:
    drone = Drone(rescuer())
    person = (9.0, 6.0)
    drone.flight.assign(make_task(TaskKind.RESCUE, 1, (person,)))
    drone.fly(48 * 40, until=lambda f: f.arrived)
    fl = drone.flight
    assert fl.arrived and fl.mode is AgentMode.HOLDING and len(drone.drops) == 1
    assert math.dist(drone.position[:2], person) <= CFG.rescue.arrive_radius_m
    assert drone.position[2] == pytest.approx(CFG.rescue.delivery_height_m)
    [rescue] = fl.record().rescues
    assert rescue["assignment"] == 1 and rescue["target"] == list(person)
    assert rescue["delivered_at_s"] == round(drone.drops[0], 3) and rescue["reason"] == ""
    assert rescue["planned_m"] == pytest.approx(math.dist(HOME, person), abs=1e-6)
    drone.fly(48)
    assert len(drone.drops) == 1  # once


def test_a_scan_paused_while_the_coordinator_is_gone_holds_after_the_waypoint_ahead() -> None:
    drone = Drone(scout())
    drone.flight.assign(make_task(TaskKind.SCAN, 1, TOUR))
    drone.fly(48 * 30, until=lambda f: f.mode is AgentMode.FLYING)
    drone.flight.pause()
    drone.fly(48 * 30, until=lambda f: f.mode is AgentMode.HOLDING)
    fl = drone.flight
    assert fl.mode is AgentMode.HOLDING and fl.paused and fl.progress == 1 and not fl.arrived
    held = drone.position.copy()
    drone.fly(48 * 2)
    assert np.allclose(drone.position, held) and fl.progress == 1
    fl.resume()
    drone.fly(48 * 30, until=lambda f: f.arrived)
    assert fl.arrived and fl.progress == len(TOUR) and not fl.paused
