"""After a mission: the shared map and the flight judged against the world's ground truth.

Reads only files of the run directory: ``ground_truth.json`` and ``world_results.json`` (written
by the world), ``map.npz`` and ``coordinator_results.json`` (written by the coordinator); for
what degraded the mission also ``launcher.json``, ``processes.json`` and the recording
(``scripts.analysis.degradation``), and for what made it non-deterministic the same files
(``scripts.analysis.determinism``).

Everything of the report outside its ``timing`` section is a function of the simulated mission
only; what is measured in wall-clock or CPU time, or depends on scheduling, is in ``timing``
(``timing_figures``): the wall time and real-time factor, the CPU time of planning and of map
merges, the messages on wall-clock keys (``determinism.wall_clock_key``) and the wall time of
the launcher's events.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from common.grid import Cell, GridGeometry
from scripts.analysis.degradation import degradation, launcher_times, verdict
from scripts.analysis.determinism import wall_clock_key, with_determinism
from scripts.analysis.optimal import shortest_path

PRECISION_CELLS = 2  # an occupied cell this many cells from a trunk's skin still counts


def map_quality(geometry: GridGeometry, states: np.ndarray, trees: np.ndarray,
                trunks_hit: np.ndarray) -> dict[str, float | int]:
    """Recall: of the trunks some beam hit, the fraction with an occupied cell on them.
    Precision: of the occupied cells, the fraction within ``PRECISION_CELLS`` cells of a trunk.
    Trees are rows (x, y, radius) [m; world]."""
    occupied = np.flatnonzero(np.asarray(states).ravel() == Cell.OCCUPIED)
    centres = geometry.centers(occupied)
    res = geometry.resolution_m
    trunks_hit = np.asarray(trunks_hit, int)
    out: dict[str, float | int] = {"occupied_cells": len(occupied),
                                   "trunks_hit": len(trunks_hit)}
    if len(trees) == 0:
        out.update(recall=float("nan"), precision=1.0 if len(occupied) == 0 else 0.0)
        return out
    index = cKDTree(trees[:, :2])
    if len(occupied):
        d, k = index.query(centres, k=min(4, len(trees)))
        d, k = np.atleast_2d(d.T).T, np.atleast_2d(k.T).T
        gap = (d - trees[k, 2]).min(axis=1)
        out["precision"] = float(np.mean(gap <= PRECISION_CELLS * res))
    else:
        out["precision"] = 1.0
    if len(trunks_hit):
        cells = cKDTree(centres) if len(occupied) else None
        found = 0
        for x, y, r in trees[trunks_hit]:
            near = cells.query_ball_point((x, y), r + res) if cells is not None else []
            found += bool(near)
        out["recall"] = found / len(trunks_hit)
    else:
        out["recall"] = float("nan")
    return out


def ground_coverage(run_dir: Path, cell_m: float, unreachable: list[tuple[int, int]],
                    width: float, height: float) -> tuple[dict[str, float], np.ndarray, float]:
    """``coverage_of`` what the world's detectors saw (its ``coverage.npz``), the points
    (k, 2) [m; world] of the ground there was to see, and the area [m²] each stands for."""
    saved = np.load(run_dir / "coverage.npz")
    free, res = saved["free"].astype(bool), float(saved["resolution"])
    wanted = wanted_ground(free, res, cell_m, unreachable, width, height)
    rows, cols = np.nonzero(wanted)
    points = np.column_stack([(cols + 0.5) * res, (rows + 0.5) * res])
    return coverage_of(saved["seen_by"], wanted, res), points, res * res


def wanted_ground(free: np.ndarray, res: float, cell_m: float,
                  unreachable: list[tuple[int, int]], width: float, height: float) -> np.ndarray:
    """The ground raster points (``res`` [m] apart) there is to see: outside trunks (``free``)
    and in reachable coverage cells (``unreachable`` lists cells (col, row) of ``cell_m``)."""
    ny, nx = free.shape
    xs, ys = (np.arange(nx) + 0.5) * res, (np.arange(ny) + 0.5) * res
    cells = GridGeometry(width, height, cell_m)
    owner = cells.index_of(np.column_stack([np.tile(xs, ny), np.repeat(ys, nx)]))
    reachable = np.ones(cells.size, bool)
    for c, r in unreachable:
        reachable[r * cells.nx + c] = False
    out: np.ndarray = (free & reachable[np.maximum(owner, 0)].reshape(ny, nx)
                       & (owner >= 0).reshape(ny, nx))
    return out


def coverage_of(seen_by: np.ndarray, wanted: np.ndarray, res: float) -> dict[str, float]:
    """The fraction of the ground to see (``wanted``, from ``wanted_ground``) that some detector
    saw, and the overlap. ``seen_by`` (ny, nx) holds per ground raster point (``res`` [m]
    apart) the bit mask of the drones that saw it."""
    seen = (seen_by != 0) & wanted
    counts = np.zeros(seen_by.shape, np.uint8)
    bits = seen_by.copy()
    while bits.any():  # popcount: how many drones saw each point
        counts += (bits & np.uint64(1)).astype(np.uint8)
        bits >>= np.uint64(1)
    area = res * res
    free_m2 = float(wanted.sum()) * area
    return {"area_fraction": float(seen.sum()) / max(int(wanted.sum()), 1),
            "free_area_m2": round(free_m2, 2), "seen_area_m2": round(float(seen.sum()) * area, 2),
            "overlap_area_m2": round(float(((counts > 1) & wanted).sum()) * area, 2)}


def coverage_lower_bound(points: np.ndarray, point_m2: float, launches: np.ndarray,
                         swath_m: float, speed_mps: float) -> float:
    """A coverage time [s] no swarm of len(launches) scouts beats if each sweeps a swath of
    ``swath_m`` at ``speed_mps`` at most from its launch point (x, y) [m]: for every distance
    r, the flight out to r - swath_m / 2 plus the ground at least r from every launch point
    (``points`` (k, 2) [m], ``point_m2`` each) over the swarm's sweep rate. At r = 0 that is
    A_free / (N W v); larger r count the transit to the far ground."""
    if not len(points):
        return 0.0
    rate = len(launches) * swath_m * speed_mps  # [m² / s]
    r = np.full(len(points), np.inf)
    for x, y in launches:
        r = np.minimum(r, np.hypot(points[:, 0] - x, points[:, 1] - y))
    r.sort()
    beyond = (len(r) - np.arange(len(r))) * point_m2  # ground at least r[i] away [m²]
    return float((np.maximum(r - swath_m / 2, 0.0) / speed_mps + beyond / rate).max())


def planning_figures(run_dir: Path) -> tuple[dict, dict]:
    """Planning over every agent of the run: calls, legs, replans, waypoints given up; and
    apart, for ``timing``, the median and 95th percentile of the calls' CPU times [ms]."""
    ms: list[float] = []
    legs = replans = skipped = 0
    for path in sorted(run_dir.glob("agent_*.json")):
        agent = json.loads(path.read_text())
        ms += agent["planning_ms"]
        legs += agent["legs"]
        replans += agent["replans"]
        skipped += agent["skipped"]
    cpu = {"median_ms": round(float(np.median(ms)), 3) if ms else None,
           "p95_ms": round(float(np.percentile(ms, 95)), 3) if ms else None}
    return {"calls": len(ms), "legs": legs, "replans": replans, "unreachable": skipped}, cpu


