"""``output.timeseries = "parquet"``: the time series as Apache Parquet, through the CLI, with
the same columns and values as timeseries.csv."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from skyflock.metrics import timeseries
from skyflock.metrics.timeseries import COLUMNS, records, write_parquet
from skyflock.scenarios import load
from skyflock.sim.runner import run

pytestmark = pytest.mark.parallel  # no DDS, no wall-clock timing

CMD = [sys.executable, "-m", "skyflock"]


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CMD, *args], capture_output=True, text=True, timeout=600)


def test_parquet_holds_the_csv_columns_and_values(tmp_path: Path) -> None:
    common = ["run", "paper-fig3", "--no-plots", "--set", "duration=2", "--set", "followers=5"]
    a, b = _cli(*common, "--out", str(tmp_path / "csv")), _cli(
        *common, "--out", str(tmp_path / "pq"), "--set", "output.timeseries=parquet")
    assert a.returncode == 0 and b.returncode == 0, a.stderr + b.stderr
    assert not (tmp_path / "pq" / "timeseries.csv").exists()
    table = pq.read_table(tmp_path / "pq" / "timeseries.parquet")
    assert table.column_names == COLUMNS.split(",")
    assert str(table.schema.field("mode").type) == "int32"
    csv = np.genfromtxt(tmp_path / "csv" / "timeseries.csv", delimiter=",", names=True)
    assert table.num_rows == len(csv) == 6 * 201
    for c in table.column_names:
        # the CSV holds 9 significant digits (t: 4 decimals); the parquet file every bit
        np.testing.assert_allclose(table.column(c).to_numpy(), csv[c], rtol=1e-8, atol=1e-12)


def test_row_groups_are_the_whole_table(tmp_path: Path, monkeypatch) -> None:
    """Written a group of whole samples at a time (here at most 100 rows: 20 samples of 5
    vehicles), read back equal to the records, bit for bit."""
    res = run(load("paper-fig3", ["duration=1", "followers=4"]))
    monkeypatch.setattr(timeseries, "PARQUET_ROWS", 100)
    write_parquet(res, tmp_path / "t.parquet")
    f = pq.ParquetFile(tmp_path / "t.parquet")
    assert f.metadata.num_row_groups == -(-101 // 20) and f.metadata.num_rows == 505
    assert all(f.metadata.row_group(g).num_rows == 100 for g in range(5))
    got, want = f.read(), records(res)
    for c in COLUMNS.split(","):
        assert np.array_equal(got.column(c).to_numpy(), want[c]), c


def test_energy_columns_are_the_records_and_pandas_is_not_imported(tmp_path: Path) -> None:
    """With energy on, the five battery columns follow the others, bit for bit the records';
    and writing the file does not import pandas (0.4 s that ``pyarrow.array`` would spend)."""
    code = (
        "import sys; from pathlib import Path; import numpy as np; import pyarrow.parquet as pq\n"
        "from skyflock.metrics.timeseries import columns, records, write_parquet\n"
        "from skyflock.scenarios import load; from skyflock.sim.runner import run\n"
        "res = run(load('paper-fig3', ['energy.enabled=true', 'duration=1', 'followers=3']))\n"
        f"write_parquet(res, Path({str(tmp_path / 'e.parquet')!r}))\n"
        "print('pandas' in sys.modules)\n"
        f"got, want = pq.read_table({str(tmp_path / 'e.parquet')!r}), records(res)\n"
        "names = columns(res).split(',')\n"
        "assert got.column_names == names and names[-5:] == ['battery_soc', 'energy_j',"
        " 'power_w', 'battery_voltage', 'battery_current'], names\n"
        "assert all(np.array_equal(got.column(c).to_numpy(), want[c]) for c in names)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["False"]


def test_parquet_without_pyarrow_is_one_line_before_the_run(tmp_path: Path) -> None:
    """Where pyarrow cannot be imported the run is refused before it starts, naming the extra."""
    blocker = tmp_path / "site"
    (blocker / "pyarrow").mkdir(parents=True)
    (blocker / "pyarrow" / "__init__.py").write_text("raise ImportError('no pyarrow here')\n")
    p = subprocess.run([*CMD, "run", "paper-fig3", "--out", str(tmp_path / "o"),
                        "--set", "output.timeseries=parquet"], capture_output=True, text=True,
                       timeout=600, env={**os.environ, "PYTHONPATH": str(blocker)})
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip().splitlines() == [
        "skyflock: error: output.timeseries: 'parquet' needs pyarrow: pip install "
        "'skyflock[parquet]' (or choose 'csv' or 'none')"]
    assert not (tmp_path / "o" / "metrics.json").exists()


BIG = ["followers=1000", "formation.radius=318.63", "initial.radius=501.34", "initial.jitter=0.3",
       "duration=10"]


def test_auto_is_csv_for_small_runs_and_parquet_for_big_ones() -> None:
    """output.timeseries = "auto" (the default) resolves on loading: csv up to
    AUTO_PARQUET_ROWS rows, parquet above; an explicit choice is kept whatever the size."""
    assert load("paper-fig3").output.timeseries == "csv"
    assert load("paper-fig3", BIG).output.timeseries == "parquet"  # 1,002,001 rows
    assert load("paper-fig3", [*BIG, "output.record_rate=10"]).output.timeseries == "csv"
    assert load("paper-fig3", [*BIG, "output.timeseries=csv"]).output.timeseries == "csv"
    assert load("paper-fig3", ["output.timeseries=parquet"]).output.timeseries == "parquet"


def test_auto_without_pyarrow_is_csv(tmp_path: Path) -> None:
    """Where pyarrow cannot be imported a big run's "auto" is csv, not a refusal."""
    blocker = tmp_path / "site"
    (blocker / "pyarrow").mkdir(parents=True)
    (blocker / "pyarrow" / "__init__.py").write_text("raise ImportError('no pyarrow here')\n")
    code = ("from skyflock.scenarios import load; "
            f"print(load('paper-fig3', {BIG!r}).output.timeseries)")
    path = os.pathsep.join(filter(None, (str(blocker), os.environ.get("PYTHONPATH"))))
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=600, env={**os.environ, "PYTHONPATH": path})
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "csv"
