"""The scene as Foxglove messages (``foxglove.messages``), all in the ``world`` frame (x east,
y north, z up, metres, origin at the base corner); pure.

Each function builds one topic's message from what it is given; ``stamp`` is a sim time [s].
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from foxglove.messages import (
    ArrowPrimitive,
    Color,
    CubePrimitive,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from common.grid import CellStatus, GridGeometry
from scripts.view3d.scene import DroneView, Person, PersonState, Rescue, Scene

FRAME = "world"
IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)

ROLE_RGB = {"scout": (0.20, 0.55, 1.00), "rescue": (1.00, 0.55, 0.10)}
MODE_RGB = {"failsafe": (0.90, 0.10, 0.10), "lost": (0.90, 0.10, 0.10),
            "holding": (1.00, 0.85, 0.10)}
QUIET_MODES = ("landed", "idle", "unknown")  # drawn dimmed
CELL_RGBA = {CellStatus.PENDING: (0.55, 0.55, 0.55, 0.25),
             CellStatus.SCANNED: (0.20, 0.75, 0.30, 0.35),
             CellStatus.UNREACHABLE: (0.85, 0.15, 0.15, 0.45)}
PERSON_RGB = {PersonState.FOUND: (1.00, 0.90, 0.00), PersonState.DISPATCHED: (1.00, 0.60, 0.00),
              PersonState.SERVED: (0.10, 0.85, 0.25), PersonState.UNREACHABLE: (0.85, 0.10, 0.10)}
MAP_RGBA = (0.45, 0.30, 0.15, 0.9)  # occupied cells of the shared map
TRUNK_RGBA = (0.35, 0.35, 0.35, 0.35)  # the true trunks
BODY_M = (0.24, 0.24, 0.06)  # a drone's body as drawn [m], larger than the 0.12 m frame
MAP_HEIGHT_M = 2.0  # occupied map cells are drawn as columns this tall


def stamp_of(sim_s: float) -> Timestamp:
    ns = max(0, round(sim_s * 1e9))
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def color(rgb: Sequence[float], a: float = 1.0) -> Color:
    return Color(r=float(rgb[0]), g=float(rgb[1]), b=float(rgb[2]), a=float(a))


def vec(x: float, y: float, z: float) -> Vector3:
    return Vector3(x=float(x), y=float(y), z=float(z))


def pt(x: float, y: float, z: float) -> Point3:
    return Point3(x=float(x), y=float(y), z=float(z))


def at(x: float, y: float, z: float, q: Quaternion = IDENTITY) -> Pose:
    return Pose(position=vec(x, y, z), orientation=q)


def entity(entity_id: str, sim_s: float, **primitives: object) -> SceneEntity:
    return SceneEntity(id=entity_id, frame_id=FRAME, timestamp=stamp_of(sim_s),
                       **primitives)  # type: ignore[arg-type]


def ground(width_m: float, height_m: float, sim_s: float) -> SceneUpdate:
    """The mission area as a thin slab under z = 0, and its border."""
    slab = CubePrimitive(pose=at(width_m / 2, height_m / 2, -0.02), size=vec(width_m, height_m,
                                                                             0.04),
                         color=color((0.16, 0.24, 0.14)))
    corners = [(0, 0), (width_m, 0), (width_m, height_m), (0, height_m)]
    border = LinePrimitive(type=LinePrimitiveLineType.LineLoop, pose=at(0, 0, 0.01),
                           thickness=0.08, points=[pt(x, y, 0) for x, y in corners],
                           color=color((1, 1, 1), 0.8))
    return SceneUpdate(entities=[entity("area", sim_s, cubes=[slab], lines=[border])])


def true_trunks(trees: np.ndarray, height_m: float, sim_s: float) -> SceneUpdate:
    """The forest as it is: rows (x, y, radius) [m; world] of ``trees`` as cylinders."""
    shade = color(TRUNK_RGBA[:3], TRUNK_RGBA[3])
    cylinders = [CylinderPrimitive(pose=at(x, y, height_m / 2), size=vec(2 * r, 2 * r, height_m),
                                   bottom_scale=1.0, top_scale=1.0, color=shade)
                 for x, y, r in np.asarray(trees, float).reshape(-1, 3)]
    return SceneUpdate(entities=[entity("trunks", sim_s, cylinders=cylinders)])


def mapped(centers: np.ndarray, resolution_m: float, sim_s: float) -> SceneUpdate:
    """The shared map's occupied cells (rows x, y of their centres) as short columns."""
    size = vec(resolution_m, resolution_m, MAP_HEIGHT_M)
    shade = color(MAP_RGBA[:3], MAP_RGBA[3])
    cubes = [CubePrimitive(pose=at(x, y, MAP_HEIGHT_M / 2), size=size, color=shade)
             for x, y in np.asarray(centers, float).reshape(-1, 2)]
    return SceneUpdate(entities=[entity("occupied", sim_s, cubes=cubes)])


def cells(geometry: GridGeometry, states: np.ndarray, sim_s: float) -> SceneUpdate:
    """The coverage cells as flat tiles coloured by state (``CellStatus``, one per flat
    cell)."""
    side = geometry.resolution_m * 0.94
    centers = geometry.centers(np.arange(geometry.size))
    tiles = [CubePrimitive(pose=at(x, y, 0.01), size=vec(side, side, 0.01),
                           color=color(CELL_RGBA[CellStatus(s)][:3], CELL_RGBA[CellStatus(s)][3]))
             for (x, y), s in zip(centers, np.asarray(states), strict=True)]
    return SceneUpdate(entities=[entity("cells", sim_s, cubes=tiles)])


