"""The separation rule's decisions (``agents.airspace``) on hand-made traffic, and in closed loop:
task flights flown with perfect kinematics, the traffic made from them as the world makes it."""

from __future__ import annotations

import numpy as np
import pytest

from agents.airspace import AirspaceRule, activated, brake_reason, column, hold_reason
from agents.mission import TaskFlight
from common.config import load_config
from common.grid import GridGeometry
from common.messages import COORDINATOR, WORLD, AgentMode, Claim, Task, TaskKind, Traffic
from common.occupancy import blocked_from_circles
from common.separation import separation_values
from common.ticks import TICK_FRAMES
from world.failsafe import Failsafe
from world.physics import BodyState
from world.traffic import failsafe_claim, traffic_of

CFG = load_config()
DT = 1 / 48
REST = CFG.drone.height_m / 2
RULE = AirspaceRule(lag_s=2 * TICK_FRAMES * DT)
EMPTY = blocked_from_circles(GridGeometry(20.0, 20.0, 0.1), np.zeros((0, 3)), 0.25)


def traffic(*drones: tuple[str, tuple, tuple, Claim | None], frame: int = 8,
            lost: tuple[str, ...] = ()) -> Traffic:
    """Traffic of (id, position, velocity, claim) at ``frame``."""
    return Traffic(WORLD, frame, frame * DT, tuple(d[0] for d in drones),
                   tuple(tuple(map(float, d[1])) for d in drones),
                   tuple(tuple(map(float, d[2])) for d in drones),
                   tuple(d[3] for d in drones), tuple(d[0] in lost for d in drones))


STILL = (0.0, 0.0, 0.0)


def test_of_two_drones_converging_on_one_column_the_earlier_request_goes_first() -> None:
    a = column(5.0, 5.0, REST, 3.0, since=4)
    b = column(5.2, 5.0, REST, 3.5, since=0)  # asked a frame of traffic earlier
    sky = traffic(("d1", (5.0, 5.0, REST), STILL, a), ("d2", (5.2, 5.0, REST), STILL, b))
    assert hold_reason("d2", b, sky, RULE) is None
    why = hold_reason("d1", a, sky, RULE)
    assert why is not None and "d2 asked first" in why
    tie = traffic(("d1", (5.0, 5.0, REST), STILL, a), ("d2", (5.2, 5.0, REST), STILL,
                                                      column(5.2, 5.0, REST, 3.5, since=4)))
    assert hold_reason("d1", a, tie, RULE) is None  # same frame: the lower id first
    assert hold_reason("d2", tie.claims[1], tie, RULE) is not None  # type: ignore[arg-type]
    flying = traffic(("d1", (5.0, 5.0, REST), STILL, a),
                     ("d2", (5.2, 5.0, 1.0), (0, 0, 1.0), activated(b)))
    why = hold_reason("d1", a, flying, RULE)
    assert why is not None and "d2 flies a column 0.20 m away" in why


def test_a_request_waits_until_the_traffic_shows_it_and_parked_neighbours_go_together() -> None:
    a = column(1.0, 1.0, REST, 3.0, since=8)
    unheard = traffic(("d1", (1.0, 1.0, REST), STILL, None))
    assert hold_reason("d1", a, unheard, RULE) == "its request for the column is not heard yet"
    b = column(1.6, 1.0, REST, 3.5, since=0)  # the next pad, 0.6 m away, already climbing
    sky = traffic(("d1", (1.0, 1.0, REST), STILL, a),
                  ("d2", (1.6, 1.0, 2.0), (0, 0, 2.0), activated(b)))
    assert hold_reason("d1", a, sky, RULE) is None


