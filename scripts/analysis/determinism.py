"""Whether a run is deterministic, and what made it not: gathered from its run directory.

Two lockstep runs of the same configuration and seed give the same ``report.json`` apart from
its ``timing`` section, unless something measured on the wall clock reached the mission: a
wall-clock bound firing, or the launcher stepping in. ``nondeterminism(run_dir)`` lists each
such event as ``{"process", "sim_time_s" (None: not known), "why"}``, in this order:

- the real-time mode (``mission.json``: ``sim.lockstep`` false; without the file the
  recording's configuration): the whole run follows the wall clock (``REALTIME``);
- each process's own list, ``"nondeterminism": [{"sim_time_s", "why"}]`` in
  ``world_results.json``, ``coordinator_results.json`` and ``agent_<id>.json`` (a file or a
  list missing counts as empty);
- the world's bound on an agent's commands firing (``agent_silent`` in the recording, and the
  world's count beyond those), as ``scripts.analysis.degradation.bounds_fired`` finds it; a
  firing the world's own list already names at the same sim time is not listed twice;
- every process the launcher found dead, restarted, failed or had to stop (``launcher.json``),
  and one started more than once (``processes.json``) that no such event explains;
- a recording holding more messages than the mission's processes sent (another publisher, or
  a process whose counts are missing) or fewer (the recorder missed them).

Messages on keys that follow the wall clock (``wall_clock_key``: the heartbeats
``beat/<id>``, the map snapshot queryable, whose traffic depends on who asked) are left out of
the counts compared, as they are out of the report's ``bus`` (they go to ``timing.bus``).
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from common.keys import ROOT
from scripts.analysis.degradation import bound_sentences, bounds_fired, launcher_events

REALTIME = ("real-time mode (--realtime): frames follow the wall clock; exempt from the "
            "determinism guarantee")
RESULTS = (("world", "world_results.json"), ("coordinator", "coordinator_results.json"))
WALL_CLOCK_TOPICS = ("beat",)  # first chunk after ``sar/<mission>/`` of a wall-clock key
WALL_CLOCK_KEYS = ("map",)  # whole key after ``sar/<mission>/``: the map snapshot queryable


def wall_clock_key(key: str) -> bool:
    """Whether messages on ``key`` (a bus key or key expression under ``sar/<mission>/``)
    come as the wall clock or other processes' wishes make them, not as the mission does:
    the heartbeats ``beat/<id>`` (and ``beat/*``) and the map snapshot queryable ``map``.
    Counters named otherwise (``obstacles``, ``map``) are the mission's."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != ROOT:
        return False
    rest = parts[2:]
    return rest[0] in WALL_CLOCK_TOPICS or "/".join(rest) in WALL_CLOCK_KEYS


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _time(value: Any) -> float | None:
    return round(float(value), 3) if isinstance(value, int | float) \
        and not isinstance(value, bool) else None


def _entry(process: str, sim_time_s: Any, why: Any) -> dict[str, Any]:
    return {"process": process, "sim_time_s": _time(sim_time_s), "why": str(why)}


def results_files(run_dir: Path) -> list[tuple[str, dict[str, Any]]]:
    """(process name, contents) of every results file of the run that parses: the world, the
    coordinator, each agent (``agent-<id>``, as the launcher names it)."""
    out = [(name, _json(run_dir / file)) for name, file in RESULTS]
    out += [(f"agent-{p.stem.removeprefix('agent_')}", _json(p))
            for p in sorted(run_dir.glob("agent_*.json"))]
    return [(name, data) for name, data in out if isinstance(data, dict)]


def _lockstep(run_dir: Path, cfg_lockstep: bool | None) -> bool:
    mission = _json(run_dir / "mission.json")
    if isinstance(mission, dict) and isinstance(mission.get("sim"), dict) \
            and isinstance(mission["sim"].get("lockstep"), bool):
        return bool(mission["sim"]["lockstep"])
    return cfg_lockstep is not False


def _own(name: str, data: Mapping[str, Any]) -> list[dict[str, Any]]:
    listed = data.get("nondeterminism")
    if not isinstance(listed, list):
        return []
    return [_entry(name, x.get("sim_time_s"), x.get("why", "")) if isinstance(x, dict)
            else _entry(name, None, x) for x in listed]


def _launcher(run_dir: Path) -> list[dict[str, Any]]:
    events = launcher_events(run_dir)
    out = [_entry(str(e.get("process")), None,
                  f"the launcher: {e.get('process')} {e.get('what')}: {e.get('detail')}")
           for e in events]
    processes = _json(run_dir / "processes.json")
    started = Counter((p.get("role"), p.get("id")) for p in processes
                      if isinstance(p, dict)) if isinstance(processes, list) else Counter()
    for (role, node), n in started.items():
        explained = any(e.get("role") == role and e.get("id") == node
                        and e.get("what") == "restarted" for e in events)
        if n > 1 and not explained:
            name = str(role) if role == node else f"{role}-{node}"
            out.append(_entry(name, None, f"started {n} times (processes.json), with no "
                                          "launcher.json event saying why"))
    return out


def _counts(per_key: Iterable[Mapping[str, Any]], wall_clock: bool = False) -> int:
    """Messages counted per key over ``per_key``, of the mission's keys (of the wall-clock
    keys with ``wall_clock``)."""
    return sum(n for keys in per_key for key, n in keys.items()
               if isinstance(n, int) and wall_clock_key(key) == wall_clock)


def _recording(run_dir: Path, results: list[tuple[str, dict[str, Any]]]
               ) -> list[dict[str, Any]]:
    recorder = _json(run_dir / "recorder_results.json")
    if not isinstance(recorder, dict) or not isinstance(recorder.get("per_key"), dict):
        return []
    per_key = recorder["per_key"]
    total = recorder.get("messages")
    recorded = (total - _counts([per_key], wall_clock=True) if isinstance(total, int)
                else _counts([per_key]))  # as the report's bus.recorded counts them
    sent = _counts(d["bus_sent"] for _, d in results if isinstance(d.get("bus_sent"), dict))
    if recorded > sent:
        return [_entry("recorder", None, f"the recording holds {recorded - sent} messages "
                                         "more than the mission's processes counted as sent "
                                         "(another publisher, or a process's counts missing)")]
    if recorded < sent:
        return [_entry("recorder", None, f"the recording holds {sent - recorded} messages "
                                         "fewer than were sent (the recorder missed them)")]
    return []


def nondeterminism(run_dir: Path) -> list[dict[str, Any]]:
    """What made the run in ``run_dir`` non-deterministic (see the module's docstring);
    empty: a lockstep run no wall-clock bound reached, whose report outside ``timing`` is a
    function of the configuration and the seed alone."""
    from scripts.analysis.mission_log import recorded_log  # it imports the evaluation

    run_dir = Path(run_dir)
    log = recorded_log(run_dir)
    out: list[dict[str, Any]] = []
    if not _lockstep(run_dir, log.cfg.sim.lockstep if log is not None else None):
        out.append(_entry("world", None, REALTIME))
    results = results_files(run_dir)
    for name, data in results:
        out += _own(name, data)
    world = dict(results).get("world")
    silences, _, counted = bounds_fired(world, log)
    named = {x["sim_time_s"] for x in out if x["process"] == "world"}
    out += [_entry("world", t, why) for t, why in bound_sentences(silences, counted, log)
            if t is None or _time(t) not in named]
    out += _launcher(run_dir)
    out += _recording(run_dir, results)
    return out


def with_determinism(report: Mapping[str, Any], run_dir: Path) -> dict[str, Any]:
    """``report`` with ``deterministic`` and ``nondeterminism`` (``nondeterminism``) after its
    ``degraded`` (at the end without one)."""
    reasons = nondeterminism(run_dir)
    fields = {"deterministic": not reasons, "nondeterminism": reasons}
    out: dict[str, Any] = {}
    for key, value in report.items():
        out[key] = value
        if key == "degraded":
            out.update(fields)
    out.update({k: v for k, v in fields.items() if k not in out})
    return out
