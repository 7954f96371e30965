"""In-process missions for tests: a world and agents on threads, each with its own session."""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from agents.node import AgentNode, Outcome
from common.bus import Bus
from common.config import MissionConfig
from common.layout import launch_positions
from common.messages import WORLD, Beat, DroneState, Vec3, WorldEvent
from common.ticks import TICK_FRAMES
from coordinator.node import CoordinatorNode
from world.forest import Forest
from world.node import WorldNode
from world.perception import Perception
from world.physics import BodyState, Physics


@dataclass
class Observer:
    """A read-only session recording every drone state and world event."""

    bus: Bus
    states: list[DroneState] = field(default_factory=list)
    events: list[WorldEvent] = field(default_factory=list)

    def __post_init__(self) -> None:
        keys = self.bus.keys
        self.bus.subscribe(keys.all_drones("state"), DroneState,
                           lambda _k, m: self.states.append(m))
        self.bus.subscribe(keys.world_event, WorldEvent, lambda _k, m: self.events.append(m))

    def of(self, drone_id: str) -> list[DroneState]:
        return sorted((s for s in self.states if s.drone_id == drone_id), key=lambda s: s.frame)

    def kinds(self) -> list[tuple[str, str]]:
        return [(e.kind, e.drone_id) for e in self.events]


@dataclass
class Flight:
    """What an in-process flight left: the world node, the observer's record, each agent
    loop's result and every drone's final physics state."""

    world: WorldNode
    observer: Observer
    outcomes: dict[str, object]
    final: list[BodyState]
    agents: dict[str, AgentNode]
    coordinator: CoordinatorNode | None


class WorldPace:
    """Plays the world's heartbeat for a coordinator no agent paces: each ``beat`` says the
    world got ``TICK_FRAMES`` frames further, so the coordinator decides one more tick."""

    def __init__(self, bus: Bus, frame: int = 0) -> None:
        self._pub = bus.publisher(bus.keys.beat(WORLD))
        self.frame = frame

    def beat(self) -> None:
        self.frame += TICK_FRAMES
        self._pub.put(Beat(WORLD, self.frame))


def start_thread(target: Callable[[], object]) -> tuple[threading.Thread, list[object]]:
    result: list[object] = []
    thread = threading.Thread(target=lambda: result.append(target()), daemon=True)
    thread.start()
    return thread, result


def fly_agents(cfg: MissionConfig, make_bus: Callable[[str], Bus], targets: dict[str, Vec3],
               agent_loop: Callable[[AgentNode, threading.Event], object] | None = None,
               timeout_s: float = 120.0, forest: Forest | None = None,
               coordinator: bool = False) -> Flight:
    """Run the world until ``cfg.sim.max_sim_time_s`` with one agent per target, in ``forest``
    (none: an empty field) and with a coordinator if asked."""
    world_bus = make_bus("world")
    observer = Observer(make_bus("observer"))
    stop = threading.Event()
    coord = CoordinatorNode(cfg, make_bus("coordinator"), dispatch=False) if coordinator else None
    coord_run = start_thread(lambda: coord.run(stop)) if coord else None
    agents = {d: AgentNode(cfg, make_bus(f"agent-{d}"), d, t) for d, t in targets.items()}
    loop = agent_loop or (lambda a, s: a.run(s))
    runs = {d: start_thread(lambda a=a: loop(a, stop)) for d, a in agents.items()}
    with Physics(cfg.drone, cfg.sim.physics_hz, launch_positions(cfg)[:cfg.drones]) as physics:
        perception = None
        if forest is not None:
            physics.add_forest(forest.trees, forest.tree_height_m, forest.persons)
            perception = Perception(cfg, physics, forest, list(cfg.drone_ids),
                                    np.random.default_rng(cfg.seed))
        world = WorldNode(cfg, world_bus, physics, cfg.drone_ids, perception,
                          coordinator=coord is not None)
        world_thread, _ = start_thread(lambda: world.run(threading.Event()))
        world_thread.join(timeout_s)
        alive = world_thread.is_alive()
        final = [physics.state(i) for i in range(len(physics.drones))]
        stop.set()
        for thread, _ in runs.values():
            thread.join(10)
        if coord_run is not None:
            coord_run[0].join(10)
    assert not alive, "the world did not finish in time"
    outcomes = {d: r[0] if r else None for d, (_, r) in runs.items()}
    return Flight(world, observer, outcomes, final, agents, coord)


__all__ = ["Flight", "Observer", "Outcome", "WorldPace", "fly_agents", "start_thread"]