def test_a_climb_through_a_cruising_drones_layer_waits_until_it_could_stop_short() -> None:
    climb = column(5.0, 5.0, REST, 4.0, since=0)
    fast = traffic(("d1", (5.0, 5.0, REST), STILL, climb), ("d2", (3.0, 5.0, 3.5), (2, 0, 0), None))
    why = hold_reason("d1", climb, fast, RULE)
    assert why is not None and "d2 is 2.00 m from the column at 3.5 m" in why
    away = traffic(("d1", (5.0, 5.0, REST), STILL, climb), ("d2", (1.0, 5.0, 3.5), (2, 0, 0), None))
    assert hold_reason("d1", climb, away, RULE) is None  # 4 m: it stops within 2.3 m
    above = traffic(("d1", (5.0, 5.0, REST), STILL, climb), ("d2", (5.0, 5.0, 4.5), STILL, None))
    assert hold_reason("d1", climb, above, RULE) is None  # 0.5 m above the top: clear
    lower = column(5.0, 5.0, REST, 3.0, since=0)
    under = traffic(("d1", (5.0, 5.0, REST), STILL, lower), ("d2", (5.0, 5.0, 3.5), STILL, None))
    assert hold_reason("d1", lower, under, RULE) is None  # climbs to 0.5 m below it


def test_a_cruise_stops_short_of_a_column_in_use_at_its_altitude_until_it_is_free() -> None:
    busy = activated(column(5.0, 5.0, REST, 4.0, since=0))
    sky = traffic(("d1", (5.0, 5.0, 2.0), (0, 0, 1), busy), ("d2", (3.0, 5.0, 3.5), STILL, None))
    path = np.array([[3.0, 5.0], [3.5, 5.0], [4.0, 5.0], [4.6, 5.0]])
    assert brake_reason("d2", 3.5, path, sky) == ("d1", "stopped short of d1's column (0.40 m)")
    assert brake_reason("d2", 3.5, path[:2], sky) is None  # not within what it needs to stop
    assert brake_reason("d2", 4.5, path, sky) is None  # above the column's reach
    held = brake_reason("d2", 3.5, path[:1], sky, yielding="d1")
    assert held is not None and held[0] == "d1"  # keeps yielding while the column is in use
    done = traffic(("d1", (5.0, 5.0, 4.0), STILL, None), ("d2", (3.0, 5.0, 3.5), STILL, None))
    assert brake_reason("d2", 3.5, path, done, yielding="d1") is None


def test_a_lost_drones_column_stays_blocked_until_the_world_says_it_landed() -> None:
    fs = Failsafe(np.array([5.0, 5.0, 3.0]), since=10.0)
    state = BodyState((5.3, 5.0, 3.0), (0, 0, 0, 1), (1.0, 0.0, 0.0), STILL)
    claim = failsafe_claim(fs, state, since=480)
    assert claim is not None and claim[6] and claim[2] == 0.0 and claim[3] == 3.0
    assert claim[4] == pytest.approx(0.3 + 0.5 + 0.1)  # drift, stopping distance, margin
    sky = traffic_of(484, 484 * DT, ("d1", "d2"),
                     [state, BodyState((2.0, 5.0, 2.5), (0, 0, 0, 1), STILL, STILL)],
                     [None, None], [(fs, 480), None])
    assert sky.lost == (True, False) and sky.claims[0] == claim
    path = np.array([[2.0, 5.0], [3.0, 5.0], [4.0, 5.0]])
    why = brake_reason("d2", 2.5, path, sky)  # below it: the failsafe descends through
    assert why is not None and "d1's lost drone" in why[1]
    takeoff = column(4.6, 5.0, REST, 3.5, since=480)
    ground = traffic_of(484, 484 * DT, ("d1", "d3"),
                        [state, BodyState((4.6, 5.0, REST), (0, 0, 0, 1), STILL, STILL)],
                        [None, takeoff], [(fs, 480), None])
    why = hold_reason("d3", takeoff, ground, RULE)
    assert why is not None and "d1 is lost" in why
    fs.landed = True
    assert failsafe_claim(fs, state, since=480) is None


# -- closed loop ------------------------------------------------------------------------------


def task(drone: str, kind: TaskKind, assignment: int, waypoints=(), altitude: float = 3.0
         ) -> Task:
    points = np.asarray(waypoints, "<f4").reshape(-1, 2)
    cells = np.arange(len(points), dtype="<u4") if kind is TaskKind.SCAN else np.zeros(0, "<u4")
    return Task(COORDINATOR, drone, assignment, kind.value, altitude, points.tobytes(),
                cells.tobytes())


