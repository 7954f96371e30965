"""PyBullet physics of the world: a ground plane and quadrotors driven by their rotor speeds.

The only module that imports pybullet. Every call passes ``physicsClientId`` so that several
worlds can live in one process. Forces follow the rotor model of ``common.drone``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as p

from common.config import DroneParams
from common.drone import SPIN, rotor_positions

URDF = Path(__file__).with_name("assets") / "cf2x.urdf"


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

    def set_rpm(self, index: int, rpm: Sequence[float]) -> None:
        """Command drone ``index``'s rotor speeds [RPM], clipped to [0, max_rpm]."""
        self._rpm[index] = np.clip(rpm, 0.0, self.params.max_rpm)

    def rpm(self, index: int) -> np.ndarray:
        return self._rpm[index].copy()

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps, applying every drone's rotor forces at each step."""
        c = self.client
        forces = self.params.kf * self._rpm**2
        yaw_torques = self.params.km * (self._rpm**2 @ SPIN)
        for _ in range(n):
            for body, f, tz in zip(self.drones, forces, yaw_torques):
                for i in range(4):
                    p.applyExternalForce(body, -1, [0.0, 0.0, float(f[i])], self._rotor_pos[i],
                                         p.LINK_FRAME, physicsClientId=c)
                p.applyExternalTorque(body, -1, [0.0, 0.0, float(tz)], p.LINK_FRAME,
                                      physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
        self.steps += n

    def state(self, index: int) -> BodyState:
        body, c = self.drones[index], self.client
        pos, quat = p.getBasePositionAndOrientation(body, physicsClientId=c)
        vel, ang = p.getBaseVelocity(body, physicsClientId=c)
        return BodyState(tuple(pos), tuple(quat), tuple(vel), tuple(ang))  # type: ignore[arg-type]
