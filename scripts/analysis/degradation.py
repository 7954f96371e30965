"""What went wrong on the way, also in a mission that ended complete: the drones lost (and back)
and the changes of role (the coordinator's ``degradation`` record), the world's wall-clock bound
on an agent's command firing (``agent_silent`` events in the recording, then the failsafe),
what the launcher had to do about its children (``launcher.json``: died, restarted, failed,
stopped), the processes whose message counts the report lacks, and a recording that holds
fewer messages than were sent.

``degradation`` gathers it from a run directory: the report's ``degradation`` section and one
sentence per fact (the report's ``degraded``); ``verdict`` makes the plain verdict of the
outcome and those facts (``complete`` or ``complete, degraded: ...``). Times are sim s: the
wall time of each launcher event goes to the report's ``timing`` (``launcher_times``), and
``scripts.analysis.determinism`` takes up the bounds that fired (``bounds_fired``) and the
launcher's events (``launcher_events``) as what made the run non-deterministic.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from common.messages import EventKind, WorldEvent
from scripts.mission import LAUNCHER_RECORD

if TYPE_CHECKING:
    from scripts.analysis.mission_log import MissionLog

MISSION_ROLES = ("world", "coordinator", "agent")  # the processes whose counts the report holds


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def results_name(role: str, node: str) -> str:
    """The report's ``bus`` name of a process: ``world``, ``coordinator``, ``agent_<id>``."""
    return f"agent_{node}" if role == "agent" else role


def world_bounds(events: Sequence[WorldEvent]) -> tuple[list[dict[str, Any]],
                                                        list[dict[str, Any]]]:
    """From the world's events: each time its bound on an agent's command fired
    (``{"drone", "silent_at_s", "back_at_s" (None: never), "detail"}``) and each failsafe it
    flew (``{"drone", "at_s", "landed_at_s"}``), in sim-time order."""
    silences: list[dict[str, Any]] = []
    failsafes: list[dict[str, Any]] = []
    for e in sorted(events, key=lambda e: e.sim_time):
        t = round(e.sim_time, 3)
        if e.kind == EventKind.AGENT_SILENT:
            silences.append({"drone": e.drone_id, "silent_at_s": t, "back_at_s": None,
                             "detail": e.detail})
        elif e.kind == EventKind.AGENT_BACK:
            open_ = [s for s in silences if s["drone"] == e.drone_id and s["back_at_s"] is None]
            if open_:
                open_[-1]["back_at_s"] = t
        elif e.kind == EventKind.FAILSAFE:
            failsafes.append({"drone": e.drone_id, "at_s": t, "landed_at_s": None})
        elif e.kind == EventKind.FAILSAFE_LANDED:
            open_ = [f for f in failsafes if f["drone"] == e.drone_id
                     and f["landed_at_s"] is None]
            if open_:
                open_[-1]["landed_at_s"] = t
    return silences, failsafes


def bounds_fired(world: Mapping[str, Any] | None, log: MissionLog | None
                 ) -> tuple[list[dict[str, Any]], list[dict[str, Any]], int | None]:
    """The world's wall-clock bound on agents' commands as the run tells it: each time it
    fired and each failsafe it flew (``world_bounds`` of the recording's world events; none
    without a recording) and the world's own count of firings (``world_results.json``'s
    ``silences``; None when it has none)."""
    silences, failsafes = world_bounds(log.world_events) if log is not None else ([], [])
    counted = (world or {}).get("silences")
    return silences, failsafes, counted if isinstance(counted, int) else None


def bound_sentences(silences: Sequence[Mapping[str, Any]], counted: int | None,
                    log: MissionLog | None) -> list[tuple[float | None, str]]:
    """One (sim time, sentence) per firing of the world's bound (``bounds_fired``), and one
    (None, sentence) for the firings the world counted beyond those the recording holds."""
    bound_s = log.cfg.sim.cmd_timeout_s if log is not None else None
    out: list[tuple[float | None, str]] = [(x.get("silent_at_s"), _silence(x, bound_s))
                                           for x in silences]
    if counted is not None and counted > len(silences):
        out.append((None, f"the world's bound on an agent's commands fired {counted} times"
                    + (f" ({len(silences)} in the recording)" if log is not None
                       else " (no recording says when)")))
    return out