class Sky:
    """Task flights flown perfectly (each frame at the previous frame's setpoint), with the
    world's traffic made from them every ``TICK_FRAMES`` frames."""

    def __init__(self, pads: dict[str, tuple[float, float]]) -> None:
        self.ids = list(pads)
        self.flights = {d: TaskFlight(CFG.flight, CFG.control, CFG.planning, 2.0, 3.0, REST,
                                      np.random.default_rng(0), 0.0, CFG.rescue, drone_id=d,
                                      rule=RULE) for d in pads}
        for f in self.flights.values():
            f.update_map(EMPTY, EMPTY)
        self.position = {d: np.array([x, y, REST]) for d, (x, y) in pads.items()}
        self.velocity = {d: np.zeros(3) for d in pads}
        self.claims: dict[str, Claim | None] = dict.fromkeys(pads)
        self.frame = 0
        self.least = np.inf
        self.modes: dict[str, set[str]] = {d: set() for d in pads}

    def fly(self, frames: int) -> None:
        for _ in range(frames):
            if self.frame % TICK_FRAMES == 0:
                states = [BodyState(tuple(self.position[d]), (0, 0, 0, 1),
                                    tuple(self.velocity[d]), STILL) for d in self.ids]
                sky = traffic_of(self.frame, self.frame * DT, self.ids, states,
                                 [self.claims[d] for d in self.ids], [None] * len(self.ids))
                for f in self.flights.values():
                    f.see_traffic(sky)
            for d, f in self.flights.items():
                sp = f.update(self.frame * DT, self.position[d].copy(),
                              self.velocity[d].copy(), DT)
                self.claims[d] = f.claim
                self.modes[d].add(f"{f.mode.value}: {f.detail}")
                new = self.position[d] if sp is None else np.maximum(sp.position,
                                                                      [-1e9, -1e9, REST])
                self.velocity[d], self.position[d] = (new - self.position[d]) / DT, new.copy()
            self.least = min(self.least, float(separation_values(
                np.array([self.position[d] for d in self.ids])).min()))
            self.frame += 1


def test_a_climb_under_a_cruising_drone_waits_and_the_cruise_never_enters_its_column() -> None:
    sky = Sky({"d1": (0.0, 5.0), "d2": (5.0, 5.0)})
    sky.flights["d1"].assign(task("d1", TaskKind.SCAN, 1, ((10.0, 5.0),), altitude=3.5))
    while sky.position["d1"][0] < 3.0:  # up and on its way across d2's pad
        sky.fly(1)
    sky.flights["d2"].assign(task("d2", TaskKind.SCAN, 1, ((5.0, 9.0),), altitude=4.0))
    sky.fly(48 * 12)
    assert any("waiting for a clear column: d1 is" in m for m in sky.modes["d2"])
    assert not any("stopped short" in m for m in sky.modes["d1"])  # it passed first
    assert sky.flights["d1"].arrived and sky.flights["d2"].arrived
    assert sky.least >= 1.0


def test_a_cruise_across_a_column_granted_before_it_came_near_stops_short() -> None:
    sky = Sky({"d1": (0.0, 5.0), "d2": (5.0, 5.0)})
    sky.flights["d1"].assign(task("d1", TaskKind.SCAN, 1, ((10.0, 5.0),), altitude=3.5))
    while sky.position["d1"][0] < 0.4:
        sky.fly(1)
    sky.flights["d2"].assign(task("d2", TaskKind.SCAN, 1, ((5.0, 9.0),), altitude=4.0))
    sky.fly(48 * 12)
    assert any("stopped short of d2's column" in m for m in sky.modes["d1"])
    assert sky.flights["d1"].arrived and sky.flights["d2"].arrived
    assert sky.least >= 1.0


def test_two_landings_on_one_spot_and_a_cruise_across_them_keep_apart() -> None:
    sky = Sky({"d1": (2.0, 2.0), "d2": (2.0, 6.0), "d3": (6.0, 2.0)})
    for k, d in enumerate(sky.ids):  # every drone up first
        sky.flights[d].assign(task(d, TaskKind.HOLD, 1, altitude=3.0 + 0.5 * k))
    sky.fly(48 * 4)
    sky.flights["d1"].assign(task("d1", TaskKind.RETURN, 2, ((4.0, 4.0),), altitude=3.0))
    sky.flights["d2"].assign(task("d2", TaskKind.RETURN, 2, ((4.2, 4.0),), altitude=3.5))
    sky.flights["d3"].assign(task("d3", TaskKind.SCAN, 2, ((4.0, 7.0),), altitude=4.0))
    for f in sky.flights.values():
        f.pause()  # the coordinator is gone: landings and the rule go on without it
    sky.fly(48 * 20)
    assert sky.flights["d1"].mode is AgentMode.LANDED and sky.flights["d2"].mode is \
        AgentMode.LANDED
    assert any("asked first" in m or "flies a column" in m
               for m in sky.modes["d1"] | sky.modes["d2"])
    assert sky.least >= 1.0


