"""The dashboard's event log: the newest events that fit, in sim-time order, wrapped under
their text, with what was ignored, rejected and dropped beneath. Pure: rich only."""

from __future__ import annotations

from rich import box
from rich.panel import Panel
from rich.text import Text

from coordinator.dashboard.state import DashboardState

EVENT_STYLES = {"person_found": "bold red", "rescue_dispatched": "magenta",
                "relief_delivered": "bold green", "person_unreachable": "red",
                "drone_lost": "bold red", "cell_unreachable": "yellow", "collision": "red",
                "failsafe": "red", "failsafe_landed": "red", "agent_silent": "dark_orange",
                "agent_back": "green", "replanned": "cyan", "phase": "bold", "link": "yellow",
                "started": "dim", "stopped": "dim"}
TIME_COLUMN = 11  # "  123.4 s  " before each event's text


def wrap_words(text: str, width: int) -> list[str]:
    """``text`` in lines of at most ``width`` characters, broken between words (a word
    longer than a line broken inside it)."""
    width = max(1, width)
    out: list[str] = []
    line = ""
    for word in text.split():
        while len(word) > width:
            if line:
                out.append(line)
                line = ""
            out.append(word[:width])
            word = word[width:]
        if line and len(line) + 1 + len(word) > width:
            out.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return [*out, line] if line or not out else out


def event_log(state: DashboardState, width: int, height: int) -> Panel:
    """The newest events that fit, in sim-time order, each wrapped under its text (the
    time column left clear) rather than cut."""
    room = max(0, height - 2)
    inner = max(1, width - 4 - TIME_COLUMN)  # borders and padding
    picked: list[tuple[float, str, list[str]]] = []
    used = 0
    for line in reversed(state.events):
        if used >= room:
            break
        parts = wrap_words(line.text, inner)
        if used + len(parts) > room:
            if picked:
                break  # an older event is left out whole rather than shown in part
            parts = parts[:room]
        picked.append((line.sim_time, line.kind, parts))
        used += len(parts)
    text = Text(no_wrap=True, overflow="ellipsis")
    first = True
    for sim_time, kind, parts in reversed(picked):
        style = EVENT_STYLES.get(kind, "")
        for k, part in enumerate(parts):
            if not first:
                text.append("\n")
            first = False
            text.append(f"{sim_time:7.1f} s  " if k == 0 else " " * TIME_COLUMN, "dim")
            text.append(part, style)
    ignored = sum(state.ignored.values())
    notes = [f"ignored {ignored}"] if ignored else []
    if state.bus_rejects:
        notes.append(f"rejected here {state.bus_rejects}")
    dropped = state.dropped_by()
    if any(dropped.values()):
        notes.append("dropped " + " ".join(f"{who} {n}" for who, n in dropped.items() if n))
    if state.map_gaps:
        notes.append(f"map gaps {state.map_gaps}")
    return Panel(text, title="events", title_align="left",
                 subtitle=Text(", ".join(notes)) if notes else None, width=width, height=height,
                 box=box.ROUNDED)
