"""Drawing the dashboard with rich: pure functions of a ``DashboardState`` and the wall time.

``render`` gives the whole screen (header, coverage bar, drone table, map, event log) sized to
``width`` x ``height`` characters; ``status_line`` one plain line for logs. The map is drawn
north up: x [m; world] runs left to right, y bottom to top, one character covering a block of
map cells (about twice as tall as wide, like a terminal's character cell).
"""

from __future__ import annotations

import math

import numpy as np
from rich import box
from rich.console import Console, ConsoleOptions, Group, RenderableType, RenderResult
from rich.measure import Measurement
from rich.panel import Panel
from rich.progress_bar import ProgressBar
from rich.segment import Segment
from rich.style import Style
from rich.table import Table
from rich.text import Text

from common.grid import Cell
from common.messages import COORDINATOR, WORLD
from coordinator.dashboard.drones import DroneRow, Link, Role
from coordinator.dashboard.events import event_log
from coordinator.dashboard.glyphs import (
    COVERAGE_BG,
    GLYPHS,
    MAP_STYLES,
    PERSON_GLYPHS,
    RESCUE_COLOUR,
    RESCUE_TRAIL,
    SCOUT_TRAIL,
    drone_colour,
    legend_items,
    legend_lines,
)
from coordinator.dashboard.state import DashboardState

HEADER_LINES = 3
BAR_LINES = 1
MIN_BOTTOM_LINES = 6  # below this the map and event log are left out
MIN_EVENTS_WIDTH = 56  # the event log keeps at least this; the map gets the rest
CHAR_ASPECT = 2.0  # a terminal character is about twice as tall as wide

PHASE_STYLES = {"waiting": "dim", "scanning": "bold cyan", "returning": "bold yellow",
                "complete": "bold green", "incomplete": "bold red", "aborted": "bold red"}
LINK_STYLES = {Link.UNSEEN: "dim", Link.ALIVE: "green", Link.STALE: "yellow",
               Link.SILENT: "dark_orange", Link.LOST: "bold red", Link.LEFT: "dim"}



