"""run.mcap: every message decodes with mcap-ros2-support and says what timeseries.csv says."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.writer import Writer as Ros2Writer
from numpy.testing import assert_allclose
from scipy.spatial.transform import Rotation

from skyflock.comms.ros2_views import MODE_COLOURS, RING_SEGMENTS, body_velocity, quaternion_xyzw
from skyflock.control.modes import Mode
from skyflock.metrics.ros_schemas import TYPES as SCHEMA_TYPES
from skyflock.metrics.ros_schemas import dependencies, msg_text, schema_text

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing (but the tests marked serial)

CMD = [sys.executable, "-m", "skyflock"]
TYPES = {"nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseStamped", "std_msgs/msg/Float64",
         "visualization_msgs/msg/MarkerArray", "rcl_interfaces/msg/Log"}
# 2.5 s at 100 Hz (251 samples), the leader silent from 0.5 s to 1.2 s: the followers hold
RUN = ["duration=2.5", "faults.leader_silent=[0.5, 1.2]"]


def cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=timeout)


def read(path: Path) -> tuple[dict[str, list], dict]:
    """Every message of ``path`` decoded, by topic: (log time [ns], schema, raw bytes,
    message); and the file's summary."""
    topics: dict[str, list] = defaultdict(list)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, msg, decoded in reader.iter_decoded_messages():
            topics[channel.topic].append((msg.log_time, schema, msg.data, decoded))
    return topics, summary


