"""The router's access control list, made from the mission; pure.

Default deny. Each identity (a certificate's common name) may publish only its own keys,
subscribe only to what it reads, declare only its own liveliness token, watch only the
presences it acts on, and query or serve only the shared map. Zenoh checks every hop at the
router: a publisher's ``put`` as it comes in (ingress) and again as it goes out to each
subscriber (egress), so both ends need a rule (``../shared/reference/zenoh.md`` section 5);
and a client publishes a key only once the router has told it (egress
``declare_subscriber``) that someone reads it, so a publisher learns of every subscription
(under the mission's prefix: only that they exist, never what is published), likewise a
token's owner of the liveliness watchers and a querier of the map's queryable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from common.keys import AGENT_ROLE, Keys

WORLD, COORDINATOR, RECORDER, DASHBOARD, FOXGLOVE = (
    "world", "coordinator", "recorder", "dashboard", "foxglove")
READ_ONLY = (RECORDER, DASHBOARD, FOXGLOVE)  # publish nothing (the recorder: its token only)


@dataclass(frozen=True)
class Grant:
    """What one identity may do on the bus (key expressions)."""

    puts: tuple[str, ...] = ()
    reads: tuple[str, ...] = ()
    token: str | None = None  # its own liveliness token
    watches: tuple[str, ...] = ()  # liveliness it follows
    serves: tuple[str, ...] = ()  # queryables
    asks: tuple[str, ...] = ()  # what it queries


def grants(keys: Keys, drones: Sequence[str]) -> dict[str, Grant]:
    """Every identity of the mission (the drones' agents by drone id) and what it may do."""
    per = {topic: tuple(f"{keys.prefix}/drone/{d}/{topic}" for d in drones)
           for topic in ("state", "scan", "sighting", "task")}
    # reads name the key expressions the processes subscribe with (a subscription is allowed
    # when a rule includes its whole expression)
    shown = (keys.mission_status, keys.mission_event, keys.all_drones("status"),
             keys.all_drones("state"), keys.map_update, keys.world_event)
    drawn = (*shown, keys.all_drones("path"))  # the 3D view draws the planned paths too
    out = {
        WORLD: Grant(
            puts=(*per["state"], *per["scan"], *per["sighting"], keys.traffic,
                  keys.world_event, keys.beat(WORLD)),
            reads=(keys.all_drones("cmd"), keys.mission_status, keys.mission_tick,
                   keys.all_beats),
            token=keys.alive(WORLD, WORLD),
            watches=(keys.all_alive(AGENT_ROLE), keys.all_alive(COORDINATOR))),
        COORDINATOR: Grant(
            puts=(*per["task"], keys.mission_tick, keys.mission_status, keys.mission_event,
                  keys.map_update, keys.beat(COORDINATOR)),
            reads=(keys.all_drones("obstacles"), keys.all_drones("person"),
                   keys.all_drones("status"), keys.world_event, keys.beat(WORLD)),
            token=keys.alive(COORDINATOR, COORDINATOR),
            watches=(keys.all_alive(AGENT_ROLE), keys.all_alive(WORLD)),
            serves=(keys.map_snapshot,)),
        RECORDER: Grant(reads=(keys.everything,), token=keys.alive(RECORDER, RECORDER)),
        DASHBOARD: Grant(reads=shown, watches=(keys.all_alive(),), asks=(keys.map_snapshot,)),
        FOXGLOVE: Grant(reads=drawn, asks=(keys.map_snapshot,)),
    }
    for d in drones:
        out[d] = Grant(
            puts=tuple(f"{keys.prefix}/drone/{d}/{t}" for t in ("cmd", "obstacles", "person",
                                                             "status", "path")) + (keys.beat(d),),
            reads=(*(f"{keys.prefix}/drone/{d}/{t}" for t in ("state", "scan", "sighting",
                                                             "task")),
                   keys.traffic, keys.map_update, keys.mission_tick, keys.mission_status,
                   keys.beat(WORLD), keys.beat(COORDINATOR)),
            token=keys.alive(AGENT_ROLE, d),
            watches=(keys.all_alive(WORLD), keys.all_alive(COORDINATOR)),
            asks=(keys.map_snapshot,))
    return out


def _rules(name: str, g: Grant, everything: str) -> list[dict[str, Any]]:
    def rule(what: str, flow: str, messages: list[str], key_exprs: Sequence[str]
             ) -> dict[str, Any]:
        return {"id": f"{name}-{what}-{flow}", "permission": "allow", "flows": [flow],
                "messages": messages, "key_exprs": list(key_exprs)}

    out = []
    if g.puts:  # and learning of the subscribers: a client sends only what someone reads
        out += [rule("put", "ingress", ["put"], g.puts),
                rule("put", "egress", ["declare_subscriber"], [everything])]
    if g.reads:
        out += [rule("read", "ingress", ["declare_subscriber"], g.reads),
                rule("read", "egress", ["put"], g.reads)]
    if g.token:
        out += [rule("token", "ingress", ["liveliness_token"], [g.token]),
                rule("token", "egress", ["declare_liveliness_subscriber"], [everything])]
    if g.watches:
        out += [rule("watch", "ingress", ["declare_liveliness_subscriber", "liveliness_query"],
                     g.watches),
                rule("watch", "egress", ["liveliness_token", "reply"], g.watches)]
    if g.serves:
        out += [rule("serve", "ingress", ["declare_queryable", "reply"], g.serves),
                rule("serve", "egress", ["query"], g.serves)]
    if g.asks:
        out += [rule("ask", "ingress", ["query"], g.asks),
                rule("ask", "egress", ["declare_queryable", "reply"], g.asks)]
    return out


def access_control(keys: Keys, identities: dict[str, Grant]) -> dict[str, Any]:
    """The router's ``access_control`` configuration: default deny, one subject per
    certificate common name, its rules as its policy."""
    rules, subjects, policies = [], [], []
    for name, grant in identities.items():
        own = _rules(name, grant, keys.everything)
        rules += own
        subjects.append({"id": name, "cert_common_names": [name]})
        policies.append({"id": name, "rules": [r["id"] for r in own], "subjects": [name]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}