MATCH_M = 1.5  # a person found this near a true one is that one
ARRIVE_SLACK_M = 0.05  # a trajectory sampled at 4 Hz may first show the arrival this far out


def _flown(track: np.ndarray, t0: float, t1: float) -> float:
    """Horizontal length [m] of a trajectory (rows t, x, y, z) between two sim times."""
    seg = track[(track[:, 0] >= t0) & (track[:, 0] <= t1)]
    return float(np.hypot(*np.diff(seg[:, 1:3], axis=0).T).sum()) if len(seg) > 1 else 0.0


def _at(track: np.ndarray, t: float) -> np.ndarray:
    """Horizontal position (x, y) of a trajectory at sim time ``t`` (the nearest sample)."""
    return track[int(np.argmin(np.abs(track[:, 0] - t))), 1:3]


def _arrival(track: np.ndarray, t0: float, target: tuple[float, float], radius: float) -> float:
    """The first sim time from ``t0`` on at which a trajectory comes within ``radius`` [m] of
    ``target`` horizontally (the end of the trajectory if never)."""
    later = track[track[:, 0] >= t0]
    near = np.hypot(later[:, 1] - target[0], later[:, 2] - target[1]) <= radius
    return float(later[int(np.argmax(near)), 0]) if near.any() else float(track[-1, 0])