@pytest.fixture(scope="module", params=[100, 10], ids=["mcap_rate=record_rate", "10Hz"])
def run_out(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The run at output.mcap_rate = the record rate (every record), and at the default 10 Hz
    (every tenth record)."""
    out = tmp_path_factory.mktemp("mcap") / "o"
    sets = [a for o in [*RUN, f"output.mcap_rate={request.param}"] for a in ("--set", o)]
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", *sets)
    assert p.returncode == 0, p.stderr
    return out


def csv_of(out: Path) -> np.ndarray:
    return np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)


def every_of(out: Path) -> int:
    """Records from one per-vehicle message of ``out``'s run.mcap to the next."""
    o = json.loads((out / "metrics.json").read_text())["scenario"]["output"]
    return round(o["record_rate"] / o["mcap_rate"])


def sampled(out: Path) -> np.ndarray:
    """The rows of timeseries.csv at the times run.mcap's per-vehicle topics have."""
    rows = csv_of(out)
    n = int(rows["vehicle"].max()) + 1
    return rows.reshape(-1, n)[::every_of(out)].reshape(-1)


def test_every_message_decodes_and_the_counts_match_the_csv(run_out: Path) -> None:
    """Each vehicle's odometry, pose and metrics: one message per timeseries.csv row at
    output.mcap_rate; the markers at 10 Hz; every message of every schema decodes; the
    summary counts them all."""
    topics, summary = read(run_out / "run.mcap")
    rows = sampled(run_out)
    n = int(rows["vehicle"].max()) + 1
    samples = len(rows) // n
    assert samples == {1: 251, 10: 26}[every_of(run_out)]  # 2.5 s at 100 Hz or 10 Hz
    for k in range(n):
        names = ["odom", "pose", "prediction_error", "lyapunov_v"] + (["radius_error"] if k
                                                                       else [])
        for name in names:
            assert len(topics[f"/skyflock/uav_{k}/{name}"]) == samples, name
    assert len(topics["/skyflock/separation"]) == len(topics["/skyflock/reference"]) == samples
    assert len(topics["/skyflock/markers"]) == 26  # every tenth sample, t = 0 ... 2.5 s
    assert {m[1].name for msgs in topics.values() for m in msgs} == TYPES
    assert summary.statistics.message_count == sum(len(m) for m in topics.values())
    # the age of the leader data: 0 while the leader talks, growing while it is silent
    for k in range(1, n):
        age = topics[f"/skyflock/uav_{k}/leader_sample_age"]
        assert len(age) == samples
        t = np.array([m[0] * 1e-9 for m in age])
        a = np.array([m[3].data for m in age])
        assert np.all(a[t < 0.5 - 1e-9] == 0.0)
        silent = (t >= 0.6) & (t <= 1.1)
        assert np.count_nonzero(silent) >= 5
        assert np.all(np.abs(a[silent] - (t[silent] - 0.5)) <= 0.011)
    meta = json.loads((run_out / "metrics.json").read_text())
    assert meta["exit_status"] == "completed"


def test_odometry_and_pose_say_what_the_csv_says(run_out: Path) -> None:
    """Position, attitude (quaternion x y z w of roll, pitch, yaw ZYX), body-frame velocity
    and rates, and the stamps, per vehicle and sample, to the CSV's nine digits."""
    topics, _ = read(run_out / "run.mcap")
    rows = sampled(run_out)
    for k in range(int(rows["vehicle"].max()) + 1):
        r = rows[rows["vehicle"] == k]
        odom = [m[3] for m in topics[f"/skyflock/uav_{k}/odom"]]
        pose = [m[3] for m in topics[f"/skyflock/uav_{k}/pose"]]
        stamps = np.array([o.header.stamp.sec + 1e-9 * o.header.stamp.nanosec for o in odom])
        assert_allclose(stamps, r["t"], atol=5e-5)
        assert_allclose([m[0] * 1e-9 for m in topics[f"/skyflock/uav_{k}/odom"]], stamps,
                        atol=1e-9)
        assert {o.header.frame_id for o in odom} == {"world"}
        assert {o.child_frame_id for o in odom} == {f"skyflock/uav_{k}"}
        p = np.array([[o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z]
                      for o in odom])
        assert_allclose(p, np.column_stack((r["x"], r["y"], r["z"])), rtol=1e-8, atol=1e-12)
        q = np.array([[o.pose.pose.orientation.x, o.pose.pose.orientation.y,
                       o.pose.pose.orientation.z, o.pose.pose.orientation.w] for o in odom])
        rot = Rotation.from_euler("ZYX", np.column_stack((r["yaw"], r["pitch"], r["roll"])))
        expected = rot.as_quat()  # x, y, z, w
        sign = np.sign(np.sum(q * expected, axis=1))[:, None]
        assert_allclose(q, sign * expected, atol=1e-8)
        v_world = np.column_stack((r["vx"], r["vy"], r["vz"]))
        lin = np.array([[o.twist.twist.linear.x, o.twist.twist.linear.y, o.twist.twist.linear.z]
                        for o in odom])
        assert_allclose(lin, rot.inv().apply(v_world), atol=1e-7)
        ang = np.array([[o.twist.twist.angular.x, o.twist.twist.angular.y,
                         o.twist.twist.angular.z] for o in odom])
        assert_allclose(ang, np.column_stack((r["p"], r["q"], r["r"])), rtol=1e-8, atol=1e-12)
        pp = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for m in pose])
        assert_allclose(pp, p, rtol=0, atol=0)
        assert ([(m.header.stamp.sec, m.header.stamp.nanosec) for m in pose]
                == [(o.header.stamp.sec, o.header.stamp.nanosec) for o in odom])


def test_metric_series_say_what_the_csv_says(run_out: Path) -> None:
    """radius_error, prediction_error and lyapunov_v per vehicle: the CSV's values."""
    topics, _ = read(run_out / "run.mcap")
    rows = sampled(run_out)
    for k in range(int(rows["vehicle"].max()) + 1):
        r = rows[rows["vehicle"] == k]
        for topic, column in (("prediction_error", "prediction_error"),
                              ("lyapunov_v", "lyapunov_V"), ("radius_error", "radius_error")):
            if k == 0 and topic == "radius_error":
                continue
            got = [m[3].data for m in topics[f"/skyflock/uav_{k}/{topic}"]]
            assert_allclose(got, r[column], rtol=1e-8, atol=1e-12, err_msg=f"{k} {topic}")
    ref = topics["/skyflock/reference"]
    leader = rows[rows["vehicle"] == 0]
    assert_allclose([[m[3].pose.position.x, m[3].pose.position.y, m[3].pose.position.z]
                     for m in ref], np.column_stack((leader["ref_x"], leader["ref_y"],
                                                     leader["ref_z"])), rtol=1e-8, atol=1e-12)


