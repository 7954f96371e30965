"""What the world senses and judges each frame beyond the dynamics: lidar scans, person
sightings, collisions, clearance to trunks. Also the ground-truth record for the evaluation:
the ground each detector saw (``world.coverage``), distances flown and trajectories.

``Perception.frame(...)`` returns the messages to publish; it only reads the physics. Each drone's
sensor noise comes from its own stream (``common.seeds.sensor_rng``), so one drone's scans and
sightings shift no other drone's noise.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from common.config import MissionConfig
from common.frames import yaw_of
from common.messages import WORLD, LidarScan, PersonSighting
from common.seeds import sensor_rng
from common.separation import SeparationRecord
from world.coverage import RESOLUTION_M, GroundCoverage, detector_every, write_npz
from world.forest import Forest
from world.physics import PERSON_SIZE, BodyState, Physics
from world.sensors import in_detector_view, lidar_angles, lidar_ranges, lidar_rays, sighting_offset

HARD_LANDING_MPS = 1.0  # ground contact faster than this counts as a collision
HARD_TILT_RAD = math.radians(60.0)  # or touching the ground this tilted
TRAJECTORY_HZ = 4.0  # trajectory samples per second of sim time (for figures)
COVERAGE_HISTORY_S = 1.0  # sim seconds between records of the seen area (for figures)


@dataclass
class DroneRecord:
    """Per-drone results for the run's evaluation."""

    collisions: list[dict] = field(default_factory=list)
    min_clearance_m: float = math.inf  # from the drone's centre to the nearest trunk surface
    closest: tuple = ()  # (sim time, position) of the closest approach
    scans: int = 0
    sightings: int = 0
    distance_m: float = 0.0  # horizontal distance flown
    trajectory: list[tuple[float, float, float, float]] = field(default_factory=list)  # t,x,y,z