def rescue_figures(truth: dict, found: list[dict], packages: list[dict],
                   rescues: list[dict], tracks: dict[str, np.ndarray],
                   inflation: float, arrive_m: float = 0.5) -> list[dict]:
    """One entry per true person: found when and by whom, how well placed, when served, where
    the package landed, the rescue path flown (from dispatch until the rescue drone is within
    ``arrive_m`` of where it was sent, plus the straight remainder to the person; not the hover
    and descent over them) and planned
    against the exact optimum from where the rescue drone started (``scripts.analysis.optimal``, on
    the true trunks inflated alike)."""
    trees = np.asarray(truth["trees"], float).reshape(-1, 3)
    bounds = (0.0, 0.0, float(truth["width_m"]), float(truth["height_m"]))
    out = []
    for i, (x, y) in enumerate(truth["persons"]):
        entry: dict = {"id": i + 1, "true_position": [x, y], "status": "not found"}
        near = [(math.dist(f["position"][:2], (x, y)), f) for f in found]
        near = [(d, f) for d, f in near if d <= MATCH_M]
        out.append(entry)
        if not near:
            continue
        err, f = min(near, key=lambda item: item[0])
        entry.update(found_at_s=f["found_at_s"], found_by=f["found_by"],
                     position_error_m=round(err, 3), dispatched_at_s=f["dispatched_at_s"],
                     delivered_at_s=f["delivered_at_s"], rescuer=f["rescuer"],
                     status=f["status"], reason=f["reason"])
        if f["status"] == "found":
            entry["status"] = "not served"
        track = tracks.get(f["rescuer"])
        if f["delivered_at_s"] is None or track is None:
            continue
        drops = [k for k in packages if k["drone"] == f["rescuer"]
                 and k["dropped_at_s"] >= f["delivered_at_s"] - 0.5]
        if drops:
            k = min(drops, key=lambda k: k["dropped_at_s"])
            entry["package_landed"] = k["landed_at_s"] is not None
            entry["package_distance_m"] = round(math.dist(k["position"][:2], (x, y)), 3)
        start = _at(track, f["dispatched_at_s"])
        goal = (float(f["position"][0]), float(f["position"][1]))
        arrived = min(_arrival(track, f["dispatched_at_s"], goal, arrive_m + ARRIVE_SLACK_M),
                      f["delivered_at_s"])
        rest = math.dist(_at(track, arrived), (x, y))  # the straight remainder to the person
        flown = _flown(track, f["dispatched_at_s"], arrived) + rest
        best = shortest_path(trees, (float(start[0]), float(start[1])), (x, y), inflation,
                             bounds)
        plans = [r for r in rescues if math.dist(r["target"], f["position"][:2]) < 0.2]
        entry.update(rescue_path_m=round(flown, 3),
                     rescue_planned_m=plans[0]["planned_m"] if plans else None,
                     optimal_path_m=round(best.length_m, 3) if best else None,
                     flown_over_optimal=(round(flown / best.length_m, 4)
                                         if best and best.length_m else None))
    return out


