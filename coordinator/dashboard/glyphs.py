"""How the dashboard draws the map: the glyphs and styles of cells, trails and persons, each
drone's colour, and the legend that explains them. Pure: rich ``Text`` only."""

from __future__ import annotations

from rich.text import Text

from common.grid import Cell
from coordinator.dashboard.drones import DroneRow, Role
from coordinator.dashboard.state import PersonStatus

GLYPHS = {Cell.UNKNOWN: "░", Cell.FREE: " ", Cell.OCCUPIED: "█"}
MAP_STYLES = {Cell.UNKNOWN: "grey30", Cell.FREE: "", Cell.OCCUPIED: "orange3"}
COVERAGE_BG = ("", "on #10301a", "on #3a1010")  # pending, scanned, unreachable
SCOUT_TRAIL, RESCUE_TRAIL = "·", "•"
PERSON_GLYPHS = {PersonStatus.FOUND: ("P", "bold white on red"),
                 PersonStatus.DISPATCHED: ("P", "bold white on dark_orange"),
                 PersonStatus.SERVED: ("+", "bold white on green4"),
                 PersonStatus.UNREACHABLE: ("X", "bold white on magenta")}
SCOUT_COLOURS = ("cyan", "yellow", "bright_blue", "bright_green", "orange1", "deep_sky_blue1",
                 "gold1", "spring_green1", "turquoise2", "khaki1")
RESCUE_COLOUR = "bright_magenta"


def drone_colour(row: DroneRow) -> str:
    if row.role is Role.RESCUE:
        return RESCUE_COLOUR
    return SCOUT_COLOURS[row.index % len(SCOUT_COLOURS)]


def legend_items(rows: list[DroneRow], compact: bool = False) -> list[tuple[str, str, str]]:
    """What the map's glyphs and colours mean, as (glyph, its style, meaning): the map
    cells, the coverage cells' backgrounds, each drone's marker, the trails and persons;
    ``compact``: only the backgrounds and the markers, in short words (a small map)."""
    if compact:
        return [("  ", COVERAGE_BG[1], "scanned"), ("  ", COVERAGE_BG[2], "unreachable"),
                *((r.marker, f"bold black on {drone_colour(r)}", r.drone_id) for r in rows)]
    items = [(GLYPHS[Cell.OCCUPIED], MAP_STYLES[Cell.OCCUPIED], "trunk"),
             (GLYPHS[Cell.UNKNOWN], MAP_STYLES[Cell.UNKNOWN], "unknown"),
             ("  ", COVERAGE_BG[1], "cell scanned"), ("  ", COVERAGE_BG[2], "cell unreachable")]
    items += [(r.marker, f"bold black on {drone_colour(r)}", f"{r.role.value} {r.drone_id}")
              for r in rows]
    items += [(SCOUT_TRAIL, "", "trail"), (RESCUE_TRAIL, f"bold {RESCUE_COLOUR}", "rescue trail")]
    names = {PersonStatus.FOUND: "person found", PersonStatus.DISPATCHED: "rescue on its way",
             PersonStatus.SERVED: "served", PersonStatus.UNREACHABLE: "unreachable person"}
    items += [(glyph, style, names[status]) for status, (glyph, style) in PERSON_GLYPHS.items()]
    return items


def legend_lines(items: list[tuple[str, str, str]], width: int) -> list[Text]:
    """The legend packed into lines of at most ``width`` characters, two spaces between
    entries (none at all when an entry does not fit)."""
    lines: list[Text] = []
    line = Text(no_wrap=True)
    for glyph, style, label in items:
        size = len(glyph) + 1 + len(label)
        if size > width:
            return []
        if line.cell_len and line.cell_len + 2 + size > width:
            lines.append(line)
            line = Text(no_wrap=True)
        if line.cell_len:
            line.append("  ")
        line.append(glyph, style)
        line.append(" " + label, "dim")
    if line.cell_len:
        lines.append(line)
    return lines