def test_rosout_has_each_failsafe_entry_and_exit_of_the_csv(run_out: Path) -> None:
    """Every mode change in timeseries.csv is one /rosout entry at its time, failsafe
    entered (WARN) and left (INFO); the first and last entries say what ran and how it ended."""
    topics, _ = read(run_out / "run.mcap")
    rows = csv_of(run_out)
    expected = set()
    for k in range(int(rows["vehicle"].max()) + 1):
        r = rows[rows["vehicle"] == k]
        for i in np.flatnonzero(np.diff(r["mode"])) + 1:
            was, now = Mode(int(r["mode"][i - 1])), Mode(int(r["mode"][i]))
            what = "entered" if now in (Mode.HOLD, Mode.LAND) else "left"
            expected.add((round(float(r["t"][i]), 4), f"skyflock.uav_{k}",
                          f"uav_{k}: failsafe {what}: {was.name} -> {now.name}"))
    assert len(expected) >= 6  # three followers, in and out
    logs = [m[3] for m in topics["/rosout"]]
    got = {(round(x.stamp.sec + 1e-9 * x.stamp.nanosec, 4), x.name, x.msg) for x in logs
           if x.name != "skyflock"}
    assert got == expected
    levels = {x.msg.split(": ", 2)[1].split(":")[0]: x.level for x in logs if "failsafe" in x.msg}
    assert levels == {"failsafe entered": 30, "failsafe left": 20}
    assert logs[0].msg.startswith("scenario paper-fig3: 4 vehicles")
    assert logs[-1].msg == "run ended: completed" and logs[-1].level == 20


def test_markers_are_the_vehicles_coloured_by_mode_and_the_ring(run_out: Path) -> None:
    """A sphere per vehicle where the CSV has it, in its mode's colour; the ring of
    formation.radius around the leader at the followers' altitude."""
    topics, _ = read(run_out / "run.mcap")
    rows = csv_of(run_out)
    n = int(rows["vehicle"].max()) + 1
    table = rows.reshape(-1, n)
    formation = json.loads((run_out / "metrics.json").read_text())["scenario"]["formation"]
    radius, offset = formation["radius"], formation["altitude_offset"]
    for t_ns, _, _, arr in topics["/skyflock/markers"]:
        i = round(t_ns * 1e-9 * 100)
        spheres = [m for m in arr.markers if m.ns == "vehicles"]
        assert [m.id for m in spheres] == list(range(n))
        for m in spheres:
            row = table[i, m.id]
            assert_allclose([m.pose.position.x, m.pose.position.y, m.pose.position.z],
                            [row["x"], row["y"], row["z"]], rtol=1e-8, atol=1e-12)
            colour = (m.color.r, m.color.g, m.color.b, m.color.a)
            assert_allclose(colour, MODE_COLOURS[int(row["mode"])], rtol=1e-6)
            assert m.type == 2 and m.header.frame_id == "world"
        (ring,) = [m for m in arr.markers if m.ns == "ring"]
        assert ring.type == 4 and len(ring.points) == RING_SEGMENTS + 1
        leader = table[i, 0]
        d = [math.hypot(p.x - leader["x"], p.y - leader["y"]) for p in ring.points]
        assert_allclose(d, radius, rtol=1e-7)
        follower_z = leader["z"] + offset
        assert_allclose([p.z for p in ring.points], follower_z, rtol=1e-8)
        assert (ring.pose.position.x, ring.pose.position.y, ring.pose.position.z) == (0, 0, 0)


def reencoded(path: Path) -> tuple[list, list]:
    """Every message of ``path`` as (topic, log time, bytes), and the same messages decoded
    and encoded again by mcap-ros2-support's writer."""
    topics, _ = read(path)
    buf = io.BytesIO()
    w = Ros2Writer(buf)
    schemas = {t: w.register_msgdef(t, schema_text(t)) for t in TYPES}
    ours = []
    for topic, msgs in topics.items():
        for log_time, schema, data, decoded in msgs:
            w.write_message(topic, schemas[schema.name], decoded, log_time=log_time)
            ours.append((topic, log_time, data))
    w.finish()
    buf.seek(0)
    theirs = [(c.topic, m.log_time, m.data) for _, c, m in make_reader(buf).iter_messages()]
    return sorted(ours), sorted(theirs)