def evaluate_run(run_dir: Path, wall_s: float | None = None) -> dict:
    """The mission report, from the files in ``run_dir``: the coordinator's record joined with
    an evaluation against the world's ground truth (schema: README, "The mission report")."""
    truth = json.loads((run_dir / "ground_truth.json").read_text())
    world = json.loads((run_dir / "world_results.json").read_text())
    coord = json.loads((run_dir / "coordinator_results.json").read_text())
    saved = np.load(run_dir / "map.npz")
    ny, nx = (int(v) for v in saved["shape"])
    res = float(saved["resolution"])
    geometry = GridGeometry(nx * res, ny * res, res)
    trees = np.asarray(truth["trees"], float).reshape(-1, 3)
    mission = coord.get("mission", {})
    sim_s = float(world["sim_time_s"])
    report: dict = {}
    if mission:
        report.update(outcome=mission["outcome"], reason=mission["reason"])
    report.update(sim_time_s=round(sim_s, 3))
    drones = {}
    for d, v in world["drones"].items():
        drones[d] = {"id": d, "role": "rescue" if d in mission.get("rescuers", {}) else "scout",
                     "distance_m": v.get("distance_m"),
                     "cells_scanned": mission.get("drones", {}).get(d, {}).get("cells_scanned"),
                     "collisions": len(v["collisions"]), "min_clearance_m": v["min_clearance_m"]}
    if mission:
        unreachable = [tuple(json.loads(k)) for k in mission["unreachable"]]
        cover, ground, point_m2 = ground_coverage(run_dir, mission["cell_m"], unreachable,
                                                  geometry.width_m, geometry.height_m)
        tracks = np.load(run_dir / "trajectories.npz")
        launches = np.array([tracks[d][0, 1:3] for d in mission["drones"] if d in tracks.files])
        lower = coverage_lower_bound(ground, point_m2, launches, mission["cell_m"],
                                     mission["speed_mps"])
        report.update(
            allocator=mission["allocator"],
            coverage={**cover, "cells_total": mission["cells_total"],
                      "cells_scanned": mission["cells_scanned"],
                      "cells_unreachable": mission["cells_unreachable"],
                      "unreachable": mission["unreachable"]},
            coverage_time_s=mission["coverage_time_s"], lower_bound_s=round(lower, 2),
            coverage_over_lower_bound=(round(mission["coverage_time_s"] / lower, 3)
                                       if mission["coverage_time_s"] else None))
    if mission:
        rescues = [r for path in sorted(run_dir.glob("agent_*.json"))
                   for r in json.loads(path.read_text()).get("rescues", [])]
        report["persons"] = rescue_figures(
            truth, mission.get("persons", []), world.get("packages", []), rescues,
            {d: tracks[d] for d in tracks.files}, mission.get("inflation_m", 0.25),
            mission.get("rescue_arrive_m", 0.5))
        report["rescue_order"] = mission.get("rescue_order", [])
    planning, planning_cpu = planning_figures(run_dir)
    bus, bus_timing = bus_figures(run_dir, world, coord)
    report.update(
        collisions=sum(len(d["collisions"]) for d in world["drones"].values()),
        **safety_figures(world), drones=list(drones.values()),
        map=map_quality(geometry, saved["states"], trees, np.asarray(world["trunks_hit"], int)),
        planning=planning, bus=bus, layout=layout_of(run_dir))
    out = with_determinism(with_degradation(report, run_dir, coord, world), run_dir)
    out["timing"] = timing_figures(run_dir, sim_s, wall_s, planning_cpu, coord, bus_timing)
    return out


def layout_of(run_dir: Path) -> dict[str, str]:
    """How the processes met (``processes.json``): ``layout`` (``peer``, ``router`` or
    ``secure``, a router whose Zenoh file enables access control) and ``security``."""
    path = run_dir / "processes.json"
    rows = json.loads(path.read_text()) if path.exists() else []
    router = next((r for r in rows if r.get("role") == "router"), None)
    if router is None:
        return {"layout": "peer", "security": "none: every process on loopback trusts the bus"}
    argv = router.get("argv", [])
    if "--zenoh-config" in argv:
        conf = Path(argv[argv.index("--zenoh-config") + 1])
        acl = json.loads(conf.read_text()).get("access_control", {}) if conf.exists() else {}
        if acl.get("enabled"):
            return {"layout": "secure",
                    "security": "mutual TLS with a certificate per process (its common name "
                                "its identity), access control at the router: default "
                                f"{acl.get('default_permission')}, {len(acl.get('rules', []))} "
                                "rules"}
    return {"layout": "router", "security": "none: plain TCP, no access control"}


def safety_figures(world: dict) -> dict:
    """The report's ``contacts`` (the collisions by what was hit: ``drone`` counts each
    drone-drone contact once, from both sides), ``separation`` (``common.separation``'s record,
    None for a world without one) and ``min_trunk_clearance_m`` over every drone (from its
    centre to a trunk's skin; None if no drone flew among the trunks)."""
    kinds: Counter[str] = Counter()
    pairs = set()  # a contact between two drones, seen by both at one sim time
    for drone, record in world["drones"].items():
        for c in record["collisions"]:
            kind, *other = c["with"].split()
            if kind == "drone":
                pairs.add((*sorted((drone, *other)), c["sim_time_s"]))
            else:
                kinds[kind] += 1
    kinds["drone"] = len(pairs)
    clearances = [d["min_clearance_m"] for d in world["drones"].values()
                  if d.get("min_clearance_m") is not None]
    return {"contacts": {k: kinds[k] for k in ("tree", "drone", "person", "ground")},
            "separation": world.get("separation"),
            "min_trunk_clearance_m": min(clearances) if clearances else None}