def fmt_duration(seconds: float) -> str:
    """``42 s``, ``3 min 07 s``, ``1 h 02 min``."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def eta_text(state: DashboardState, now_wall_s: float) -> str:
    """``ETA 1 min 02 s sim (~31 s wall)``; ``done`` when covered; ``ETA -`` if unknown."""
    eta = state.eta_sim_s()
    if eta is None:
        return "ETA -"
    if eta == 0:
        return "done"
    rtf = state.rtf(now_wall_s)
    wall = f" (~{fmt_duration(eta / rtf)} wall)" if rtf else ""
    return f"ETA {fmt_duration(eta)} sim{wall}"


def _num(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def flying_text(state: DashboardState) -> str:
    """``2/4``: drones flying of all (landed ones and those on the world's failsafe left
    out), with ``(1 failsafe)`` when the world flies any on its failsafe."""
    text = f"{state.airborne()}/{len(state.drones)}"
    failsafe = state.in_failsafe()
    return text + (f" ({failsafe} failsafe)" if failsafe else "")


def separation_text(state: DashboardState) -> str:
    """``sep 1.42 (d1-d2 at 26.8 s)``: the separation rule's lowest value heard (``-``: never
    two drones airborne in one frame); below 1 the rule was broken."""
    w = state.separation
    if w.pair is None or w.sim_time is None:
        return "sep -"
    return f"sep {w.minimum:.2f} ({w.pair[0]}-{w.pair[1]} at {w.sim_time:.1f} s)"


def status_line(state: DashboardState, now_wall_s: float) -> str:
    """One plain line: phase, sim time, coverage, drones flying, persons, real-time factor,
    invalid messages the coordinator and the agents dropped."""
    cov = state.coverage()
    rtf = state.rtf(now_wall_s)
    found, served = state.persons_found_served()
    return (f"{state.phase or 'no status'} | sim {state.sim_time:.1f} s"
            f" | coverage {'-' if cov is None else f'{100 * cov:.1f} %'}"
            f" | {eta_text(state, now_wall_s)}"
            f" | flying {flying_text(state)} | {separation_text(state)}"
            f" | persons {found} found {served} served | rtf {_num(rtf, 2)}"
            f" | dropped {sum(state.dropped_by().values())}")


def render(state: DashboardState, now_wall_s: float, width: int, height: int
           ) -> RenderableType:
    """The whole dashboard, ``width`` x at most ``height`` characters."""
    rows = state.rows(now_wall_s)
    table_lines = len(rows) + 4
    parts: list[RenderableType] = [header(state, now_wall_s),
                                   coverage_bar(state, now_wall_s, width),
                                   drone_table(rows, table_lines, width)]
    bottom = height - HEADER_LINES - BAR_LINES - table_lines
    if bottom >= MIN_BOTTOM_LINES:
        parts.append(map_and_events(state, rows, width, bottom))
    return Group(*parts)


def header(state: DashboardState, now_wall_s: float) -> Panel:
    found, served = state.persons_found_served()
    phase = state.phase or "no mission status yet"
    text = Text.assemble(
        (state.cfg.name, "bold"), "  ", (phase, PHASE_STYLES.get(phase, "dim")),
        f"  sim {state.sim_time:.1f} s  wall {state.wall_elapsed(now_wall_s):.1f} s",
        f"  RTF {_num(state.rtf(now_wall_s), 2)}x",
        f"  persons {found} found / {served} served",
        f"  flying {flying_text(state)}", no_wrap=True, overflow="ellipsis")
    low = state.separation.minimum < 1.0
    text.append(f"  {separation_text(state)}", "bold red" if low else "")
    for role, label in ((WORLD, "world"), (COORDINATOR, "coord")):
        up = state.processes.get(role)
        text.append(f"  {label} ")
        text.append("●" if up else "○", "green" if up else ("red" if up is False else "dim"))
    detail = state.status.detail if state.status is not None and state.is_final else ""
    return Panel(text, title="sar-swarm", title_align="left",
                 subtitle=Text(detail) if detail else None,
                 height=HEADER_LINES, box=box.ROUNDED)


def coverage_bar(state: DashboardState, now_wall_s: float, width: int) -> Table:
    grid = Table.grid(padding=(0, 1))
    s, cov = state.status, state.coverage()
    if s is None or cov is None:
        grid.add_row(Text("coverage -  (no mission status yet)", style="dim"))
        return grid
    reachable = s.cells_total - s.cells_unreachable
    label = "coverage"
    info = (f"{100 * cov:5.1f} %  {s.cells_scanned}/{reachable} cells"
            f"  {s.cells_unreachable} unreachable  {eta_text(state, now_wall_s)}")
    if len(label) + len(info) + 12 > width:
        info = f"{100 * cov:5.1f} %  {s.cells_scanned}/{reachable}  {eta_text(state, now_wall_s)}"
    bar_width = max(10, width - len(label) - len(info) - 2)
    grid.add_row(Text(label, style="bold"),
                 ProgressBar(total=max(1, reachable), completed=s.cells_scanned,
                             width=bar_width, complete_style="green",
                             finished_style="bold green"),
                 Text(info, no_wrap=True, overflow="ellipsis"))
    return grid


DRONE_COLUMNS = (("drone", "<"), ("role", "<"), ("mode", "<"), ("x", ">"), ("y", ">"),
                 ("alt", ">"), ("speed", ">"), ("cell", "<"), ("cells", ">"), ("replans", ">"),
                 ("link", "<"))


def drone_table(rows: list[DroneRow], lines: int, width: int = 120) -> Panel:
    """One row per drone: x, y, alt [m; world], horizontal speed [m/s], the coverage cell
    (column, row) under it, the cells it scanned, its replans and link. Laid out by hand, not
    as a rich ``Table``: a tenth of the time, and the columns are known."""
    body: list[list[tuple[str, str]]] = []
    for r in rows:
        mode = ("failsafe", "bold red") if r.failsafe else \
            (f"{r.mode} for {r.waits}", "yellow") if r.waits else (r.mode, "")
        body.append([(f"{r.drone_id} {r.marker}", f"bold {drone_colour(r)}"),
                     ("scout>rescue" if r.rescuing else r.role.value, ""), mode,
                     (_num(r.x), ""), (_num(r.y), ""), (_num(r.altitude, 2), ""),
                     (_num(r.speed, 2), ""),
                     ("-" if r.cell is None else f"({r.cell[0]}, {r.cell[1]})", ""),
                     ("-" if r.cells_done is None else str(r.cells_done), ""),
                     ("-" if r.replans is None else str(r.replans), ""),
                     (r.link.value, LINK_STYLES[r.link])])
    widths = [max([len(name)] + [len(row[i][0]) for row in body])
              for i, (name, _) in enumerate(DRONE_COLUMNS)]
    gap = 3 if sum(widths) + 3 * (len(widths) - 1) <= width - 4 else 1
    text = Text(no_wrap=True, overflow="ellipsis")
    for i, (name, align) in enumerate(DRONE_COLUMNS):
        text.append(f"{name:{align}{widths[i]}}" + (" " * gap if i < len(widths) - 1 else ""),
                    "bold")
    text.append("\n" + "─" * (sum(widths) + gap * (len(widths) - 1)), "dim")
    for row in body:
        text.append("\n")
        for i, ((value, style), (_, align)) in enumerate(zip(row, DRONE_COLUMNS)):
            text.append(f"{value:{align}{widths[i]}}", style)
            if i < len(widths) - 1:
                text.append(" " * gap)
    return Panel(text, title="drones", title_align="left", height=lines, box=box.ROUNDED,
                 subtitle=Text("x, y, alt [m]  speed [m/s]"), subtitle_align="right")


def map_size(state: DashboardState, max_cols: int, max_rows: int) -> tuple[int, int]:
    """Characters (columns, rows) of the largest map of the area's aspect that fits."""
    g = state.map_geometry
    per_row = CHAR_ASPECT * g.width_m / g.height_m  # columns per row for square metres
    rows = max(1, min(max_rows, math.floor(max_cols / per_row)))
    cols = max(1, min(max_cols, round(rows * per_row)))
    return cols, rows


