from __future__ import annotations

import pytest
import zenoh

from common.keys import Keys


def test_keys_live_under_the_mission_and_patterns_match_them() -> None:
    k = Keys("m1")
    assert k.drone_state("d1") == "sar/m1/drone/d1/state"
    assert zenoh.KeyExpr(k.all_drones("cmd")).includes(zenoh.KeyExpr(k.drone_cmd("d7")))
    assert not zenoh.KeyExpr(k.all_drones("cmd")).intersects(zenoh.KeyExpr(k.drone_state("d7")))
    assert zenoh.KeyExpr(k.all_alive()).includes(zenoh.KeyExpr(k.alive("agent", "d1")))
    assert not zenoh.KeyExpr(Keys("m2").all_drones("cmd")).intersects(
        zenoh.KeyExpr(k.drone_cmd("d1")))


def test_drone_id_is_read_back_from_a_key() -> None:
    k = Keys("m1")
    assert k.drone_id_of(k.drone_cmd("d3")) == "d3"
    assert k.drone_id_of("sar/other/drone/d3/cmd") is None
    assert k.drone_id_of(k.world_event) is None


@pytest.mark.parametrize("name", ["", "a/b", "a*", "x" * 65, "sp ace"])
def test_bad_mission_names_are_refused(name: str) -> None:
    with pytest.raises(ValueError):
        Keys(name)