def test_drones_coming_home_across_each_others_pads_land_on_their_own_pads() -> None:
    """d1 comes home to (1, 1) from the east over d2's pad, d2 to (1.6, 1) from the west over
    d1's: each declares arrival up to ``arrive_radius_m`` short of its pad, on the other's side
    (0.4 m from the other's axis where it waits). Each lands down its own pad's column, 0.6 m
    from the other's, and they stay clear."""
    sky = Sky({"d1": (3.0, 1.0), "d2": (-0.4, 1.0)})
    sky.flights["d1"].assign(task("d1", TaskKind.HOLD, 1, altitude=3.0))
    sky.flights["d2"].assign(task("d2", TaskKind.HOLD, 1, altitude=3.5))
    sky.fly(48 * 4)
    sky.flights["d1"].assign(task("d1", TaskKind.RETURN, 2, ((1.0, 1.0),), altitude=3.0))
    sky.flights["d2"].assign(task("d2", TaskKind.RETURN, 2, ((1.6, 1.0),), altitude=3.5))
    sky.fly(48 * 20)
    for d, pad in (("d1", (1.0, 1.0)), ("d2", (1.6, 1.0))):
        assert sky.flights[d].mode is AgentMode.LANDED
        assert sky.position[d][:2] == pytest.approx(pad, abs=0.01)
    assert sky.least >= 1.0


def test_of_two_requests_the_one_whose_column_passes_the_other_drone_waits() -> None:
    """d2 at 3.5 m asks first to land 0.2 m from where d1, at 3.0 m, then asks to: d2's
    column passes d1 and d1's does not pass d2, so d1 goes first (by the request order alone
    each would wait for the other for ever), and d2 follows once d1 is down."""
    sky = Sky({"d1": (2.0, 2.0), "d2": (2.0, 6.0)})
    sky.flights["d1"].assign(task("d1", TaskKind.HOLD, 1, altitude=3.0))
    sky.flights["d2"].assign(task("d2", TaskKind.HOLD, 1, altitude=3.5))
    sky.fly(48 * 4)
    sky.flights["d2"].assign(task("d2", TaskKind.RETURN, 2, ((4.2, 4.0),), altitude=3.5))
    sky.fly(48)
    sky.flights["d1"].assign(task("d1", TaskKind.RETURN, 2, ((4.0, 4.0),), altitude=3.0))
    sky.fly(48 * 30)
    assert all(f.mode is AgentMode.LANDED for f in sky.flights.values())
    assert any("d1 goes first" in m for m in sky.modes["d2"])
    assert sky.least >= 1.0


def test_a_drone_settling_over_its_pad_counts_as_near_as_its_swing_may_bring_it() -> None:
    """d1 waits to land on its pad (1, 1), at rest 0.1 m past it at the turn of a swing away
    from d2's pad (1.6, 1): 0.7 m from d2's column, but it may swing back to 0.5 m. d2 holds
    until d1 has settled over its pad, 0.6 m away."""
    d1_pad = column(1.0, 1.0, REST, 3.0, since=4)
    d2_pad = column(1.6, 1.0, REST, 3.5, since=0)
    d2 = ("d2", (1.6, 1.0, 3.5), STILL, d2_pad)
    swinging = traffic(("d1", (0.9, 1.0, 3.0), STILL, d1_pad), d2)
    why = hold_reason("d2", d2_pad, swinging, RULE)
    assert why is not None and "d1 is 0.50 m from the column at 3.0 m" in why
    settled = traffic(("d1", (1.0, 1.0, 3.0), STILL, d1_pad), d2)
    assert hold_reason("d2", d2_pad, settled, RULE) is None