def drone_color(view: DroneView) -> Color:
    rgb = MODE_RGB.get(view.mode, ROLE_RGB[view.role])
    return color(rgb, 0.45 if view.mode in QUIET_MODES else 1.0)


def drone(drone_id: str, view: DroneView) -> SceneEntity:
    """One drone at its last state: a body turned as the drone is, an arrow along its nose
    (body +x), its name and mode, and its trail fading out behind it."""
    s = view.state
    assert s is not None
    q = Quaternion(x=s.orientation[0], y=s.orientation[1], z=s.orientation[2],
                   w=s.orientation[3])
    x, y, z = s.position
    shade = drone_color(view)
    body = CubePrimitive(pose=at(x, y, z, q), size=vec(*BODY_M), color=shade)
    nose = ArrowPrimitive(pose=at(x, y, z, q), shaft_length=0.3, shaft_diameter=0.04,
                          head_length=0.12, head_diameter=0.1, color=shade)
    label = TextPrimitive(pose=at(x, y, z + 0.35), billboard=True, font_size=14.0,
                          scale_invariant=True, color=color((1, 1, 1)),
                          text=f"{drone_id} {view.mode}")
    trail = list(view.trail)
    lines = []
    if view.path is not None and view.mode not in QUIET_MODES and len(view.path.points):
        lines.append(path_line(view.path.point_array, view.path.altitude,
                               color(ROLE_RGB[view.role], 0.35), 0.03))
    if len(trail) >= 2:
        n = len(trail)
        lines.append(LinePrimitive(
            type=LinePrimitiveLineType.LineStrip, pose=at(0, 0, 0), thickness=0.05,
            points=[pt(px, py, pz) for _, px, py, pz in trail],
            colors=[color(ROLE_RGB[view.role], 0.05 + 0.85 * k / (n - 1)) for k in range(n)]))
    return entity(drone_id, s.sim_time, cubes=[body], arrows=[nose], texts=[label], lines=lines)


def drones(scene: Scene) -> SceneUpdate:
    """Every drone the world has reported so far."""
    return SceneUpdate(entities=[drone(d, v) for d, v in scene.drones.items()
                                 if v.state is not None])


def transforms(scene: Scene) -> FrameTransforms:
    """``world`` -> drone id, one per drone, at each drone's last state."""
    out = []
    for d, view in scene.drones.items():
        s = view.state
        if s is None:
            continue
        out.append(FrameTransform(
            timestamp=stamp_of(s.sim_time), parent_frame_id=FRAME, child_frame_id=d,
            translation=vec(*s.position),
            rotation=Quaternion(x=s.orientation[0], y=s.orientation[1], z=s.orientation[2],
                                w=s.orientation[3])))
    return FrameTransforms(transforms=out)


def persons(found: dict[int, Person], sim_s: float) -> SceneUpdate:
    """Each person the mission knows of, coloured by what became of them."""
    spheres = [SpherePrimitive(pose=at(*p.position[:2], 0.3), size=vec(0.6, 0.6, 0.6),
                               color=color(PERSON_RGB[p.state]))
               for p in found.values()]
    texts = [TextPrimitive(pose=at(*p.position[:2], 0.9), billboard=True, font_size=14.0,
                           scale_invariant=True, color=color(PERSON_RGB[p.state]),
                           text=f"person {i}: {p.state}") for i, p in found.items()]
    return SceneUpdate(entities=[entity("persons", sim_s, spheres=spheres, texts=texts)])


def path_line(points: np.ndarray, altitude: float, shade: Color, thickness: float
              ) -> LinePrimitive:
    """A planned path (rows x, y [m; world]) as a line at ``altitude`` [m]."""
    return LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=at(0, 0, 0),
                         thickness=thickness, color=shade,
                         points=[pt(x, y, altitude) for x, y in np.asarray(points, float)])


def rescues(flights: Iterable[Rescue], sim_s: float) -> SceneUpdate:
    """Each rescue flight: the dispatch (a dashed line from where the drone was to the
    person), the path its agent planned (the newest plan while it flew it) and the path
    flown."""
    lines = []
    for r in flights:
        lines.append(LinePrimitive(type=LinePrimitiveLineType.LineList, pose=at(0, 0, 0),
                                   thickness=0.04, points=dashes(r.start, r.goal),
                                   color=color(ROLE_RGB["rescue"], 0.6)))
        if r.planned is not None and len(r.planned.points):
            lines.append(path_line(r.planned.point_array, r.planned.altitude,
                                   color((1.0, 0.85, 0.4), 0.9), 0.06))
        if len(r.flown) >= 2:
            lines.append(LinePrimitive(type=LinePrimitiveLineType.LineStrip, pose=at(0, 0, 0),
                                       thickness=0.08,
                                       points=[pt(x, y, z) for _, x, y, z in r.flown],
                                       color=color((1.0, 0.3, 0.0))))
    return SceneUpdate(entities=[entity("rescue", sim_s, lines=lines)])


def dashes(a: Sequence[float], b: Sequence[float], dash_m: float = 0.5) -> list[Point3]:
    """Pairs of points for a dashed line list from ``a`` to ``b`` (x, y, z) [m]."""
    a3, b3 = np.asarray(a, float)[:3], np.asarray(b, float)[:3]
    n = max(1, int(np.linalg.norm(b3 - a3) / dash_m))
    ts = np.linspace(0.0, 1.0, 2 * n + 1)
    pts = [a3 + t * (b3 - a3) for t in ts]
    return [pt(*p) for k in range(0, 2 * n, 2) for p in (pts[k], pts[k + 1])]
