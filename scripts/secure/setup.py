"""The secure layout of one mission: its certificates and Zenoh files (``RUN_DIR/pki`` on one
machine; one directory copied to every host across several), one per process identity."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from common.config import MissionConfig
from common.keys import Keys
from scripts.secure.acl import DASHBOARD, FOXGLOVE, access_control, grants
from scripts.secure.pki import ROUTER, mission_pki
from scripts.secure.zenoh_files import client_config, router_config, write

PKI_DIR = "pki"


def secure_files(directory: Path, cfg: MissionConfig, host: str, port: int,
                 now: dt.datetime | None = None) -> dict[str, Path]:
    """Write ``directory``; identity -> its Zenoh configuration file (``router`` for the
    router's), for a router listening on ``tls/HOST:PORT`` and every other process its
    client."""
    keys = Keys(cfg.name)
    acl_grants = grants(keys, cfg.all_drone_ids)
    pki = mission_pki(directory, cfg.name, list(acl_grants), [host],
                      now or dt.datetime.now(dt.UTC))
    endpoint = f"tls/{host}:{port}"
    files = {ROUTER: write(directory / "router.json5",
                           router_config(pki, [endpoint], access_control(keys, acl_grants)))}
    for name, me in pki.clients.items():
        files[name] = write(directory / f"{name}.json5", client_config(pki, me, [endpoint]))
    return files


__all__ = ["DASHBOARD", "FOXGLOVE", "PKI_DIR", "secure_files"]
