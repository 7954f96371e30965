"""Every message round-trips; malformed payloads raise DecodeError and nothing else."""

from __future__ import annotations

import math
import typing

import msgpack
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from common.codec import DecodeError, decode, encode
from common.messages import (
    COORDINATOR,
    WORLD,
    AgentMode,
    AgentStatus,
    DroneState,
    EventKind,
    MissionPhase,
    MissionStatus,
    PlannedPath,
    RotorCommand,
    Task,
    TaskKind,
    WorldEvent,
)

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)
vec3 = st.tuples(finite, finite, finite)
ids = st.from_regex(r"[A-Za-z0-9_\-]{1,16}", fullmatch=True)
frames = st.integers(min_value=0, max_value=2**40)
times = st.floats(min_value=0, max_value=1e7, allow_nan=False)


@st.composite
def unit_quats(draw: st.DrawFn) -> tuple[float, float, float, float]:
    q = draw(st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: sum(v * v for v in q) > 0.01))
    n = math.sqrt(sum(v * v for v in q))
    return tuple(v / n for v in q)  # type: ignore[return-value]


MESSAGES = {
    DroneState: st.builds(DroneState, sender=st.just(WORLD), drone_id=ids, frame=frames,
                          sim_time=times, position=vec3, orientation=unit_quats(),
                          velocity=vec3, angular_velocity=vec3, failsafe=st.booleans()),
    RotorCommand: st.builds(RotorCommand, sender=ids, frame=frames,
                            rpm=st.tuples(*[st.floats(0, 1e5)] * 4)),
    AgentStatus: st.integers(0, 50).flatmap(lambda progress: st.builds(
        AgentStatus, sender=ids, frame=frames, sim_time=times,
        mode=st.sampled_from([m.value for m in AgentMode]), target=vec3, arrived=st.booleans(),
        detail=st.text(max_size=50), assignment=st.integers(0, 2**31), progress=st.just(progress),
        skipped=st.lists(st.integers(0, max(progress - 1, 0)), max_size=progress,
                         unique=True).map(tuple), replans=st.integers(0, 1000))),
    Task: st.integers(0, 20).flatmap(lambda n: st.builds(
        Task, sender=st.just(COORDINATOR), drone_id=ids, assignment=st.integers(1, 2**31),
        kind=st.just(TaskKind.SCAN.value), altitude=st.floats(0.5, 100),
        waypoints=st.just(np.linspace(0, 30, 2 * n).astype("<f4").tobytes()),
        cells=st.just(np.arange(n, dtype="<u4").tobytes()))),
    MissionStatus: st.lists(st.integers(0, 2), max_size=100).flatmap(
        lambda cells: st.lists(ids, max_size=4, unique=True).flatmap(
            lambda drones: st.integers(0, 5).flatmap(lambda found: st.builds(
                MissionStatus, sender=st.just(COORDINATOR), sim_time=times,
                phase=st.sampled_from([p.value for p in MissionPhase]),
                cells_total=st.just(len(cells)), cells_scanned=st.just(cells.count(1)),
                cells_unreachable=st.just(cells.count(2)), detail=st.text(max_size=50),
                cell_states=st.just(bytes(cells)), drones=st.just(tuple(drones)),
                drone_cells=st.just(tuple([0] * len(drones))), persons_found=st.just(found),
                persons_served=st.integers(0, found))))),
    PlannedPath: st.integers(0, 40).flatmap(lambda n: st.builds(
        PlannedPath, sender=ids, frame=frames, sim_time=times, assignment=st.integers(0, 2**31),
        altitude=st.floats(0, 100),
        points=st.just(np.linspace(0, 30, 2 * n).astype("<f4").tobytes()))),
    WorldEvent: st.builds(WorldEvent, sender=st.just(WORLD), frame=frames, sim_time=times,
                          kind=st.sampled_from([k.value for k in EventKind]), drone_id=ids,
                          detail=st.text(max_size=200)),
}
any_message = st.one_of(*MESSAGES.values())


@given(any_message)
def test_every_message_round_trips(msg: object) -> None:
    assert decode(type(msg), encode(msg)) == msg


@pytest.mark.parametrize("cls", list(MESSAGES))
@given(data=st.binary(max_size=300))
def test_random_bytes_raise_decode_error_only(cls: type, data: bytes) -> None:
    try:
        msg = decode(cls, data)
    except DecodeError:
        return  # the expected outcome; any other exception fails the test
    assert isinstance(msg, cls)


json_like = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**63), 2**63 - 1) | st.floats()
    | st.text(max_size=10) | st.binary(max_size=10),
    lambda inner: st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=8), inner,
                                                                 max_size=5),
    max_leaves=20)


def accepted_kinds(hint: object) -> set[type]:
    """The Python types a value of a field typed ``hint`` may have on the wire (a sequence as
    a tuple); a value of any other type is the wrong type for the field."""
    if hint is float:
        return {int, float}
    if hint in (int, bool, str, bytes):
        return {hint}  # type: ignore[arg-type]
    if typing.get_origin(hint) is tuple:
        return {tuple}
    args = typing.get_args(hint)
    if type(None) in args:
        return {type(None)}.union(*(accepted_kinds(a) for a in args if a is not type(None)))
    raise AssertionError(f"no kinds known for {hint!r}")


