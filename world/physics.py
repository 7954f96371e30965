"""PyBullet physics of the world: a ground plane and quadrotors driven by their rotor speeds.

The only module that imports pybullet. Every call passes ``physicsClientId`` so that several
worlds can live in one process. Forces follow the rotor model of ``common.drone``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from common.config import DroneParams
from common.drone import SPIN, rotor_positions

URDF = Path(__file__).with_name("assets") / "cf2x.urdf"
# static compound bodies of nearby trunks keep the broadphase cheap; PyBullet's
# createCollisionShapeArray silently keeps only the first 16 shapes of an array
TRUNKS_PER_BODY = 16
PERSON_SIZE = (0.5, 1.7, 0.25)  # m: a person lying on the ground
PACKAGE_SIZE = (0.12, 0.12, 0.08)  # m: a relief package
PACKAGE_MASS_KG = 0.05
PACKAGE_COLOUR = (0.9, 0.1, 0.1, 1.0)
TRUNK_COLOUR = [0.45, 0.3, 0.15, 1.0]
PERSON_COLOUR = [1.0, 0.4, 0.0, 1.0]


@dataclass(frozen=True, slots=True)
class BodyState:
    """Kinematic state of one drone, world frame: position [m], quaternion (x, y, z, w)
    body -> world, velocity [m/s], angular velocity [rad/s]."""

    position: tuple[float, float, float]
    orientation: tuple[float, float, float, float]
    velocity: tuple[float, float, float]
    angular_velocity: tuple[float, float, float]


class Physics:
    """A PyBullet client with a ground plane and ``len(starts)`` drones resting at ``starts``."""

    def __init__(self, params: DroneParams, physics_hz: int, starts: Sequence[Sequence[float]],
                 gui: bool = False) -> None:
        self.params = params
        self.dt = 1.0 / physics_hz
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        c = self.client
        p.setGravity(0, 0, -params.gravity, physicsClientId=c)
        p.setTimeStep(self.dt, physicsClientId=c)
        plane = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=c)
        self.ground = p.createMultiBody(0, plane, physicsClientId=c)
        self.drones: list[int] = []
        for start in starts:
            body = p.loadURDF(str(URDF), list(start), flags=p.URDF_USE_INERTIA_FROM_FILE,
                              physicsClientId=c)
            p.changeDynamics(body, -1, mass=params.mass_kg,
                             localInertiaDiagonal=[params.ixx, params.iyy, params.izz],
                             linearDamping=0.0, angularDamping=0.0, physicsClientId=c)
            self.drones.append(body)
        self.gui = gui
        self.tree_bodies: set[int] = set()
        self.person_bodies: list[int] = []
        self.packages: list[int] = []
        self._rotor_pos = [list(map(float, r)) for r in rotor_positions(params)]
        self._rpm = np.zeros((len(self.drones), 4))
        self.steps = 0

    def close(self) -> None:
        if p.isConnected(self.client):
            p.disconnect(self.client)

    def __enter__(self) -> Physics:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def set_rpm(self, index: int, rpm: Sequence[float] | np.ndarray) -> None:
        """Command drone ``index``'s rotor speeds [RPM], clipped to [0, max_rpm]."""
        self._rpm[index] = np.clip(rpm, 0.0, self.params.max_rpm)

    def rpm(self, index: int) -> np.ndarray:
        return self._rpm[index].copy()

    def step(self, n: int = 1, each: Callable[[], None] | None = None) -> None:
        """Advance ``n`` physics steps, applying every drone's rotor forces at each step, and
        calling ``each`` after every step (``self.steps`` counts them)."""
        c, frame = self.client, p.LINK_FRAME
        squared = self._rpm**2
        # the same lift vectors [N; body] and yaw torques [N m; body] at every step
        lifts = [[[0.0, 0.0, f] for f in row] for row in (self.params.kf * squared).tolist()]
        yaws = [[0.0, 0.0, tz] for tz in (self.params.km * (squared @ SPIN)).tolist()]
        pushes = [(body, list(zip(lift, self._rotor_pos)), yaw)
                  for body, lift, yaw in zip(self.drones, lifts, yaws)]
        force, torque = p.applyExternalForce, p.applyExternalTorque
        for _ in range(n):
            for body, rotors, yaw in pushes:
                for lift, at in rotors:
                    force(body, -1, lift, at, frame, physicsClientId=c)
                torque(body, -1, yaw, frame, physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
            self.steps += 1
            if each is not None:
                each()

    def positions(self) -> np.ndarray:
        """Every drone's position, rows x, y, z [m; world]."""
        c = self.client
        return np.array([p.getBasePositionAndOrientation(b, physicsClientId=c)[0]
                         for b in self.drones])

    def add_forest(self, trees: np.ndarray, tree_height: float, persons: np.ndarray) -> None:
        """Static trunks (rows x, y, radius [m]) as compound bodies of up to
        ``TRUNKS_PER_BODY`` nearby trunks each, and persons (rows x, y) lying on the ground."""
        c = self.client
        ordered = trees  # grouped by 8 m squares, so that a body's trunks lie near each other
        if len(trees):
            ordered = trees[np.lexsort((trees[:, 1] // 8.0, trees[:, 0] // 8.0))]
        for start in range(0, len(ordered), TRUNKS_PER_BODY):
            chunk = ordered[start:start + TRUNKS_PER_BODY]
            n = len(chunk)
            frames = [[float(x), float(y), tree_height / 2] for x, y, _ in chunk]
            radii = [float(r) for r in chunk[:, 2]]
            # capsules: the same circle in every horizontal cut between the ground and the
            # crown (the round caps lie under the ground and above the trees), and PyBullet
            # casts rays against them four to five times faster than against cylinders
            shape = p.createCollisionShapeArray([p.GEOM_CAPSULE] * n, radii=radii,
                                                lengths=[tree_height] * n,
                                                collisionFramePositions=frames,
                                                physicsClientId=c)
            visual = -1
            if self.gui:
                visual = p.createVisualShapeArray([p.GEOM_CYLINDER] * n, radii=radii,
                                                  lengths=[tree_height] * n,
                                                  visualFramePositions=frames,
                                                  rgbaColors=[TRUNK_COLOUR] * n,
                                                  physicsClientId=c)
            body = p.createMultiBody(0, shape, visual, [0, 0, 0], useMaximalCoordinates=True,
                                     physicsClientId=c)
            self.tree_bodies.add(body)
        half = [v / 2 for v in PERSON_SIZE]
        for x, y in persons:
            shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=PERSON_COLOUR,
                                         physicsClientId=c)
            self.person_bodies.append(p.createMultiBody(
                0, shape, visual, [float(x), float(y), half[2]], useMaximalCoordinates=True,
                physicsClientId=c))

    def drop_package(self, position: tuple[float, float, float],
                     velocity: tuple[float, float, float]) -> int:
        """A relief package (a small box of ``PACKAGE_MASS_KG``) released at ``position`` [m;
        world] with ``velocity`` [m/s]; its body id."""
        c = self.client
        half = [v / 2 for v in PACKAGE_SIZE]
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c)
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=PACKAGE_COLOUR,
                                     physicsClientId=c)
        body = p.createMultiBody(PACKAGE_MASS_KG, shape, visual, list(position),
                                 physicsClientId=c)
        p.resetBaseVelocity(body, list(velocity), [0, 0, 0], physicsClientId=c)
        self.packages.append(body)
        return body

    def body_state(self, body: int) -> BodyState:
        """Position, orientation and velocities of any body (e.g. a package)."""
        c = self.client
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=c)
        vel, ang = p.getBaseVelocity(body, physicsClientId=c)
        return BodyState(tuple(pos), tuple(quat), tuple(vel), tuple(ang))  # type: ignore[arg-type]

    def cast_rays(self, starts: np.ndarray, ends: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First hit along each segment: (hit fraction in [0, 1], 1 if none; body id, -1)."""
        fractions = np.ones(len(starts))
        bodies = np.full(len(starts), -1, dtype=np.int64)
        step = p.MAX_RAY_INTERSECTION_BATCH_SIZE
        for lo in range(0, len(starts), step):
            # numThreads=0: Bullet's own worker threads
            hits = p.rayTestBatch(starts[lo:lo + step].tolist(), ends[lo:lo + step].tolist(),
                                  numThreads=0, physicsClientId=self.client)
            rows = np.array([hit[:3] for hit in hits], float).reshape(-1, 3)  # body, link, f
            hit = rows[:, 0] >= 0
            bodies[lo:lo + len(rows)][hit] = rows[hit, 0]
            fractions[lo:lo + len(rows)][hit] = rows[hit, 2]
        return fractions, bodies

    def touching(self, index: int) -> set[int]:
        """Bodies in contact with drone ``index`` now."""
        return {cp[2] for cp in p.getContactPoints(bodyA=self.drones[index],
                                                    physicsClientId=self.client)}

    def place(self, index: int, position: Sequence[float], orientation: Sequence[float]) -> None:
        """Put drone ``index`` at ``position`` [m; world] with ``orientation`` (quaternion x, y,
        z, w), at rest (for benchmarks and tests)."""
        body, c = self.drones[index], self.client
        p.resetBasePositionAndOrientation(body, list(position), list(orientation),
                                          physicsClientId=c)
        p.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=c)

    def box(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Drone ``index``'s axis-aligned bounding box (lower, upper corner) [m; world]."""
        lo, hi = p.getAABB(self.drones[index], physicsClientId=self.client)
        return np.array(lo), np.array(hi)

    def state(self, index: int) -> BodyState:
        body, c = self.drones[index], self.client
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=c)
        vel, ang = p.getBaseVelocity(body, physicsClientId=c)
        return BodyState(tuple(pos), tuple(quat), tuple(vel), tuple(ang))  # type: ignore[arg-type]
