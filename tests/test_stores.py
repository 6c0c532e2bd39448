"""What a recording keeps of its states (`its record --store`): every store opens in every ITS
reader, packed states hold their values to the packing's bounds, and the stores' sizes are
what they promise."""

import array
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

import its_msgs.msg
from its_analysis_node import Recording
from its_sim_node.errors import RecordingError
from its_sim_node.recording import bag, packing, stores
from its_sim_node.recording.info import info
from its_sim_node.recording.recorder import _converter
from its_sim_node.recording.resim import resim
from its_sim_node.ros import topics

N = 500
FRAMES = 6


def _state(frame: int, rng) -> its_msgs.msg.ExperimentState:
    state = its_msgs.msg.ExperimentState(experiment="sheet", frame=frame, session="s1")
    state.sim_time, state.time_step, state.cg_iterations = frame * 0.01, 0.005, 17
    state.drag_vertex, state.drag_target = 3, [0.1, 0.2, 0.3]
    state.constrained_vertices = array.array("I", [0, 7])
    state.constrained_dof_masks = array.array("B", [7, 4])
    state.parameters.membrane_stiffness = 1234.5
    grid = rng.uniform(-0.5, 0.5, (N, 3)) + [0.0, 0.0, 1.0]
    state.positions = array.array("f", grid.astype(np.float32).ravel())
    state.velocities = array.array("f", rng.normal(0, 0.3, 3 * N).astype(np.float32))
    # forces over six decades, as a sheet's bending forces beside its membrane forces
    force = rng.normal(0, 1, (3, N, 3)) * np.logspace(-6, 0, N)[None, :, None]
    for field, values in zip(stores.FORCE_FIELDS, force):
        setattr(state, field, array.array("f", values.astype(np.float32).ravel()))
    return state


