"""How long a host's link takes to come back after a cut (root only: network namespaces).

    python -m scripts.bench_reconnect [--cuts 10] [--cut-s 3] [--clients 3] [--hogs 2]

A Zenoh router on one namespace watches the liveliness tokens of ``--clients`` client
sessions on another, over plain TCP with the secure layout's lease, keep-alive and connect
retry (``scripts.secure.zenoh_files``); beside ``--hogs`` busy loops, the clients' host is
taken off the bridge ``--cuts`` times for ``--cut-s`` wall s. Prints, per cut, when the router
heard the tokens go (s after the cut began) and come back (s after the link came up), then the
range and median of the latter.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable

import zenoh

from scripts.busy import busy_loops
from scripts.netlab.netns import can_make_namespaces, hosts, ip
from scripts.secure.zenoh_files import LINK_TX, RETRY

PORT = 7447
PREFIX = "reconnect"
BACK_TIMEOUT_S = 25.0  # wall s after the link came up that a cut's tokens are waited for


def _config(mode: str, address: str) -> zenoh.Config:
    cfg = zenoh.Config()
    endpoint = f"tcp/{address}:{PORT}"
    settings = {"mode": mode, "scouting/multicast/enabled": False, "transport/link/tx": LINK_TX,
                **({"listen/endpoints": [endpoint]} if mode == "router" else
                   {"connect/endpoints": [endpoint], "connect/timeout_ms": -1,
                    "connect/exit_on_failure": False, "connect/retry": RETRY})}
    for key, value in settings.items():
        cfg.insert_json5(key, json.dumps(value))
    return cfg


def node(role: str, address: str) -> None:
    """One side, until killed: the router prints "<epoch s> <PUT|DELETE> <key>" per token
    sample; a client holds the token ``reconnect/<role>``."""
    held: object  # the subscriber, or the token (a token dropped is withdrawn)
    if role == "router":
        session = zenoh.open(_config("router", address))
        put = zenoh.SampleKind.PUT
        held = session.liveliness().declare_subscriber(
            f"{PREFIX}/**", lambda s: print(f"{time.time():.3f} "
                                            f"{'PUT' if s.kind == put else 'DELETE'} "
                                            f"{s.key_expr}", flush=True))
        print(f"{time.time():.3f} LISTENING {PREFIX}", flush=True)
    else:
        session = zenoh.open(_config("client", address))
        held = session.liveliness().declare_token(f"{PREFIX}/{role}")
    threading.Event().wait()
    del held


def measure(cuts: int, cut_s: float, clients: int) -> list[dict[str, list[float]]]:
    """One row per cut: ``gone`` (s after the cut began), ``back`` (s after the link came up)."""
    samples: list[tuple[float, str, str]] = []
    rows = []
    with hosts(3) as machines:
        router_host, client_host = machines[0], machines[2]
        me = [sys.executable, "-P", "-m", "scripts.bench_reconnect", "--node"]
        router = subprocess.Popen(router_host.command([*me, "router", router_host.address]),
                                  stdout=subprocess.PIPE, text=True)
        procs: list[subprocess.Popen[str]] = [router]

        def pump() -> None:
            assert router.stdout is not None
            for line in router.stdout:
                at, kind, key = line.split()
                samples.append((float(at), kind, key))

        def count(kind: str, since: int = 0) -> int:
            return len({key for _, k, key in samples[since:] if k == kind})

        threading.Thread(target=pump, daemon=True).start()
        try:
            _wait(lambda: count("LISTENING") == 1, "the router to listen")
            procs += [subprocess.Popen(client_host.command([*me, f"c{i}", router_host.address]),
                                       text=True) for i in range(clients)]
            _wait(lambda: count("PUT") == clients, "every client to link")
            for k in range(cuts):
                ip("link", "set", client_host.veth, "down")
                down = time.time()
                time.sleep(cut_s)
                ip("link", "set", client_host.veth, "up")
                up, first = time.time(), len(samples)
                while time.time() < up + BACK_TIMEOUT_S and count("PUT", first) < clients:
                    time.sleep(0.05)
                heard = samples[first:]
                rows.append({"gone": [round(t - down, 2) for t, kind, _ in heard
                                      if kind == "DELETE"],
                             "back": [round(t - up, 2) for t, kind, _ in heard if kind == "PUT"]})
                print(f"cut {k + 1}: {json.dumps(rows[-1])}", flush=True)
                time.sleep(2.0)
        finally:
            for proc in procs:
                proc.kill()
                proc.wait()
    return rows


def _wait(condition: Callable[[], bool], what: str, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise SystemExit(f"bench_reconnect: gave up waiting {timeout_s:g} s for {what}")
        time.sleep(0.05)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cuts", type=int, default=10)
    parser.add_argument("--cut-s", type=float, default=3.0)
    parser.add_argument("--clients", type=int, default=3)
    parser.add_argument("--hogs", type=int, default=2)
    parser.add_argument("--node", nargs=2, metavar=("ROLE", "ADDRESS"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.node:
        node(*args.node)
        return 0
    reason = can_make_namespaces()
    if reason is not None:
        print(f"bench_reconnect: {reason}", file=sys.stderr)
        return 2
    with busy_loops(args.hogs):
        rows = measure(args.cuts, args.cut_s, args.clients)
    back = [b for row in rows for b in row["back"]]
    missing = sum(args.clients - len(row["back"]) for row in rows)
    if back:
        print(f"back after the link came up: {min(back):.2f}-{max(back):.2f} s, median "
              f"{statistics.median(back):.2f} s; {missing} tokens not back within "
              f"{BACK_TIMEOUT_S:g} s")
    return 0 if back and not missing else 1


if __name__ == "__main__":
    sys.exit(main())