def test_our_bytes_are_mcap_ros2_supports_bytes(run_out: Path) -> None:
    """Every message, decoded and encoded again by mcap-ros2-support's writer, gives the
    bytes run.mcap holds: the NumPy records and struct packing write plain CDR."""
    ours, theirs = reencoded(run_out / "run.mcap")
    assert len(ours) > 5000 // every_of(run_out)
    assert theirs == ours


@pytest.mark.parametrize(("cid", "schema", "topic"), [
    (1, 1, "/skyflock/uav_0/odom"), (608, 3, "/skyflock/uav_100/leader_sample_age"),
    (65535, 5, "/rosout")])
def test_packed_channel_records_are_mcaps_own(cid: int, schema: int, topic: str) -> None:
    """The Channel records packed with struct are the bytes mcap's Channel class writes."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel

    from skyflock.metrics.mcap_container import channel_record

    b = RecordBuilder()
    Channel(id=cid, topic=topic, message_encoding="cdr", metadata={}, schema_id=schema).write(b)
    assert channel_record(cid, schema, topic, "cdr") == b.end()


@pytest.mark.parametrize("entries", [0, 1, 608])
def test_packed_chunk_indexes_and_statistics_are_mcaps_own(entries: int) -> None:
    """The Chunk Index and Statistics records packed with struct and NumPy are the bytes
    mcap's classes write, for maps of none, one and 608 channels."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import ChunkIndex, Statistics

    from skyflock.metrics.mcap_container import chunk_index_record, statistics_record

    rng = np.random.default_rng(entries)
    m = {int(k): int(rng.integers(0, 2**63)) for k in rng.permutation(65535)[:entries] + 1}
    c = ChunkIndex(message_start_time=3, message_end_time=2**63 + 5, chunk_start_offset=77,
                   chunk_length=12345, message_index_offsets=m, message_index_length=999,
                   compression="zstd", compressed_size=4321, uncompressed_size=2**40)
    s = Statistics(message_count=61309, schema_count=5, channel_count=608, attachment_count=0,
                   metadata_count=1, chunk_count=2, message_start_time=0,
                   message_end_time=10**10, channel_message_counts=m)
    for record, ours in ((c, chunk_index_record(c)), (s, statistics_record(s))):
        b = RecordBuilder()
        record.write(b)
        assert ours == b.end()


def test_vehicle_names_of_two_and_three_digits_have_the_encoders_bytes(tmp_path: Path) -> None:
    """uav_0 ... uav_100 share an odometry layout by the padding after the name: still the
    encoder's bytes, each name its own."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "followers=100",
            "--set", "formation.radius=40", "--set", "initial.radius=55", "--set",
            "duration=0.05", "--set", "output.timeseries='csv'", "--set", "output.mcap_rate=100")
    assert p.returncode == 0, p.stderr
    ours, theirs = reencoded(out / "run.mcap")
    assert theirs == ours
    topics, _ = read(out / "run.mcap")
    for k in (9, 10, 99, 100):
        assert ({m[3].child_frame_id for m in topics[f"/skyflock/uav_{k}/odom"]}
                == {f"skyflock/uav_{k}"})


@pytest.mark.parametrize(("scenario", "sets", "formation"), [
    ("wedge-line", [], set()), ("paper-fig3", ["formation.plane='3d'"], {2}),
])
def test_markers_without_the_ring_have_the_encoders_bytes(tmp_path: Path, scenario: str,
                                                          sets: list[str],
                                                          formation: set) -> None:
    """The wedge draws no formation (the spheres end the array), the 3D ring a see-through
    sphere: the encoder's bytes either way."""
    out = tmp_path / "o"
    p = cli("run", scenario, "--out", str(out), "--no-plots", "--set", "duration=0.5",
            *[a for o in sets for a in ("--set", o)])
    assert p.returncode == 0, p.stderr
    ours, theirs = reencoded(out / "run.mcap")
    assert theirs == ours
    topics, _ = read(out / "run.mcap")
    arrays = [m[3] for m in topics["/skyflock/markers"]]
    assert len(arrays) == 6
    assert all({m.type for m in a.markers if m.ns == "ring"} == formation for a in arrays)