def _record(path, store: str, states) -> None:
    convert = _converter(store)
    stored = stores.PACKED_TYPE if store == "packed" else stores.STATE_TYPE
    with bag.BagWriter(path) as writer:
        writer.metadata("its", {"store": store})
        topology = its_msgs.msg.MeshTopology(
            scene="stores", vertex_count=N, experiments=["sheet"], session="s1"
        )
        topology.rest_positions = array.array("f", np.zeros(3 * N, np.float32))
        topology.vertex_masses = array.array("f", np.full(N, 0.01, np.float32))
        latched = [bag.qos_dict(durability="transient_local")]
        t = writer.channel("/its/topology", "its_msgs/msg/MeshTopology", latched)
        writer.write(t, serialize_message(topology), log_time=1, publish_time=1)
        c = writer.channel("/its/experiments/sheet/state", stored, [])
        for i, state in enumerate(states):
            data = serialize_message(state)
            data = data if convert is None else convert(data)
            writer.write(c, data, log_time=10 + i, publish_time=10 + i)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The same six states recorded in each store: {store: (path, states)}."""
    rng = np.random.default_rng(5)
    states = [_state(f, rng) for f in range(FRAMES)]
    folder = tmp_path_factory.mktemp("stores")
    paths = {}
    for store in stores.STORES:
        paths[store] = folder / f"{store}.mcap"
        copies = [deserialize_message(serialize_message(s), type(s)) for s in states]
        _record(paths[store], store, copies)
    return paths, states


def _vectors(state, field) -> np.ndarray:
    return np.frombuffer(getattr(state, field), np.float32).reshape(-1, 3).astype(float)


def test_packed_states_keep_their_values_to_the_packing_bounds(recorded):
    paths, states = recorded
    records = [r for r in bag.read_records(paths["packed"]) if r.topic.endswith("/state")]
    assert [r.type_name for r in records] == [stores.PACKED_TYPE] * FRAMES
    for record, original in zip(records, states):
        state = record.decode(its_msgs.msg.ExperimentState)
        x, x0 = _vectors(state, "positions"), _vectors(original, "positions")
        box = x0.max(axis=0) - x0.min(axis=0)
        assert np.all(np.abs(x - x0) <= box / (2 * packing.POSITION_STEPS) * 1.0001 + 1e-7)
        for field in stores.HALF_FIELDS:
            v, v0 = _vectors(state, field), _vectors(original, field)
            largest = np.abs(v0).max()
            normal = np.abs(v0) >= largest * 2.0**-27  # float16's normal range, scaled
            assert np.all(np.abs(v - v0)[normal] <= 2.0**-11 * np.abs(v0)[normal] * 1.0001)
            assert np.all(np.abs(v - v0)[~normal] <= largest * 2.0**-27)
        # every other field as published
        assert state.frame == original.frame and state.cg_iterations == 17
        assert list(state.constrained_dof_masks) == [7, 4] and state.drag_vertex == 3
        assert state.parameters.membrane_stiffness == 1234.5 and state.session == "s1"


def test_a_packed_state_is_replayed_as_the_state_it_was_packed_from(recorded):
    paths, states = recorded
    record = next(r for r in bag.read_records(paths["packed"]) if r.topic.endswith("/state"))
    replayed = record.in_current_layout()
    assert replayed.type_name == stores.STATE_TYPE
    message = deserialize_message(replayed.data, its_msgs.msg.ExperimentState)
    assert len(message.positions) == 3 * N and len(message.total_force) == 3 * N


def test_each_store_opens_in_the_api_and_its_info_says_which(recorded):
    paths, states = recorded
    full = Recording(paths["full"])
    frames, forces = full.forces("sheet", "bending")
    assert list(frames) == list(range(FRAMES))
    assert np.array_equal(forces[2], _vectors(states[2], "bending_force").astype(np.float32))
    packed = Recording(paths["packed"])
    assert packed.store == "packed"
    _, x = packed.positions("sheet")
    _, x_full = full.positions("sheet")
    assert np.abs(x - x_full).max() < 1e-4
    lean = Recording(paths["no-forces"])
    _, v = lean.velocities("sheet")
    assert np.array_equal(v, full.velocities("sheet")[1])  # exact, as published
    with pytest.raises(RecordingError, match="--store no-forces.*its resim .* --to"):
        lean.forces("sheet")
    assert "store:      packed: every field" in info(paths["packed"])
    assert "store:      no-forces: positions and velocities" in info(paths["no-forces"])
    assert f"{FRAMES} of {FRAMES} states carry forces" in info(paths["full"])


def test_the_stores_sizes_are_as_promised(recorded):
    """Per vertex: 60 B every field, 24 B without forces, 30 B packed."""
    paths, _ = recorded
    sizes = {}
    for store, path in paths.items():
        records = [r for r in bag.read_records(path) if r.topic.endswith("/state")]
        sizes[store] = np.mean([len(r.data) for r in records]) / N
    assert 60 <= sizes["full"] < 62
    assert 24 <= sizes["no-forces"] < 26
    assert 30 <= sizes["packed"] < 32


def test_export_leaves_out_what_was_not_recorded(recorded, tmp_path):
    paths, _ = recorded
    its = [sys.executable, "-m", "its_analysis_node.app.cli"]
    out = tmp_path / "lean"
    subprocess.run(
        [*its, "export", str(paths["no-forces"]), "--to", str(out), "--format", "npz"],
        check=True,
        capture_output=True,
    )
    members = np.load(out / "vertices-sheet.npz").files
    assert sorted(members) == ["frames", "positions", "velocities"]


EARLIER = pathlib.Path(__file__).parent / "recordings" / "before_session.mcap"


def _stored(target, store: str):
    """The kept earlier recording written again as `its record --store` writes its states."""
    convert = _converter(store)
    with bag.BagWriter(target) as writer:
        profiles = bag.carry_over(EARLIER, writer, store=store)
        for record in bag.read_records(EARLIER):
            record = record.in_current_layout()
            data, type_name = record.data, record.type_name
            if topics.is_state(record.topic):
                data = convert(data) if convert else data
                type_name = stores.PACKED_TYPE if store == "packed" else type_name
            channel = writer.channel(record.topic, type_name, profiles.get(record.topic, []))
            writer.write(channel, data, log_time=record.log_time, publish_time=record.publish_time)
    return target


def test_a_packed_recording_resimulates_exactly(tmp_path):
    """Re-simulated positions packed as the recorded ones were: the same steps."""
    report = resim(_stored(tmp_path / "packed.mcap", "packed"))
    assert report.frames == 26 and not report.skipped and report.deviation == 0.0


def test_resim_writes_the_forces_a_recording_left_out(tmp_path):
    lean = _stored(tmp_path / "lean.mcap", "no-forces")
    again = tmp_path / "again.mcap"
    report = resim(lean, to=again)
    assert report.frames == 26 and not report.skipped and report.deviation == 0.0
    original, restored = Recording(EARLIER), Recording(again)
    assert restored.store == "full" and "store:      full" in info(again)
    for experiment in original.experiments:
        for kind in ("membrane", "bending", "total"):
            frames, recorded = original.forces(experiment, kind)
            published = ~np.isnan(recorded).any(axis=(1, 2))  # frame 0 was sent without
            frames_again, recomputed = restored.forces(experiment, kind)
            assert list(frames_again) == list(frames) and published.sum() == 7
            assert not np.isnan(recomputed).any()
            assert np.array_equal(recomputed[published], recorded[published]), kind
    # everything else as recorded: the scene, the interactions
    assert bag.attachments(again) == bag.attachments(EARLIER)
    assert len(restored.interactions()) == len(original.interactions())


def test_resim_refuses_to_write_over_its_recording(tmp_path):
    lean = _stored(tmp_path / "lean.mcap", "no-forces")
    with pytest.raises(RecordingError, match="is the recording being re-simulated"):
        resim(lean, to=lean)
    assert not list(tmp_path.glob(".*partial"))