def _edges(cells: int, chars: int) -> np.ndarray:
    """First map cell of each character along one axis (and the end)."""
    return (np.arange(chars + 1) * cells) // chars


def downsample(grid: np.ndarray, cols: int, rows: int) -> np.ndarray:
    """``grid`` (rows along y) as ``rows`` x ``cols`` characters, north row first: each
    character holds the highest ``Cell`` value in its block (occupied over free over unknown)."""
    ny, nx = grid.shape
    out = np.maximum.reduceat(grid, _edges(ny, rows)[:-1], axis=0)
    out = np.maximum.reduceat(out, _edges(nx, cols)[:-1], axis=1)
    return out[::-1]


class MapCanvas:
    """Characters and styles of a ``cols`` x ``rows`` map of the state's area."""

    def __init__(self, state: DashboardState, cols: int, rows: int) -> None:
        self.state, self.cols, self.rows = state, cols, rows
        g = state.map_geometry
        self._ex, self._ey = _edges(g.nx, cols), _edges(g.ny, rows)
        codes = downsample(state.map_grid, cols, rows)
        self.chars = np.array([GLYPHS[Cell(c)] for c in range(3)])[codes]
        self._styles: list[str] = []
        self._style_ix: dict[str, int] = {}
        cover = self._coverage_under_chars()
        base = np.array([[self._style(f"{MAP_STYLES[Cell(m)]} {COVERAGE_BG[c]}".strip())
                          for c in range(3)] for m in range(3)])
        self.style = base[codes, cover]

    def _style(self, style: str) -> int:
        if style not in self._style_ix:
            self._style_ix[style] = len(self._styles)
            self._styles.append(style)
        return self._style_ix[style]

    def _coverage_under_chars(self) -> np.ndarray:
        """Coverage state (0 pending, 1 scanned, 2 unreachable) under each character's centre."""
        cells = self.state.cell_states()
        if cells is None:
            return np.zeros((self.rows, self.cols), np.intp)
        g, cg = self.state.map_geometry, self.state.cell_geometry
        cx = (self._ex[:-1] + self._ex[1:]) / 2 * g.resolution_m
        cy = (self._ey[:-1] + self._ey[1:]) / 2 * g.resolution_m
        col = np.clip((cx // cg.resolution_m).astype(np.intp), 0, cg.nx - 1)
        row = np.clip((cy // cg.resolution_m).astype(np.intp), 0, cg.ny - 1)
        return cells[row[::-1]][:, col].astype(np.intp)

    def chars_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(columns, rows from the top) of the characters over the points ``xy`` (rows x, y
        [m; world]); points outside the area are left out."""
        g = self.state.map_geometry
        xy = np.asarray(xy, float).reshape(-1, 2)
        i = np.floor(xy[:, 0] / g.resolution_m).astype(np.intp)
        j = np.floor(xy[:, 1] / g.resolution_m).astype(np.intp)
        inside = (i >= 0) & (i < g.nx) & (j >= 0) & (j < g.ny)
        col = np.minimum(np.searchsorted(self._ex, i[inside], "right") - 1, self.cols - 1)
        row = np.minimum(np.searchsorted(self._ey, j[inside], "right") - 1, self.rows - 1)
        return col, self.rows - 1 - row

    def char_of(self, x: float, y: float) -> tuple[int, int] | None:
        """(column, row from the top) of the character over (x, y) [m; world]; None outside."""
        col, row = self.chars_of(np.array([x, y]))
        return (int(col[0]), int(row[0])) if len(col) else None

    def put(self, xy: np.ndarray, glyph: str, style: str) -> None:
        """Draw ``glyph`` over every point of ``xy`` (rows x, y [m; world])."""
        col, row = self.chars_of(xy)
        self.chars[row, col] = glyph
        self.style[row, col] = self._style(style)

    def lines(self) -> list[str]:
        """The map's characters, north row first."""
        return ["".join(row) for row in self.chars.tolist()]

    def runs(self) -> list[list[tuple[str, str]]]:
        """Each row as runs of (characters, style)."""
        out = []
        for r in range(self.rows):
            styles = self.style[r]
            cuts = [0, *(np.flatnonzero(styles[1:] != styles[:-1]) + 1).tolist(), self.cols]
            out.append([("".join(self.chars[r, a:b].tolist()), self._styles[styles[a]])
                        for a, b in zip(cuts[:-1], cuts[1:])])
        return out

    def renderable(self) -> MapPicture:
        return MapPicture(self.runs(), self.cols)


class MapPicture:
    """A map drawn as raw segments: no wrapping or span splitting, which a ``Text`` with a
    style change every few characters spends most of a frame on."""

    def __init__(self, runs: list[list[tuple[str, str]]], cols: int) -> None:
        self.runs, self.cols = runs, cols

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        styles: dict[str, Style] = {}
        for row in self.runs:
            for chars, name in row:
                style = styles.get(name)
                if style is None:
                    style = styles[name] = console.get_style(name) if name else Style.null()
                yield Segment(chars, style)
            yield Segment.line()  # every row ends: what follows (the legend) starts below

    def __rich_measure__(self, console: Console, options: ConsoleOptions) -> Measurement:
        return Measurement(self.cols, self.cols)


def map_canvas(state: DashboardState, rows_: list[DroneRow], cols: int, rows: int
               ) -> MapCanvas:
    """The map with the trails, persons and drones drawn over it (drones on top)."""
    canvas = MapCanvas(state, cols, rows)
    colours = {r.drone_id: drone_colour(r) for r in rows_}
    for r in rows_:
        track = state.drones[r.drone_id]
        rescue = r.role is Role.RESCUE or r.rescuing
        glyph, style = ((RESCUE_TRAIL, f"bold {RESCUE_COLOUR}") if rescue
                        else (SCOUT_TRAIL, colours[r.drone_id]))
        if track.trail:
            canvas.put(np.array(track.trail), glyph, style)
    for person in state.persons.values():
        glyph, style = PERSON_GLYPHS[person.status]
        canvas.put(np.array(person.xy), glyph, style)
    for r in rows_:
        if r.x is not None and r.y is not None:
            canvas.put(np.array([r.x, r.y]), r.marker, f"bold black on {colours[r.drone_id]}")
    return canvas


MIN_MAP_ROWS = 4  # fewer map rows than this and the legend is left out


def map_layout(state: DashboardState, rows: list[DroneRow], max_cols: int, inside: int
               ) -> tuple[int, int, list[Text]]:
    """Map characters (columns, rows) and the legend lines below it, in ``max_cols`` x
    ``inside`` characters: the legend is packed to the map's width, the map shrunk to leave
    it room; a map too small for the whole legend gets the compact one, and one that would
    keep fewer than ``MIN_MAP_ROWS`` rows even so none."""
    for compact in (False, True):
        items = legend_items(rows, compact)
        cols, map_rows = map_size(state, max_cols, inside)
        for _ in range(3):  # a narrower map may need one more legend line: settles in two
            legend = legend_lines(items, cols)
            if not legend or inside - len(legend) < MIN_MAP_ROWS:
                break
            cols, map_rows = map_size(state, max_cols, inside - len(legend))
            fitted = legend_lines(items, cols)
            if fitted and len(fitted) == len(legend):
                return cols, map_rows, fitted
    return (*map_size(state, max_cols, inside), [])


def map_and_events(state: DashboardState, rows: list[DroneRow], width: int, height: int
                   ) -> Table:
    """The map panel (the map and its legend) beside the event log panel, both ``height``
    lines."""
    cols, map_rows, legend = map_layout(state, rows, max(1, width - MIN_EVENTS_WIDTH - 4),
                                        height - 2)
    map_width = cols + 2
    canvas = map_canvas(state, rows, cols, map_rows)
    map_panel = Panel(Group(canvas.renderable(), *legend), title=f"map  seq {state.map_seq}",
                      title_align="left", width=map_width, height=height, box=box.ROUNDED,
                      padding=0)
    grid = Table.grid(padding=0)
    grid.add_column(width=map_width, no_wrap=True)
    grid.add_column(width=max(1, width - map_width), no_wrap=True)
    grid.add_row(map_panel, event_log(state, width - map_width, height))
    return grid