def launcher_events(run_dir: Path) -> list[dict[str, Any]]:
    """``launcher.json``'s events as the launcher wrote them ([] without the file)."""
    record = _json(run_dir / LAUNCHER_RECORD)
    events = record.get("events", []) if isinstance(record, dict) else []
    return [dict(e) for e in events if isinstance(e, dict)]


def launcher_times(run_dir: Path) -> list[dict[str, Any]]:
    """The wall time of each launcher event (``process``, ``what``, ``wall_s``: wall s since
    the launcher's watch began), for the report's ``timing``."""
    return [{"process": e.get("process"), "what": e.get("what"), "wall_s": e.get("wall_s")}
            for e in launcher_events(run_dir)]


def missing_counts(run_dir: Path, sent: Mapping[str, Any],
                   launcher: Sequence[Mapping[str, Any]]) -> dict[str, str]:
    """The processes that ran (``processes.json``) whose messages ``sent`` (the report's
    ``bus.sent``) lacks, each with why: what the launcher saw of it, else that it wrote no
    results file."""
    processes = _json(run_dir / "processes.json")
    if not isinstance(processes, list):
        return {}
    out: dict[str, str] = {}
    for p in processes:
        role, node = p.get("role"), p.get("id")
        if role not in MISSION_ROLES or not isinstance(node, str):
            continue
        name = results_name(role, node)
        if name in sent or name in out:
            continue
        file = f"{name}.json" if role == "agent" else f"{role}_results.json"
        seen = [e for e in launcher if e.get("role") == role and e.get("id") == node]
        why = (f"{seen[-1].get('process', name)} {seen[-1].get('what')}: "
               f"{seen[-1].get('detail')}" if seen else "it ended without writing it")
        out[name] = f"no {file}: {why}"
    return out


def _t(value: Any) -> str:
    return f"{value:.1f} s" if isinstance(value, int | float) else "?"


def _loss(x: Mapping[str, Any]) -> str:
    role = {"rescue": "rescue drone"}.get(str(x.get("role")), str(x.get("role", "drone")))
    text = f"{role} {x.get('drone')} lost at {_t(x.get('lost_at_s'))}"
    if x.get("reason"):
        text += f" ({x['reason']})"
    resplit = x.get("resplit") or {}
    if resplit:
        text += (f"; its {x.get('cells_left', '?')} cells left re-split, the scouts then "
                 "holding " + ", ".join(f"{d} {n}" for d, n in resplit.items()))
    elif x.get("cells_left"):
        text += f"; {x['cells_left']} cells left, not re-split"
    back = x.get("rejoined_at_s")
    return text + (f"; rejoined at {_t(back)}" if back is not None else "; never rejoined")


def _role_change(x: Mapping[str, Any]) -> str:
    text = (f"{x.get('drone')} changed from {x.get('from')} to {x.get('to')} at "
            f"{_t(x.get('at_s'))} in place of {x.get('in_place_of')}")
    back = x.get("back_at_s")
    return text + (f"; back to {x.get('from')} at {_t(back)}" if back is not None else "")


def _silence(x: Mapping[str, Any], bound_s: float | None) -> str:
    bound = f" ({bound_s:g} s wall)" if bound_s else ""
    text = (f"the world's bound on {x.get('drone')}'s commands{bound} fired at "
            f"{_t(x.get('silent_at_s'))}")
    back = x.get("back_at_s")
    return text + (f"; its agent answered again at {_t(back)}" if back is not None
                   else "; its agent never answered again")


def _failsafe(x: Mapping[str, Any]) -> str:
    landed = x.get("landed_at_s")
    return (f"{x.get('drone')} flew the world's failsafe from {_t(x.get('at_s'))}"
            + (f", landed at {_t(landed)}" if landed is not None else ""))


