"""The mission in Foxglove, end to end, on ``small_run`` (whose live view ``small_view``
listened to from start to end): the live view's scene against the states on the bus (as the
recording kept them), ``foxglove.mcap`` read back with the ``mcap`` package, and
``mission.mp4``."""

from __future__ import annotations

import json
import re
from collections import Counter, defaultdict

import imageio_ffmpeg
import jsonschema
import numpy as np
import pytest
from mcap.decoder import DecoderFactory as McapDecoderFactory
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from common.codec import decode
from common.keys import Keys
from common.messages import DroneState, MissionStatus, PlannedPath
from coordinator.recording import read_recording
from scripts.analysis.mission_log import mission_config
from scripts.view3d.draw import CELL_RGBA
from scripts.view3d.publish import SCENE_TOPICS, TF_TOPIC

pytestmark = pytest.mark.slow

JSON_TOPICS = ("/mission/status", "/mission/events", "/drones")
SCHEMAS = {"foxglove.SceneUpdate", "foxglove.FrameTransforms", "sar.MissionStatus",
           "sar.Event", "sar.Drones"}


def ns_of(stamp) -> int:
    return stamp.seconds * 1_000_000_000 + stamp.nanos


def bus_states(run_dir):
    """Per drone: sim time [ns] -> position of every state the world put on the bus (the
    recorder kept them all); and the mission's control frame [ns]."""
    recording = read_recording(run_dir / "recording.mcap")
    cfg = mission_config(recording)
    keys = Keys(cfg.name)
    out: dict[str, dict[int, tuple]] = defaultdict(dict)
    statuses = []
    for m in recording.messages:
        if m.key == keys.mission_status:
            statuses.append(decode(MissionStatus, m.payload))
        elif (drone := keys.drone_id_of(m.key)) and m.key == keys.drone_state(drone):
            s = decode(DroneState, m.payload)
            out[drone][round(s.sim_time * 1e9)] = s.position
    return cfg, out, statuses, round(1e9 / cfg.sim.frame_hz)


def matches(poses, states, frame_ns: int) -> tuple[int, int]:
    """(poses matched, poses) where a pose (drone, t [ns], position) matches a state of that
    drone within one frame of t at the same position."""
    table = {d: (np.array(sorted(s)), np.array([s[t] for t in sorted(s)])) for d, s in
             states.items()}
    hits = 0
    for drone, t, position in poses:
        times, positions = table[drone]
        lo = np.searchsorted(times, t - frame_ns, side="left")
        hi = np.searchsorted(times, t + frame_ns, side="right")
        hits += bool(np.any(np.all(np.abs(positions[lo:hi] - position) <= 1e-9, axis=1)))
    return hits, len(poses)


def drone_poses(messages):
    """(drone, t [ns], position) of every drone entity in ``messages`` (SceneUpdates)."""
    out = []
    for m in messages:
        for e in m.entities:
            p = e.cubes[0].pose.position
            out.append((e.id, ns_of(e.timestamp), (p.x, p.y, p.z)))
    return out


def test_the_live_view_shows_the_drones_where_the_bus_says_they_are(small_run, small_view
                                                                    ) -> None:
    run_dir, proc = small_run
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert small_view.error is None, small_view.error
    topics = {ch["topic"]: ch for ch in small_view.channels.values()}
    assert set(topics) == {*SCENE_TOPICS, TF_TOPIC, *JSON_TOPICS}
    assert {ch["schemaName"] for ch in topics.values()} == SCHEMAS
    cfg, states, statuses, frame_ns = bus_states(run_dir)
    scene = [m.message for m in small_view.topic("/scene/drones")]
    poses = drone_poses(scene)
    hits, total = matches(poses, states, frame_ns)
    assert total > 0 and hits == total
    seen = Counter(d for d, _, _ in poses)
    flown_s = max(max(s) for s in states.values()) / 1e9
    assert set(seen) == set(cfg.all_drone_ids)
    assert all(n >= 0.8 * flown_s / 0.1 for n in seen.values()), seen  # 10 Hz of sim time
    # the transforms say the same as the bodies
    tf = [(t.child_frame_id, ns_of(t.timestamp), (t.translation.x, t.translation.y,
                                                   t.translation.z))
          for m in small_view.topic(TF_TOPIC) for t in m.message.transforms]
    assert matches(tf, states, frame_ns) == (len(tf), len(tf)) and len(tf) == total
    # the cells as the coordinator's status has them: the last status, and its tiles
    last = small_view.topic("/mission/status")[-1].message
    assert last["cell_states"] == statuses[-1].cell_array.tolist()
    assert last["cells_scanned"] == statuses[-1].cells_scanned > 0
    tiles = small_view.topic("/scene/cells")[-1].message.entities[0].cubes
    shades = [(round(c.color.g, 2), round(c.color.a, 2)) for c in tiles]
    assert shades == [(CELL_RGBA[s][1], CELL_RGBA[s][3]) for s in last["cell_states"]]


