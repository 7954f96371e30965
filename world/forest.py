"""The unknown forest: trunk positions and radii, and where the persons lie. Pure numpy.

``generate_forest(cfg, base_xy, rng)`` places trunks uniformly at random in the area, keeping
``min_spacing_m`` of free gap between trunk surfaces and the launch area around the base clear,
then places persons on free ground with ``person_clearance_m`` from every trunk surface and
``person_spacing_m`` from each other. ``mission_forest(cfg)`` is the mission's, from its forest
stream (``common.seeds``). Only the world process knows the result; it writes it to the run
directory for evaluation afterwards.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common.config import ConfigError, ForestConfig, MissionConfig
from common.files import write_json
from common.layout import BASE_XY
from common.seeds import FOREST, SENSORS, forest_rng, stream

MAX_TRIES_PER_ITEM = 500
RING_RADIUS_M = 2.0  # the ring of trunks around an enclosed person: its radius ...
RING_TRUNK_M = 0.2  # ... the radius of its trunks ...
RING_GAP_M = 0.45  # ... and the gap between them (a drone's body needs 0.12 m, its inflated
# outline 1 m: no planner sends it through, and the detector sees between the trunks)


@dataclass(frozen=True)
class Forest:
    """Trunks as rows (x, y, radius) [m; world] and persons as rows (x, y) [m; world]."""

    width_m: float
    height_m: float
    trees: np.ndarray  # (N, 3)
    persons: np.ndarray  # (M, 2)
    tree_height_m: float

    def to_json(self) -> dict:
        return {"width_m": self.width_m, "height_m": self.height_m,
                "tree_height_m": self.tree_height_m,
                "trees": [[round(float(v), 4) for v in t] for t in self.trees],
                "persons": [[round(float(v), 4) for v in p] for p in self.persons]}

    @staticmethod
    def from_json(data: dict) -> Forest:
        return Forest(float(data["width_m"]), float(data["height_m"]),
                      np.asarray(data["trees"], float).reshape(-1, 3),
                      np.asarray(data["persons"], float).reshape(-1, 2),
                      float(data["tree_height_m"]))

    def write(self, path: Path) -> None:
        write_json(path, self.to_json())

    @staticmethod
    def read(path: Path) -> Forest:
        return Forest.from_json(json.loads(Path(path).read_text()))


class _Grid:
    """A spatial hash of placed discs for fast spacing checks."""

    def __init__(self, cell: float) -> None:
        self.cell = cell
        self.items: dict[tuple[int, int], list[tuple[float, float, float]]] = {}

    def near(self, x: float, y: float) -> list[tuple[float, float, float]]:
        i, j = int(x // self.cell), int(y // self.cell)
        out: list[tuple[float, float, float]] = []
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                out += self.items.get((i + di, j + dj), [])
        return out

    def add(self, x: float, y: float, r: float) -> None:
        self.items.setdefault((int(x // self.cell), int(y // self.cell)), []).append((x, y, r))


def generate_forest(cfg: ForestConfig, base_xy: tuple[float, float],
                    rng: np.random.Generator) -> Forest:
    """A forest as configured; raises ``ConfigError`` if it cannot be packed that densely."""
    widest = max(cfg.radius_max_m, cfg.person_clearance_m,
                 RING_RADIUS_M + RING_TRUNK_M if cfg.enclose_first_person else 0.0)
    grid = _Grid(2 * widest + cfg.min_spacing_m)
    trees: list[tuple[float, float, float]] = []
    persons: list[tuple[float, float]] = []
    if cfg.person_x_m >= 0 and cfg.person_y_m >= 0 and cfg.persons:
        persons.append((cfg.person_x_m, cfg.person_y_m))
        grid.add(cfg.person_x_m, cfg.person_y_m, cfg.person_clearance_m)  # keeps trunks away
        if cfg.enclose_first_person:
            n = math.ceil(2 * math.pi * RING_RADIUS_M / (2 * RING_TRUNK_M + RING_GAP_M))
            for k in range(n):
                a = 2 * math.pi * k / n
                ring = (cfg.person_x_m + RING_RADIUS_M * math.cos(a),
                        cfg.person_y_m + RING_RADIUS_M * math.sin(a), RING_TRUNK_M)
                trees.append(ring)
            grid.add(cfg.person_x_m, cfg.person_y_m, RING_RADIUS_M + RING_TRUNK_M)
    wanted = cfg.trees + len(trees)
    for _ in range(cfg.trees * MAX_TRIES_PER_ITEM):
        if len(trees) == wanted:
            break
        r = float(rng.uniform(cfg.radius_min_m, cfg.radius_max_m))
        x = float(rng.uniform(r, cfg.width_m - r))
        y = float(rng.uniform(r, cfg.height_m - r))
        if math.hypot(x - base_xy[0], y - base_xy[1]) < cfg.launch_clearance_m + r:
            continue
        if all(math.hypot(x - a, y - b) >= r + c + cfg.min_spacing_m for a, b, c in
               grid.near(x, y)):
            trees.append((x, y, r))
            grid.add(x, y, r)
    if len(trees) < wanted:
        raise ConfigError(f"forest.trees: only {len(trees)} of {cfg.trees} trunks fit in "
                          f"{cfg.width_m} x {cfg.height_m} m with {cfg.min_spacing_m} m spacing")
    reach = cfg.person_clearance_m
    for _ in range(max(cfg.persons, 1) * MAX_TRIES_PER_ITEM):
        if len(persons) == cfg.persons:
            break
        x = float(rng.uniform(1.0, cfg.width_m - 1.0))
        y = float(rng.uniform(1.0, cfg.height_m - 1.0))
        if math.hypot(x - base_xy[0], y - base_xy[1]) < cfg.launch_clearance_m:
            continue
        clear = all(math.hypot(x - a, y - b) >= c + reach for a, b, c in grid.near(x, y))
        apart = all(math.hypot(x - a, y - b) >= cfg.person_spacing_m for a, b in persons)
        if clear and apart:
            persons.append((x, y))
    if len(persons) < cfg.persons:
        raise ConfigError(f"forest.persons: no free ground left for {cfg.persons} persons")
    return Forest(cfg.width_m, cfg.height_m, np.array(trees).reshape(-1, 3),
                  np.array(persons).reshape(-1, 2), cfg.tree_height_m)


def mission_rngs(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """Kept for ``scripts/bench_lockstep_cpu.py`` only: the world's two streams from before the
    split, the forest's and one that ``Perception`` splits per drone. The mission's streams are
    ``common.seeds``'s."""
    return stream(seed, FOREST), stream(seed, SENSORS)


def mission_forest(cfg: MissionConfig) -> Forest:
    """The forest the world builds for ``cfg`` (the same one on every call)."""
    return generate_forest(cfg.forest, BASE_XY, forest_rng(cfg))