def degradation(run_dir: Path, coord: Mapping[str, Any] | None, world: Mapping[str, Any] | None,
                log: MissionLog | None, bus: dict[str, Any] | None = None
                ) -> tuple[dict[str, Any], list[str]]:
    """The report's ``degradation`` section of ``run_dir`` and its sentences (``degraded``).
    ``coord`` and ``world`` are the results files read (None: missing), ``log`` the recording
    read back (None: none), ``bus`` the report's ``bus`` section (its ``missing`` is filled
    in here). The launcher's events go in without their wall time (``launcher_times``)."""
    record = (coord or {}).get("degradation") or {}
    losses = list(record.get("losses", []))
    changes = list(record.get("role_changes", []))
    invalid = int(record.get("invalid_presence", 0) or 0)
    silences, failsafes, counted = bounds_fired(world, log)
    late = (world or {}).get("late_frames")
    late = late if isinstance(late, int) else None
    launcher = [{k: v for k, v in e.items() if k != "wall_s"} for e in launcher_events(run_dir)]
    section: dict[str, Any] = {"losses": losses, "role_changes": changes,
                               "invalid_presence": invalid, "silences": silences,
                               "failsafes": failsafes, "world_silences": counted,
                               "late_frames": late, "launcher": launcher}
    reasons = [_loss(x) for x in losses] + [_role_change(x) for x in changes]
    reasons += [why for _, why in bound_sentences(silences, counted, log)]
    reasons += [_failsafe(x) for x in failsafes]
    if late:
        reasons.append(f"{_count(late, 'paced frame', 'paced frames')} flown without the "
                       "agent's command of that frame (it missed the frame's slot of wall "
                       "time; the world flew its earlier command's reference)")
    if invalid:
        reasons.append(f"{_count(invalid, 'liveliness token', 'liveliness tokens')} of no "
                       "identity of the mission ignored by the coordinator")
    reasons += [f"the launcher: {e.get('process')} {e.get('what')}: {e.get('detail')}"
                for e in launcher]
    if bus is not None:
        missing = missing_counts(run_dir, bus.get("sent", {}), launcher)
        bus["missing"] = missing
        reasons += [f"bus: no message counts of {name} ({why})" for name, why in missing.items()]
        recorded = (bus.get("recorded") or {}).get("messages")
        sent = sum(sum((keys or {}).values()) for keys in bus.get("sent", {}).values())
        if isinstance(recorded, int) and recorded < sent:
            reasons.append(f"bus: the recording holds {recorded} of the {sent} messages sent")
            bus["recorded"]["short_by"] = sent - recorded
    return section, reasons


def verdict(outcome: str, reasons: Sequence[str], section: Mapping[str, Any],
            bus: Mapping[str, Any] | None = None) -> str:
    """``outcome``, or ``outcome, degraded: ...`` naming briefly what went wrong (the
    sentences are in ``reasons``; ``bus`` the report's section, as ``degradation`` left it)."""
    if not reasons:
        return outcome
    parts = []
    losses = section.get("losses", [])
    if losses:
        lost = sorted({str(x.get("drone")) for x in losses})
        back = sorted({str(x.get("drone")) for x in losses if x.get("rejoined_at_s") is not None})
        parts.append(f"{_count(len(losses), 'drone loss', 'drone losses')} ({', '.join(lost)})"
                     + (f", rejoined: {', '.join(back)}" if back else ""))
    for x in section.get("role_changes", []):
        parts.append(f"{x.get('drone')} stood in as {x.get('to')} for {x.get('in_place_of')}")
    silences = section.get("silences", [])
    counted = section.get("world_silences") or 0
    if silences or counted:
        who = sorted({str(x.get("drone")) for x in silences})
        parts.append(f"the world's command bound fired {max(len(silences), counted)}x"
                     + (f" ({', '.join(who)})" if who else ""))
    failsafes = section.get("failsafes", [])
    if failsafes:
        parts.append("failsafe: " + ", ".join(sorted({str(x.get("drone")) for x in failsafes})))
    by_what: dict[str, list[str]] = {}
    for e in section.get("launcher", []):
        by_what.setdefault(str(e.get("what")), []).append(str(e.get("process")))
    for what, names in by_what.items():
        label = {"stopped": "stopped by the launcher"}.get(what, what)
        parts.append(f"{label}: {', '.join(names)}")
    if section.get("late_frames"):
        parts.append(_count(section["late_frames"], "late paced frame", "late paced frames"))
    if section.get("invalid_presence"):
        parts.append(_count(section["invalid_presence"], "invalid liveliness token",
                            "invalid liveliness tokens"))
    bus = bus or {}
    if bus.get("missing"):
        parts.append("no message counts of " + ", ".join(bus["missing"]))
    if (bus.get("recorded") or {}).get("short_by"):
        parts.append(f"the recording is short of {bus['recorded']['short_by']} messages")
    return f"{outcome}, degraded: " + "; ".join(parts or [reasons[0]])


def _count(n: int, one: str, many: str) -> str:
    return f"{n} {one if n == 1 else many}"