class JsonDecoders(McapDecoderFactory):
    """Decodes JSON channels, after checking each message against its channel's schema."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding != "json" or schema is None or schema.encoding != "jsonschema":
            return None
        spec = json.loads(schema.data)

        def decode_json(data: bytes):
            body = json.loads(data)
            jsonschema.validate(body, spec)
            return body
        return decode_json


def test_foxglove_mcap_holds_the_scene_in_foxglove_schemas(small_run) -> None:
    run_dir, proc = small_run
    said = re.search(r"(\d+) Foxglove messages on (\d+) topics", proc.stdout)
    assert said, proc.stdout[-2000:]
    counts: Counter[str] = Counter()
    poses = []
    with (run_dir / "foxglove.mcap").open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), JsonDecoders()])
        summary = reader.get_summary()
        assert summary is not None
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            assert schema.name in SCHEMAS
            assert (schema.encoding, channel.message_encoding) in (
                ("protobuf", "protobuf"), ("jsonschema", "json")), schema.name
        for _, channel, _, decoded in reader.iter_decoded_messages():  # each one decodes
            counts[channel.topic] += 1
            if channel.topic == "/scene/drones":
                poses += drone_poses([decoded])
    assert sum(counts.values()) == int(said[1]) and len(counts) == int(said[2])
    assert set(counts) == {*SCENE_TOPICS, TF_TOPIC, *JSON_TOPICS}
    cfg, states, _, frame_ns = bus_states(run_dir)
    hits, total = matches(poses, states, frame_ns)
    assert total > 0 and hits == total
    for drone in cfg.all_drone_ids:  # each drone's whole trajectory is in the scene
        times = sorted(t for d, t, _ in poses if d == drone)
        assert times[0] - min(states[drone]) <= 1e8 and max(states[drone]) - times[-1] <= 1e8
        assert np.max(np.diff(times)) <= 1e8 + frame_ns + 1  # every 0.1 s of sim time


def test_the_rescue_path_shown_is_the_one_the_rescue_drone_planned(small_run, small_view
                                                                   ) -> None:
    run_dir, _ = small_run
    recording = read_recording(run_dir / "recording.mcap")
    keys = Keys(mission_config(recording).name)
    plans = [decode(PlannedPath, m.payload) for m in recording.messages
             if m.key == keys.drone_path("r1")]
    assert plans, "the rescue drone planned no path"
    rescue = [m.message for m in small_view.topic("/scene/rescue")]
    assert rescue
    strips = [np.array([(p.x, p.y) for p in line.points])  # type 0: a line strip
              for line in rescue[-1].entities[0].lines if line.type == 0]
    assert any(len(points) == len(plan.point_array)
               and np.allclose(points, plan.point_array, atol=1e-6)
               for points in strips for plan in plans)


def test_mission_mp4_animates_the_mission(small_run) -> None:
    run_dir, proc = small_run
    said = re.search(r"(\d+) frames \(([\d.]+)x\) in (\S+mission\.mp4)", proc.stdout)
    assert said, proc.stdout[-2000:]
    path = run_dir / "mission.mp4"
    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    assert frames == int(said[1]) > 10
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    assert tuple(meta["size"]) == (720, 720)
    images = list(reader)
    assert len(images) == frames
    first, last = (np.frombuffer(images[k], np.uint8) for k in (0, -1))
    assert np.mean(first != last) > 0.01  # the map grew, the cells turned, the drones moved