class Perception:
    """Sensors and judges for the drones of ``physics`` in ``forest``. The sensor noise of each
    drone comes from ``rngs[drone id]``; without ``rngs``, from the mission's streams
    (``sensor_rng``); with one generator, from one child of it per drone (tests, benchmarks)."""

    def __init__(self, cfg: MissionConfig, physics: Physics, forest: Forest,
                 drone_ids: list[str],
                 rngs: Mapping[str, np.random.Generator] | np.random.Generator | None = None
                 ) -> None:
        self.cfg = cfg
        self.physics = physics
        self.forest = forest
        self.ids = drone_ids
        if rngs is None:
            self.rngs = [sensor_rng(cfg, d) for d in drone_ids]
        elif isinstance(rngs, np.random.Generator):
            self.rngs = rngs.spawn(len(drone_ids))
        else:
            self.rngs = [rngs[d] for d in drone_ids]
        sensors = cfg.sensors
        frame_hz = cfg.sim.frame_hz
        self.scan_every = max(1, round(frame_hz / sensors.lidar_hz))
        self.detect_every = detector_every(frame_hz, sensors)
        self.angle_min, self.angle_step = lidar_angles(sensors)
        self._trees = cKDTree(forest.trees[:, :2]) if len(forest.trees) else None
        self.person_points = np.column_stack(
            [forest.persons, np.full(len(forest.persons), PERSON_SIZE[2])]) \
            if len(forest.persons) else np.zeros((0, 3))
        self.records = {d: DroneRecord() for d in drone_ids}
        self.separation = SeparationRecord(tuple(drone_ids))
        self.trunks_hit: set[int] = set()
        self._touching: list[set[int]] = [set() for _ in drone_ids]
        self.coverage = GroundCoverage(forest, sensors, RESOLUTION_M, drone_ids)
        self._last: list[tuple[float, float, float, float] | None] = [None] * len(drone_ids)
        self._t = 0.0  # sim time [s] of the last observed frame
        # a sample every round(frame_hz / TRAJECTORY_HZ) frames, robust to rounding of t
        self._sample_gap = max(1, round(frame_hz / TRAJECTORY_HZ)) / frame_hz - 0.5 / frame_hz

    def _scan(self, i: int, frame: int, t: float, s: BodyState) -> LidarScan:
        pos = np.asarray(s.position)
        starts, ends = lidar_rays(pos, yaw_of(s.orientation), self.cfg.sensors)
        fractions, _ = self.physics.cast_rays(starts, ends)
        hit = fractions < 1.0
        if hit.any() and self._trees is not None:
            points = starts[hit] + (ends[hit] - starts[hit]) * fractions[hit, None]
            _, nearest = self._trees.query(points[:, :2])
            self.trunks_hit.update(np.atleast_1d(nearest).tolist())
        ranges = lidar_ranges(fractions, self.cfg.sensors, self.rngs[i])
        self.records[self.ids[i]].scans += 1
        return LidarScan(WORLD, self.ids[i], frame, t, self.angle_min, self.angle_step,
                         self.cfg.sensors.lidar_range_m, ranges.tobytes())

    def _sightings(self, i: int, frame: int, t: float, s: BodyState) -> list[PersonSighting]:
        pos = np.asarray(s.position)
        seen = np.flatnonzero(in_detector_view(pos, self.person_points, self.cfg.sensors))
        if not len(seen):
            return []
        # aim the line-of-sight ray at the body's middle: a ray that ends on its top face may
        # miss it
        targets = self.person_points[seen] - np.array([0.0, 0.0, PERSON_SIZE[2] / 2])
        _, bodies = self.physics.cast_rays(np.repeat(pos[None, :], len(seen), 0), targets)
        out = []
        yaw = yaw_of(s.orientation)
        for k, body in zip(seen, bodies):
            if body == self.physics.person_bodies[k]:  # line of sight: the person comes first
                offset = sighting_offset(pos, yaw, self.person_points[k], self.cfg.sensors,
                                         self.rngs[i])
                out.append(PersonSighting(WORLD, self.ids[i], frame, t, offset))
        self.records[self.ids[i]].sightings += len(out)
        return out

    def observe(self, frame: int, t: float,
                states: list[BodyState]) -> list[LidarScan | PersonSighting]:
        """The sensor messages of this frame (scans staggered across drones)."""
        out: list[LidarScan | PersonSighting] = []
        for i, s in enumerate(states):
            self._track(i, t, s)
            if (frame + i) % self.scan_every == 0:
                out.append(self._scan(i, frame, t, s))
            if (frame + i) % self.detect_every == 0:
                self.coverage.update(i, s.position)
                if len(self.person_points):
                    out += self._sightings(i, frame, t, s)
        self._t = t
        self.coverage.record_due(t, COVERAGE_HISTORY_S)
        return out

    def _track(self, i: int, t: float, s: BodyState) -> None:
        """Distance flown and trajectory samples of drone ``i``."""
        x, y, z = (float(v) for v in s.position)
        rec = self.records[self.ids[i]]
        last = self._last[i]
        if last is not None:
            rec.distance_m += math.hypot(x - last[1], y - last[2])
        if not rec.trajectory or t - rec.trajectory[-1][0] >= self._sample_gap:
            rec.trajectory.append((t, x, y, z))
        self._last[i] = (t, x, y, z)

    def tick(self) -> None:
        """After every physics step: the separation between the drones (``common.separation``)."""
        self.separation.observe(self.physics.steps * self.physics.dt, self.physics.positions())

    def judge(self, t: float, states: list[BodyState]) -> list[tuple[str, str]]:
        """New collisions after this frame's physics, as (drone id, what it hit); updates each
        drone's clearance."""
        found = []
        low = [i for i, s in enumerate(states) if s.position[2] < self.forest.tree_height_m]
        if self._trees is not None and low:  # one query for every drone among the trunks
            d, k = self._trees.query([states[i].position[:2] for i in low],
                                     k=min(4, len(self.forest.trees)))
            gaps = (d - self.forest.trees[k, 2]).reshape(len(low), -1).min(axis=1)
            for i, gap in zip(low, gaps.tolist()):
                rec = self.records[self.ids[i]]
                if gap < rec.min_clearance_m:
                    rec.min_clearance_m = gap
                    rec.closest = (round(t, 2), tuple(round(v, 2) for v in states[i].position))
        for i, s in enumerate(states):
            now = self.physics.touching(i)
            for body in now - self._touching[i]:
                what = self._classify(body, s)
                if what:
                    self.records[self.ids[i]].collisions.append(
                        {"sim_time_s": round(t, 3), "with": what,
                         "position": [round(v, 3) for v in s.position]})
                    found.append((self.ids[i], what))
            self._touching[i] = now
        return found

    def _classify(self, body: int, s: BodyState) -> str | None:
        if body in self.physics.tree_bodies:
            return "tree"
        if body in self.physics.drones:
            return f"drone {self.ids[self.physics.drones.index(body)]}"
        if body in self.physics.person_bodies:
            return "person"
        if body == self.physics.ground:
            speed = math.sqrt(sum(v * v for v in s.velocity))
            x, y = s.orientation[0], s.orientation[1]
            tilt = math.acos(max(-1.0, min(1.0, 1 - 2 * (x * x + y * y))))
            if speed > HARD_LANDING_MPS or tilt > HARD_TILT_RAD:
                return "ground"
        return None

    def results(self) -> dict:
        """Per-drone collisions and clearance, the separation between drones, and which trunks
        any beam hit (for recall)."""
        return {"drones": {d: {"collisions": r.collisions,
                               "min_clearance_m": (None if math.isinf(r.min_clearance_m)
                                                   else round(r.min_clearance_m, 4)),
                               "closest_approach": r.closest,
                               "scans": r.scans, "sightings": r.sightings,
                               "distance_m": round(r.distance_m, 3)}
                           for d, r in self.records.items()},
                "separation": self.separation.results(),
                "trunks_hit": sorted(self.trunks_hit),
                "ground_coverage": self.coverage.results()}

    def trajectories(self) -> dict[str, np.ndarray]:
        """Per drone id the sampled trajectory, rows (sim time [s], x, y, z [m; world]), ending
        with the last observed state."""
        out = {}
        for i, d in enumerate(self.ids):
            rows = list(self.records[d].trajectory)
            last = self._last[i]
            if last is not None and (not rows or rows[-1][0] < last[0]):
                rows.append(last)
            out[d] = np.array(rows, float).reshape(-1, 4)
        return out

    def save_arrays(self, run_dir: Path) -> None:
        """Write ``coverage.npz`` (``GroundCoverage.save``), ``coverage_history.npz`` (the seen
        area [m^2] against sim time, recorded once per sim second and now: ``t``, ``all`` and
        one array per drone id) and ``trajectories.npz`` (one (n, 4) array per drone id: t, x,
        y, z) into ``run_dir``, each crash-safely."""
        run_dir = Path(run_dir)
        self.coverage.save(run_dir / "coverage.npz")
        self.coverage.record(self._t)
        self.coverage.save_history(run_dir / "coverage_history.npz")
        write_npz(run_dir / "trajectories.npz", **self.trajectories())