def timing_figures(run_dir: Path, sim_s: float, wall_s: float | None, planning_cpu: dict,
                   coord: dict, bus: dict) -> dict:
    """The report's ``timing``: what differs between two runs of one mission as the machine
    and its load make it. ``wall_time_s`` (the launcher's, start-up included; absent when not
    known) and ``real_time_factor`` (sim over wall), ``planning`` (``planning_figures``' CPU
    times), ``merge_ms_median`` (the coordinator's CPU time of one obstacle report merged),
    ``bus`` (``bus_figures``' messages on wall-clock keys) and ``launcher`` (the wall time of
    each launcher event, ``degradation.launcher_times``)."""
    out: dict = {}
    if wall_s is not None:
        out.update(wall_time_s=round(wall_s, 2), real_time_factor=round(sim_s / wall_s, 2))
    merge = coord.get("merge_ms_median")  # NaN: no report merged
    merge_ms = round(float(merge), 3) if isinstance(merge, int | float) \
        and math.isfinite(merge) else None
    out.update(planning=planning_cpu, merge_ms_median=merge_ms, bus=bus,
               launcher=launcher_times(run_dir))
    return out


def with_degradation(report: dict, run_dir: Path, coord: dict | None, world: dict | None
                     ) -> dict:
    """``report`` with what degraded the run: ``verdict`` and ``degraded`` after the outcome
    and its reason (``degraded`` alone at the end without an outcome: a goto flight), the
    ``degradation`` section at the end and ``bus.missing`` (``scripts.analysis.degradation``;
    the recording is read for the world's events when the run has one)."""
    from scripts.analysis.mission_log import recorded_log  # it imports this module

    bus = report.get("bus")
    section, reasons = degradation(run_dir, coord, world, recorded_log(run_dir), bus)
    if "outcome" not in report:
        return {**report, "degraded": reasons, "degradation": section}
    out: dict = {}
    for key, value in report.items():
        out[key] = value
        if key == "reason":
            out.update(verdict=verdict(report["outcome"], reasons, section, bus),
                       degraded=reasons)
    out.setdefault("verdict", verdict(report["outcome"], reasons, section, bus))
    out.setdefault("degraded", reasons)
    out["degradation"] = section
    return out


def _split(per_key: dict) -> tuple[dict, dict]:
    """Counts per key: those of the mission's keys, and those of wall-clock keys."""
    mission = {k: n for k, n in per_key.items() if not wall_clock_key(k)}
    return mission, {k: n for k, n in per_key.items() if wall_clock_key(k)}


def bus_figures(run_dir: Path, world: dict, coord: dict) -> tuple[dict, dict]:
    """Per process the messages it dropped (per subscription) and sent (per key), and what
    the recorder wrote (per key; absent without a recording): the mission's keys for the
    report's ``bus``, and apart, for ``timing.bus``, the wall-clock keys
    (``determinism.wall_clock_key``: heartbeats, the map snapshot queryable)."""
    results = {"coordinator": coord, "world": world,
               **{p.stem: json.loads(p.read_text()) for p in sorted(run_dir.glob("agent_*.json"))}}
    out: dict = {"dropped": {}, "sent": {}}
    timing: dict = {"dropped": {}, "sent": {}}
    for name, v in results.items():
        for field in ("dropped", "sent"):
            out[field][name], timing[field][name] = _split(v.get(f"bus_{field}", {}))
    recorder = run_dir / "recorder_results.json"
    if recorder.exists():
        rec = json.loads(recorder.read_text())
        per_key, wall_keys = _split(rec["per_key"])
        beyond = sum(wall_keys.values())
        out["recorded"] = {"file": "recording.mcap", "messages": rec["messages"] - beyond,
                           "per_key": per_key}
        timing["recorded"] = {"messages": beyond, "per_key": wall_keys}
    return out, timing
