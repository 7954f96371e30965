"""``mission.mp4``: the mission seen from above, from its recording.

Frame k shows the mission at sim time k * ``speedup`` / ``fps`` [s] (and a last frame at the
end): the true trunks in grey, the shared map's occupied cells in brown as it grows, the
coverage cells tinted by state, each drone with its trail, the persons and the rescue
flights, sim time and progress in the title. The recording is read once, in order, into the
3D view's ``Scene``. What never changes is drawn once and what moves over it each frame
(blitting); the frames go to the ffmpeg that ships in ``imageio-ffmpeg``'s wheel (H.264).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from common.grid import Cell
from coordinator.recorder import RECORDING
from coordinator.recording import read_recording
from scripts.analysis.mission_log import mission_config
from scripts.view3d.draw import CELL_RGBA, PERSON_RGB, ROLE_RGB
from scripts.view3d.export import true_trees
from scripts.view3d.scene import Scene
from scripts.view3d.sources import recorded

ANIMATION = "mission.mp4"
SIZE_PX = 720  # frames are SIZE_PX x SIZE_PX
DPI = 100


@dataclass(frozen=True)
class Animation:
    path: Path
    frames: int
    size_px: tuple[int, int]  # width, height
    speedup: float  # sim s per wall s of video
    sim_s: float  # the sim time of the last frame


def moments(scene: Scene, messages: Iterator[object], step_s: float) -> Iterator[float]:
    """Feed ``messages`` (in sim-time order) into ``scene``; yield each frame's sim time [s]
    (0, ``step_s``, 2 ``step_s``, ..., then the last message's) once the scene holds every
    message up to it."""
    k = 0
    for msg in messages:
        while getattr(msg, "sim_time", 0.0) > k * step_s:
            yield k * step_s
            k += 1
        scene.on_message(msg)
    yield k * step_s


def write_animation(run_dir: Path, speedup: float = 6.0, fps: int = 10,
                    progress: Callable[[float], None] | None = None) -> Animation:
    """Write ``run_dir/mission.mp4`` from the run's recording; ``progress(sim_s)`` after
    each frame."""
    run_dir = Path(run_dir)
    recording = read_recording(run_dir / RECORDING)
    cfg = mission_config(recording)
    scene = Scene(cfg)
    w, h = cfg.forest.width_m, cfg.forest.height_m
    fig = Figure(figsize=(SIZE_PX / DPI, SIZE_PX / DPI), dpi=DPI)
    canvas = FigureCanvasAgg(fig)  # drawn off screen, whatever the display
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.06, top=0.93)
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    ax.set_facecolor((0.11, 0.11, 0.13))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    trees = true_trees(run_dir)
    if trees is not None:
        ax.add_collection(PatchCollection([Circle((x, y), r) for x, y, r in trees],
                                          facecolor=(0.6, 0.6, 0.6, 0.35), edgecolor="none"))
    # the cells' tints and the map's occupied cells as one RGBA raster at the map's resolution
    cell_rgba = np.array([[round(255 * v) for v in CELL_RGBA[k]] for k in sorted(CELL_RGBA)],
                         np.uint8)
    m, g = scene.map_geometry, scene.cell_geometry
    centers = m.centers(np.arange(m.size))
    cell_of = g.index_of(centers).reshape(m.shape)  # map cell -> its coverage cell
    raster = ax.imshow(np.zeros((*m.shape, 4), np.uint8), origin="lower",
                       interpolation="nearest",
                       extent=(0, m.nx * m.resolution_m, 0, m.ny * m.resolution_m), zorder=1)
    brown = np.array([140, 89, 38, 255], np.uint8)
    pending = np.zeros(g.size, np.uint8)  # before the first status: every cell pending
    trails = {d: ax.plot([], [], lw=1.2, color=ROLE_RGB[v.role], alpha=0.8, zorder=3)[0]
              for d, v in scene.drones.items()}
    bodies = {d: ax.plot([], [], "o", ms=7, mec="white", mew=1.0, color=ROLE_RGB[v.role],
                         zorder=5)[0] for d, v in scene.drones.items()}
    labels = {d: ax.text(0, 0, d, color="white", fontsize=8, zorder=6, visible=False)
              for d in scene.drones}
    flown = ax.plot([], [], lw=2.5, color=(1.0, 0.3, 0.0), zorder=4)[0]
    persons = ax.scatter([], [], s=120, marker="*", zorder=6, edgecolors="black")
    title = ax.set_title("")
    moving = [raster, *trails.values(), flown, *bodies.values(), persons,
              *labels.values(), title]
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()  # what never changes (axes, trunks), drawn once
    background = canvas.copy_from_bbox(fig.bbox)
    width, height = canvas.get_width_height()
    out = run_dir / ANIMATION
    writer = imageio_ffmpeg.write_frames(str(out), (width, height), fps=fps, codec="libx264",
                                         pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                                         macro_block_size=8, ffmpeg_log_level="error")
    writer.send(None)  # start ffmpeg
    frames, last = 0, 0.0
    try:
        for t in moments(scene, recorded(recording, cfg), speedup / fps):
            status = scene.status
            states = status.cell_array if status is not None else pending
            occupied = (scene.map.grid == Cell.OCCUPIED)[..., None]
            raster.set_data(np.where(occupied, brown, cell_rgba[states[cell_of]]))
            for d, view in scene.drones.items():
                if view.state is None:
                    continue
                x, y, _ = view.state.position
                tr = np.array([(px, py) for _, px, py, _ in view.trail]).reshape(-1, 2)
                trails[d].set_data(tr[:, 0], tr[:, 1])
                bodies[d].set_data([x], [y])
                labels[d].set_position((x + 0.4, y + 0.4))
                labels[d].set_visible(True)
            path = [(x, y) for r in scene.rescues for _, x, y, _ in r.flown]
            if path:
                flown.set_data(*np.array(path).T)
            if scene.persons:
                persons.set_offsets([p.position[:2] for p in scene.persons.values()])
                persons.set_facecolor([PERSON_RGB[p.state] for p in scene.persons.values()])
            done = f"{status.cells_scanned}/{status.cells_total} cells, {status.phase}" \
                if status is not None else "waiting"
            title.set_text(f"sim t = {t:6.1f} s   {done}   ({speedup:g}x)")
            canvas.restore_region(background)  # then only what moves, over it (blitting)
            for artist in moving:
                fig.draw_artist(artist)
            rgb = np.asarray(canvas.buffer_rgba())[..., :3]
            writer.send(np.ascontiguousarray(rgb).tobytes())
            frames, last = frames + 1, t
            if progress is not None:
                progress(t)
    finally:
        writer.close()
    return Animation(out, frames, (SIZE_PX, SIZE_PX), speedup, last)