@pytest.mark.parametrize(("setting", "files"), [
    (["output.mcap=false"], {"metrics.json", "timeseries.csv"}),
    (["output.timeseries='parquet'"], {"metrics.json", "timeseries.parquet", "run.mcap"}),
    (["output.timeseries='none'"], {"metrics.json"}),
    (["output.timeseries='none'", "output.mcap=true"], {"metrics.json"}),
])
def test_settings_that_write_no_mcap(tmp_path: Path, setting: list[str], files: set) -> None:
    """output.mcap = false skips run.mcap; it comes beside timeseries.parquet too;
    output.timeseries = "none" writes no per-sample file at all."""
    out = tmp_path / "o"
    sets = [a for o in setting for a in ("--set", o)]
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=0.5", *sets)
    assert p.returncode == 0, p.stderr
    assert {f.name for f in out.iterdir()} == files


@pytest.mark.parametrize(("setting", "says"), [
    (["output.mcap_rate=30"], "output.mcap_rate: must divide output.record_rate (100 Hz) "
                              "(25 Hz and 50 Hz do) (got 30)"),
    (["output.mcap_rate=0"], "output.mcap_rate: must be"),
    (["output.mcap=false", "output.mcap_rate=20"],
     "output.mcap_rate: does nothing with output.mcap = false (no run.mcap); remove it"),
    (["output.timeseries='none'", "output.mcap_rate=20"],
     "output.mcap_rate: does nothing with output.timeseries = 'none' (no run.mcap); remove it"),
])
def test_a_bad_or_idle_mcap_rate_is_one_line(tmp_path: Path, setting: list[str],
                                             says: str) -> None:
    """output.mcap_rate divides output.record_rate and needs a run.mcap: else one line naming
    the field, exit 2, nothing run."""
    sets = [a for o in setting for a in ("--set", o)]
    p = cli("run", "paper-fig3", "--out", str(tmp_path / "o"), *sets)
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert says in p.stderr
    assert not (tmp_path / "o").exists()


