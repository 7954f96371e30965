"""The delaying relay of the laboratory network, run as its command between a real TCP
client and an echo server on loopback."""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time

DELAY_MS = 30.0


def echo_server() -> tuple[socket.socket, int]:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def serve() -> None:
        conn, _ = server.accept()
        with conn:
            while data := conn.recv(65536):
                conn.sendall(data)

    threading.Thread(target=serve, daemon=True).start()
    return server, server.getsockname()[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_every_segment_is_held_the_delay_each_way_in_order(repo_root) -> None:
    server, target = echo_server()
    port = free_port()
    relay = subprocess.Popen([sys.executable, "-P", "-m", "scripts.netlab.relay", "--listen",
                              f"127.0.0.1:{port}", "--to", f"127.0.0.1:{target}",
                              "--delay-ms", str(DELAY_MS)], cwd=repo_root,
                             stdout=subprocess.PIPE, text=True)
    try:
        assert relay.stdout is not None and relay.stdout.readline() == "relay: listening\n"
        with socket.create_connection(("127.0.0.1", port)) as client:
            for i in range(3):
                message = f"segment {i} ".encode() * 50
                t0 = time.monotonic()
                client.sendall(message)
                back = b""
                while len(back) < len(message):
                    back += client.recv(65536)
                assert back == message  # whole, in order
                assert time.monotonic() - t0 >= 2 * DELAY_MS / 1000  # held both ways
    finally:
        relay.terminate()
        assert relay.wait(10) == 0
        server.close()