@given(msg=any_message, data=st.data())
def test_a_field_of_the_wrong_type_is_rejected(msg: object, data: st.DataObject) -> None:
    body = msgpack.unpackb(encode(msg))
    name = data.draw(st.sampled_from(sorted(k for k in body if k != "schema")))
    kinds = accepted_kinds(typing.get_type_hints(type(msg))[name])
    wrong = json_like.filter(lambda v: (tuple if type(v) is list else type(v)) not in kinds)
    body[name] = data.draw(wrong, label="junk")
    with pytest.raises(DecodeError, match=rf"{type(msg).__name__}\.{name}: expected"):
        decode(type(msg), msgpack.packb(body))


@given(msg=st.one_of(MESSAGES[DroneState], MESSAGES[AgentStatus]),
       bad=st.sampled_from([math.nan, math.inf, -math.inf]))
def test_non_finite_numbers_are_rejected(msg: object, bad: float) -> None:
    body = msgpack.unpackb(encode(msg))
    body["sim_time"] = bad
    with pytest.raises(DecodeError, match="not finite"):
        decode(type(msg), msgpack.packb(body))


@pytest.mark.parametrize("mutate, reason", [
    (lambda b: b.pop("frame"), "missing field 'frame'"),
    (lambda b: b.update(schema=99), "unknown schema version 99"),
    (lambda b: b.update(extra=1), "unknown fields"),
    (lambda b: b.update(rpm=[1.0, 2.0, 3.0]), "expected 4 items"),
    (lambda b: b.update(rpm=[1.0, 2.0, 3.0, -5.0]), "outside"),
    (lambda b: b.update(frame=-1), "frame -1 out of range"),
    (lambda b: b.update(frame=True), "expected an integer"),
    (lambda b: b.update(sender="no/slashes"), "not a valid id"),
])
def test_decode_error_gives_the_reason(mutate, reason: str) -> None:
    body = msgpack.unpackb(encode(RotorCommand("d1", 7, (1.0, 2.0, 3.0, 4.0))))
    mutate(body)
    with pytest.raises(DecodeError, match=reason):
        decode(RotorCommand, msgpack.packb(body))


REF = (1.0, 2.0, 3.0, 0.5, 0.0, 0.0, 0.1, 0.0, 0.0, 0.2)  # at (1, 2, 3) m, 0.5 m/s along x


@pytest.mark.parametrize("change, reason", [
    ({"reference": None, "ahead": [[2.0, 2.0, 3.0]]}, "a way ahead without a reference"),
    ({"ahead": [[1.0 + 30.0 * (k % 2), 2.0, 3.0] for k in range(1, 3)]}, "longer than 50"),
    ({"ahead": [[1.0, 2.0, 3.0]] * 65}, "more than 64"),
    ({"reference": [2e4, *REF[1:]]}, "reference position"),
    ({"reference": [*REF[:3], 60.0, *REF[4:]]}, "faster than 50"),
    ({"reference": [*REF[:6], 1e4, *REF[7:]]}, "reference acceleration"),
    ({"integral": [0.0, 2e3, 0.0]}, "integral"),
    ({"reference": [*REF[:9], math.nan]}, "RotorCommand.reference"),
])
def test_a_command_whose_reference_the_world_would_fly_badly_is_refused(change: dict,
                                                                         reason: str) -> None:
    good = RotorCommand("d1", 7, (1.0, 2.0, 3.0, 4.0), reference=REF, integral=(0.1, 0, 0),
                        ahead=((1.5, 2.0, 3.0), (1.5, 2.5, 3.0)))
    body = msgpack.unpackb(encode(good))
    assert decode(RotorCommand, msgpack.packb(body)) == good
    body.update(change)
    with pytest.raises(DecodeError, match=reason):
        decode(RotorCommand, msgpack.packb(body))


def test_a_non_unit_quaternion_is_rejected() -> None:
    msg = DroneState(WORLD, "d1", 0, 0.0, (0, 0, 0), (0, 0, 0, 1), (0, 0, 0), (0, 0, 0), False)
    body = msgpack.unpackb(encode(msg))
    body["orientation"] = [0.0, 0.0, 0.0, 2.0]
    with pytest.raises(DecodeError, match="unit quaternion"):
        decode(DroneState, msgpack.packb(body))


@given(st.tuples(*[st.one_of(st.integers(-10**6, 10**6), finite)] * 3),
       st.sampled_from([math.nan, math.inf, -math.inf, True, "1.0", None]), st.integers(0, 2))
def test_float_tuples_take_ints_as_floats_and_refuse_anything_else(
        position: tuple, bad: object, where: int) -> None:
    msg = DroneState(WORLD, "d1", 0, 0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0),
                     (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), False)
    body = msgpack.unpackb(encode(msg))
    body["position"] = list(position)
    got = decode(DroneState, msgpack.packb(body))
    assert got.position == tuple(float(v) for v in position)
    assert all(type(v) is float for v in got.position)
    body["position"][where] = bad
    with pytest.raises(DecodeError, match=r"DroneState\.position"):
        decode(DroneState, msgpack.packb(body))


def test_finite_floats_whose_sum_overflows_still_decode() -> None:
    msg = RotorCommand("d1", 1, (0.0, 0.0, 0.0, 0.0))
    body = msgpack.unpackb(encode(msg))
    body["rpm"] = [1e308, 1e308, 0.0, 0.0]  # out of range for rpm, but finite: check() says so
    with pytest.raises(DecodeError, match="outside"):
        decode(RotorCommand, msgpack.packb(body))
