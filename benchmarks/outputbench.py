"""Outputs: the compiled timeseries.csv writer against numpy.savetxt with the same formats,
and the cost of run.mcap as a share of the run's own wall time.

The table is that of a real run (paper-fig3 with 100 followers, 10 s at 100 Hz: 101,101 rows
of 22 columns); both write it to the same folder, best of three; the files are compared
byte for byte. run.mcap of the same run is written best of five, and its share is taken of
the run's best of five (the machine's noise: both sides alike); its baseline is
mcap-ros2-support's own Writer, one message per call, timed on the first odometry messages
and scaled to the file's message count.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from .common import Row, best_of, check


def output_rows(quick: bool) -> tuple[list[Row], dict]:
    from skyflock.metrics.timeseries import COLUMNS, KINDS, _table, write_csv
    from skyflock.scenarios import load
    from skyflock.sim.runner import run

    duration = 2.0 if quick else 10.0
    scenario = load("paper-fig3", [f"duration={duration:g}", "followers=100",
                                   "formation.radius=40", "initial.radius=55"])
    # the run best of five as well: a share of two best-of-five times
    res = min((run(scenario) for _ in range(5)), key=lambda r: r.wall_time)
    table = _table(res)
    fmt = ["%.4f" if k == 2 else "%d" if k == 1 else "%.9g" for k in KINDS]
    with tempfile.TemporaryDirectory() as d:
        ours, ref = Path(d) / "ours.csv", Path(d) / "ref.csv"
        t_ours, _ = best_of(lambda: write_csv(res, ours), 3)
        t_ref, _ = best_of(lambda: np.savetxt(ref, table, fmt=fmt, delimiter=",",
                                              header=COLUMNS, comments=""), 3)
        same = ours.read_bytes() == ref.read_bytes()
        size = ours.stat().st_size
    mb = size / 1e6
    raw = {"rows": len(table), "bytes": size, "writer_s": t_ours, "savetxt_s": t_ref,
           "identical": same}
    row = Row(f"timeseries.csv writer, {len(table):,} rows x 22 ({mb:.1f} MB)", mb / t_ours,
              "MB/s", "numpy.savetxt MB/s", mb / t_ref, "ratio >= 3, identical bytes",
              check(t_ref / t_ours, ">=", 3.0) and same, raw=raw)
    mcap_row, raw["mcap"] = mcap_share(res)
    return [row, mcap_row], raw


def mcap_share(res) -> tuple[Row, dict]:
    """run.mcap's writing time as a percentage of the run's wall time."""
    from mcap.reader import make_reader

    from skyflock.metrics.run_mcap import write_mcap

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "run.mcap"
        t_plain, _ = best_of(lambda: write_mcap(res, path, level=None), 3)
        plain_size = path.stat().st_size
        fresh = [Path(d) / f"run{k}.mcap" for k in range(5)]  # as in a run: no file to replace
        t, _ = best_of(lambda: write_mcap(res, fresh.pop()), 5)
        path = Path(d) / "run0.mcap"
        size = path.stat().st_size
        with open(path, "rb") as f:
            stats = make_reader(f).get_summary().statistics
        per_message = _library_seconds_per_message(res, Path(d) / "lib.mcap")
        full = every_record(res)  # for the record: output.mcap_rate = output.record_rate
        t_full, _ = best_of(lambda: write_mcap(full, path), 3)
        full_size = path.stat().st_size
    messages = stats.message_count
    share, lib_share = 100.0 * t / res.wall_time, 100.0 * per_message * messages / res.wall_time
    raw = {"write_s": t, "run_wall_s": res.wall_time, "bytes": size, "messages": messages,
           "uncompressed_write_s": t_plain, "uncompressed_bytes": plain_size,
           "library_s_per_message": per_message, "share_percent": share,
           "mcap_rate_hz": res.scenario.output.mcap_rate,
           "full_rate_write_s": t_full, "full_rate_bytes": full_size,
           "full_rate_share_percent": 100.0 * t_full / res.wall_time}
    n = res.states.shape[1]
    row = Row(f"run.mcap writer, {messages:,} messages ({size / 1e6:.1f} MB), share of the "
              f"{n - 1}-follower run's wall time (output.mcap_rate = "
              f"{res.scenario.output.mcap_rate:g} Hz)", share, "%",
              "mcap-ros2-support Writer % (scaled)", lib_share, "<= 10",
              check(share, "<=", 10.0), raw=raw)
    return row, raw


def every_record(res):
    """``res`` with output.mcap_rate = output.record_rate: run.mcap of every record."""
    from dataclasses import replace

    s = res.scenario
    return replace(res, scenario=replace(s, output=replace(s.output,
                                                           mcap_rate=s.output.record_rate)))


def _library_seconds_per_message(res, path: Path, count: int = 2000) -> float:
    """mcap-ros2-support's Writer: seconds per Odometry message (dicts built from the run)."""
    from mcap_ros2.writer import Writer

    from skyflock.comms.ros2_views import body_velocity, quaternion_xyzw
    from skyflock.metrics.ros_schemas import schema_text

    st = res.states.reshape(-1, 12)[:count]
    q, v = quaternion_xyzw(st[:, 6:9]).tolist(), body_velocity(st[:, 6:9], st[:, 3:6]).tolist()
    x = st.tolist()

    def write() -> None:
        with open(path, "wb") as f:
            w = Writer(f)
            schema = w.register_msgdef("nav_msgs/msg/Odometry", schema_text("nav_msgs/Odometry"))
            for i in range(len(x)):
                msg = {"header": {"stamp": {"sec": 0, "nanosec": i}, "frame_id": "world"},
                       "child_frame_id": "skyflock/uav_1",
                       "pose": {"pose": {"position": dict(zip("xyz", x[i][0:3], strict=True)),
                                         "orientation": dict(zip("xyzw", q[i], strict=True))}},
                       "twist": {"twist": {"linear": dict(zip("xyz", v[i], strict=True)),
                                           "angular": dict(zip("xyz", x[i][9:12], strict=True))}}}
                w.write_message("/skyflock/uav_1/odom", schema, msg, log_time=i)
            w.finish()

    t, _ = best_of(write, 1)
    return t / len(x)