def test_the_default_mcap_rate_follows_a_slower_record_rate(tmp_path: Path) -> None:
    """With output.record_rate below 10 Hz run.mcap has every record (the default 10 Hz is at
    most the record rate), and the metadata says the rate written."""
    out = tmp_path / "o"
    p = cli("run", "paper-fig3", "--out", str(out), "--no-plots", "--set", "duration=2",
            "--set", "output.record_rate=5")
    assert p.returncode == 0, p.stderr
    topics, _ = read(out / "run.mcap")
    assert len(topics["/skyflock/uav_1/odom"]) == len(topics["/skyflock/markers"]) == 11
    with open(out / "run.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["skyflock"]["mcap_rate_hz"] == "5"


def test_a_bad_output_mcap_is_one_line(tmp_path: Path) -> None:
    """output.mcap takes true or false: anything else is one line, exit 2, nothing run."""
    p = cli("run", "paper-fig3", "--out", str(tmp_path / "o"), "--set", "output.mcap='yes'")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
    assert "output.mcap: must be true or false" in p.stderr
    assert not (tmp_path / "o" / "run.mcap").exists()


@pytest.mark.serial
@pytest.mark.slow
def test_launch_writes_run_mcap_on_the_agents_clocks(tmp_path: Path) -> None:
    """skyflock launch (4 processes, 2 s): run.mcap has each vehicle's records at its own
    wall clock after the common start, and each follower's leader-sample age."""
    out = tmp_path / "o"
    p = cli("launch", "paper-fig6", "--out", str(out), "--no-plots", "--set", "duration=2",
            timeout=240)
    assert p.returncode == 0, p.stdout + p.stderr
    start = json.loads((out / "launch.json").read_text())["start_at"]
    topics, summary = read(out / "run.mcap")
    rows = csv_of(out)
    n = int(rows["vehicle"].max()) + 1
    assert n == 4 and len(rows) // n >= 150
    with open(out / "run.mcap", "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["skyflock"]["time"] == "wall"
    every = every_of(out)
    assert every == 10  # the default 10 Hz of the 100 Hz records
    for k in range(n):
        full = rows[rows["vehicle"] == k]
        r = full[::every]
        odom = topics[f"/skyflock/uav_{k}/odom"]
        assert len(odom) == len(r)
        wall = np.array([m[0] * 1e-9 for m in odom])
        assert np.all(np.abs(wall - (start + r["t"])) < 0.5)
        assert_allclose([m[3].pose.pose.position.x for m in odom], r["x"], rtol=1e-8,
                        atol=1e-12)
        if k:
            # what the agent recorded (its stamps against its clock: may be a little < 0)
            ages = [m[3].data for m in topics[f"/skyflock/uav_{k}/leader_sample_age"]]
            with np.load(out / "agents" / f"vehicle-{k}.npz") as z:
                recorded = z["leader_age"][:len(full)][::every]
            assert_allclose(ages, recorded[np.isfinite(recorded)], rtol=0, atol=0)
            assert len(ages) >= len(r) - 1 and max(np.abs(ages)) < 0.5
    assert {m[1].name for msgs in topics.values() for m in msgs} == TYPES
    assert summary.statistics.message_count == sum(len(m) for m in topics.values())


def test_quaternion_and_body_velocity_match_scipy() -> None:
    """Euler ZYX -> quaternion (x, y, z, w) and world -> body velocity, against SciPy."""
    rng = np.random.default_rng(3)
    euler = rng.uniform(-np.pi, np.pi, (500, 3)) * np.array([1.0, 0.49, 1.0])
    v = rng.normal(size=(500, 3))
    rot = Rotation.from_euler("ZYX", euler[:, ::-1])
    q = quaternion_xyzw(euler)
    sign = np.sign(np.sum(q * rot.as_quat(), axis=1))[:, None]
    assert_allclose(q, sign * rot.as_quat(), atol=1e-12)
    assert_allclose(body_velocity(euler, v), rot.inv().apply(v), atol=1e-12)


def test_each_schema_names_every_type_it_uses_once() -> None:
    """A schema holds its own definition and each nested type's, once, after its MSG: line."""
    for name in SCHEMA_TYPES:
        text = schema_text(name)
        for dep in dependencies(name):
            assert text.count(f"\nMSG: {dep}\n") == 1
        assert text.count("MSG: ") == len(dependencies(name))
    assert dependencies("nav_msgs/Odometry") == [
        "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance",
        "geometry_msgs/Pose", "geometry_msgs/Point", "geometry_msgs/Quaternion",
        "geometry_msgs/TwistWithCovariance", "geometry_msgs/Twist", "geometry_msgs/Vector3"]


@pytest.mark.serial
@pytest.mark.slow
def test_a_restarted_agent_has_a_gap_and_its_lives_on_rosout(tmp_path: Path) -> None:
    """A follower killed at 6 s and started again at 8 s: run.mcap has its records of both
    lives (the first up to its last checkpoint) and none between, /rosout says so and names
    the actions; every message still has the encoder's bytes."""
    from skyflock.distributed.launch import Action, launch
    from skyflock.outputs import write_outputs
    from skyflock.scenarios import load

    # time for the new process to come up; every record in run.mcap
    ov = ["duration=20", "output.record_rate=20", "output.mcap_rate=20"]
    out = tmp_path / "rs"
    res = launch(load("paper-fig6", ov, mode="distributed"), "paper-fig6", ov, out,
                 actions=[Action(6.0, 2, "kill"), Action(8.0, 2, "start")])
    write_outputs(res, out, plots=False)
    alive = np.isfinite(res.states[:, 2, 0])
    assert res.exit_status == "completed", res.exit_status
    assert 40 <= np.count_nonzero(~alive) <= 300  # no record for 2 to 15 s at 20 Hz
    topics, _ = read(out / "run.mcap")
    rows = csv_of(out)
    for name in ("odom", "pose", "radius_error"):
        assert len(topics[f"/skyflock/uav_2/{name}"]) == np.count_nonzero(alive)
    assert len(topics["/skyflock/uav_1/odom"]) == len(res.times)
    odom_t = [round(m[3].header.stamp.sec + 1e-9 * m[3].header.stamp.nanosec, 3)
              for m in topics["/skyflock/uav_2/odom"]]
    assert sorted(odom_t) == odom_t
    x = [m[3].pose.pose.position.x for m in topics["/skyflock/uav_2/odom"]]
    r = rows[rows["vehicle"] == 2]
    assert_allclose(x, r["x"][np.isfinite(r["x"])], rtol=1e-8, atol=1e-12)
    texts = [m[3].msg for m in topics["/rosout"]]
    assert "uav_2: no record from here on (its process is not running)" in texts
    assert any(t.startswith("uav_2: recording again") for t in texts)
    assert any(t.startswith("uav_2: process killed at t=6") for t in texts)
    assert any(t.startswith("uav_2: process started") for t in texts)
    ours, theirs = reencoded(out / "run.mcap")
    assert theirs == ours


# ROS 2 Jazzy's .msg texts (comments left out): the oracle of ros_schemas' definitions
ROS_MSG: dict[str, str] = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "std_msgs/Float64": "float64 data\n",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose\n",
    "nav_msgs/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    ),
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
        "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
        "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
        "int32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\n"
        "geometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\n"
        "string texture_resource\nsensor_msgs/CompressedImage texture\n"
        "UVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
        "MeshFile mesh_file\nbool mesh_use_embedded_materials\n"
    ),
    "visualization_msgs/MarkerArray": "Marker[] markers\n",
    "rcl_interfaces/Log": (
        "uint8 DEBUG=10\nuint8 INFO=20\nuint8 WARN=30\nuint8 ERROR=40\nuint8 FATAL=50\n"
        "builtin_interfaces/Time stamp\nuint8 level\nstring name\nstring msg\nstring file\n"
        "string function\nuint32 line\n"
    ),
}


