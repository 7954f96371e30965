"""A Zenoh round trip between two Python processes: latency and the echoing side's CPU.

    scripts/bench_zenoh_rtt.py [--trips 5000] [--payload 100] [--json OUT]

The pinger (this process) puts a payload and waits for the echo on a FIFO channel; the echoing
process (started first, as its own command) answers it in one of two ways: a callback on Zenoh's
network thread hands the payload to a queue that its main thread reads and puts back (what every
node here does), or its main thread reads a FIFO channel itself. Both with ``express=True`` and
``BLOCK``, as the nodes publish. Reports the median and 99th-percentile round trip [µs] and the
echoing process's CPU per round trip [µs] (from ``/proc``; Linux only).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import statistics
import subprocess
import sys
import time
from pathlib import Path

import zenoh

from common.bus import BusConfig, zenoh_config
from common.bus_layout import free_port

MODES = ("callback", "fifo")
WARM_UP = 200


def session(port: int, listen: bool) -> zenoh.Session:
    """A loopback peer configured as the nodes' sessions are (``common.bus.zenoh_config``)."""
    endpoint = (f"tcp/127.0.0.1:{port}",)
    cfg = BusConfig(listen=endpoint) if listen else BusConfig(connect=endpoint)
    return zenoh.open(zenoh_config(cfg))


def publisher(s: zenoh.Session, key: str) -> zenoh.Publisher:
    return s.declare_publisher(key, express=True,
                               congestion_control=zenoh.CongestionControl.BLOCK)


def echo(mode: str, port: int, prefix: str) -> None:
    """The echoing process: answer every ping until killed."""
    with session(port, listen=False) as s:
        pub = publisher(s, f"{prefix}/pong")
        if mode == "fifo":
            sub = s.declare_subscriber(f"{prefix}/ping", zenoh.handlers.FifoChannel(64))
            while True:
                pub.put(sub.recv().payload.to_bytes())
        inbox: queue.SimpleQueue[bytes] = queue.SimpleQueue()
        s.declare_subscriber(f"{prefix}/ping", zenoh.handlers.Callback(
            lambda sample: inbox.put(sample.payload.to_bytes()), indirect=False))
        while True:
            pub.put(inbox.get())


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def ping(mode: str, trips: int, payload: int) -> dict[str, float]:
    port, prefix = free_port(), f"rtt{os.getpid()}{mode}"
    child = subprocess.Popen([sys.executable, __file__, "--echo", mode, "--port", str(port),
                              "--prefix", prefix])
    try:
        with session(port, listen=True) as s:
            pub = publisher(s, f"{prefix}/ping")
            sub = s.declare_subscriber(f"{prefix}/pong", zenoh.handlers.FifoChannel(64))
            data = bytes(payload)
            deadline = time.monotonic() + 30
            while True:  # the first echo proves the link: then warm up
                pub.put(data)
                time.sleep(0.05)
                if sub.try_recv() is not None:
                    break
                if time.monotonic() > deadline:
                    raise RuntimeError("the echoing process did not answer")
            for _ in range(WARM_UP - 1):
                pub.put(data)
                sub.recv()
            while sub.try_recv() is not None:
                pass
            cpu0 = cpu_seconds(child.pid)
            rtts = []
            for _ in range(trips):
                t0 = time.perf_counter()
                pub.put(data)
                sub.recv()
                rtts.append(time.perf_counter() - t0)
            cpu = cpu_seconds(child.pid) - cpu0
    finally:
        child.kill()
        child.wait()
    rtts.sort()
    return {"rtt_median_us": 1e6 * statistics.median(rtts),
            "rtt_p99_us": 1e6 * rtts[int(0.99 * len(rtts))],
            "echo_cpu_us": 1e6 * cpu / trips}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--trips", type=int, default=5000)
    parser.add_argument("--payload", type=int, default=100, help="bytes per message")
    parser.add_argument("--json", type=Path, default=None)
    parser.add_argument("--echo", choices=MODES, help=argparse.SUPPRESS)
    parser.add_argument("--port", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--prefix", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.trips < 1 or args.payload < 0:
        parser.error("--trips must be at least 1 and --payload not negative")
    if args.echo:
        echo(args.echo, args.port, args.prefix)
        return 0
    result = {}
    for mode in MODES:
        r = result[mode] = ping(mode, args.trips, args.payload)
        print(f"echo by {mode:8s}: round trip median {r['rtt_median_us']:.0f} µs, p99 "
              f"{r['rtt_p99_us']:.0f} µs; echoing side {r['echo_cpu_us']:.0f} µs of CPU per "
              "round trip", flush=True)
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