def _lines(name: str, text: str) -> list[tuple[str, ...]]:
    """A .msg text's constants and fields: nested types named in full, no default values."""
    out = []
    for line in text.splitlines():
        kind, rest = line.split(maxsplit=1)
        base = kind.split("[")[0]
        if base[0].isupper():  # a type of the same package
            kind = f"{name.split('/')[0]}/{kind}"
        out.append((kind, *rest.split()[:1]) if "=" not in rest else (kind, rest))
    return out


def test_the_schemas_of_the_bridges_types_are_ros_2s_messages() -> None:
    """Each type of run.mcap, declared once for the ROS 2 bridge (comms.ros2_types), gives
    the constants and fields of ROS 2's own .msg text, in order."""
    assert set(SCHEMA_TYPES) == set(ROS_MSG)
    for name, text in ROS_MSG.items():
        assert _lines(name, msg_text(name)) == _lines(name, text), name


@pytest.mark.serial
@pytest.mark.slow
def test_failover_writes_run_mcap_with_the_takeover_on_rosout(tmp_path: Path) -> None:
    """skyflock experiment failover writes run.mcap of the whole run, not cut at the kill:
    the followers' records to the end, and on /rosout the kill, the failsafe and every
    follower's change to the backup."""
    out = tmp_path / "fo"
    p = cli("experiment", "failover", "paper-fig6", "--set", "followers=3", "--set",
            "duration=8", "--kill-at", "2", "--out", str(out), timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    report = json.loads((out / "failover.json").read_text())
    assert report["new_leader"] == 1
    topics, summary = read(out / "run.mcap")
    start = json.loads((out / "launch.json").read_text())["start_at"]
    logs = [(m[0] * 1e-9 - start, m[3].msg) for m in topics["/rosout"]]
    texts = [t for _, t in logs]
    assert any(t.startswith("uav_0: process killed at t=2") for t in texts)
    changes = {t.split(":")[0]: s for s, t in logs if "leader changed: uav_0 -> uav_1" in t}
    assert set(changes) == {"uav_1", "uav_2", "uav_3"}
    assert all(2.0 < s < 3.5 for s in changes.values())  # within the lease after the kill
    for k in (1, 2, 3):  # at 10 Hz up to the end, t = 8 s
        odom = topics[f"/skyflock/uav_{k}/odom"]
        assert len(odom) == 81 and odom[-1][0] * 1e-9 - start > 7.9
    # the leader: at most its records up to its last checkpoint before the kill
    assert all(m[0] * 1e-9 - start < 2.1 for m in topics["/skyflock/uav_0/odom"])
    assert texts[-1].startswith("run ended: ")
    assert summary.statistics.message_count == sum(len(m) for m in topics.values())
    ours, theirs = reencoded(out / "run.mcap")
    assert theirs == ours
