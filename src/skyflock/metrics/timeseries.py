"""The time-series file, ``timeseries.csv`` (or ``timeseries.parquet``): one row per vehicle
per sample.

Columns: t [s], vehicle (0 = leader), role (0 leader, 1 follower), mode
(control.modes.Mode), x y z [m], vx vy vz [m/s], roll pitch yaw [rad], p q r
[rad/s], ref_x ref_y ref_z (the leader's reference; repeated on every row of
the sample), radius_error [m] (d_ci - r; 0 for the leader), prediction_error
(|xhat - x|_inf [rad/s]), lyapunov_V (eq. 14); with ``energy.enabled`` five more:
battery_soc [-], energy_j (drawn since t = 0) [J], power_w (electrical) [W], battery_voltage
(terminal) [V], battery_current [A] (``dynamics.battery``). Plain CSV with a header: it
opens in pandas, spreadsheets, ParaView, MATLAB's readtable. ``output.timeseries =
"parquet"`` writes the same columns as Apache Parquet through pyarrow (the ``parquet``
extra): typed columns, compressed, read by pandas, polars, DuckDB and MATLAB's parquetread.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..dynamics.battery import SAMPLE_NAMES
from ..sim.result import Result
from .csv_writer import F4, G9, INT, write_table

COLUMNS = (
    "t,vehicle,role,mode,x,y,z,vx,vy,vz,roll,pitch,yaw,p,q,r,"
    "ref_x,ref_y,ref_z,radius_error,prediction_error,lyapunov_V"
)
ENERGY_COLUMNS = ",".join(SAMPLE_NAMES)  # appended with energy.enabled


def columns(res: Result) -> str:
    """The header of ``res``'s time series: :data:`COLUMNS`, and :data:`ENERGY_COLUMNS` when
    its scenario integrates energy."""
    return f"{COLUMNS},{ENERGY_COLUMNS}" if _energy(res) else COLUMNS


def _energy(res: Result) -> bool:
    return res.battery.ndim == 3 and res.battery.shape[2] == len(SAMPLE_NAMES)


def _column_values(res: Result, s0: int = 0, s1: int | None = None) -> list[np.ndarray]:
    """The columns of :func:`columns` for the samples ``s0`` to ``s1``, each a contiguous 1-D
    array of one row per vehicle per sample (vehicle, role and mode as int32)."""
    rn, n = res.states.shape[:2]
    s1 = rn if s1 is None else s1
    k = s1 - s0
    ids = np.tile(np.arange(n, dtype=np.int32), k)
    rad = np.zeros((k, n))
    rad[:, 1:] = res.radius_error[s0:s1]
    states = res.states[s0:s1]
    cols: list[np.ndarray] = [
        np.repeat(res.times[s0:s1], n), ids, (ids > 0).astype(np.int32),
        res.modes[s0:s1].reshape(-1).astype(np.int32),
        *(np.ascontiguousarray(states[:, :, j]).reshape(-1) for j in range(12)),
        *(np.repeat(res.reference[s0:s1, a], n) for a in range(3)),
        rad.reshape(-1), np.ascontiguousarray(res.prediction_error[s0:s1]).reshape(-1),
        np.ascontiguousarray(res.lyapunov[s0:s1]).reshape(-1)]
    if _energy(res):
        bat = res.battery[s0:s1]
        cols += [np.ascontiguousarray(bat[:, :, j]).reshape(-1)
                 for j in range(len(SAMPLE_NAMES))]
    return cols


def _table(res: Result) -> np.ndarray:
    """(samples x vehicles, 22 or 27) float table of the columns of :func:`columns`."""
    cols = _column_values(res)
    table = np.empty((len(cols[0]), len(cols)))
    for j, c in enumerate(cols):
        table[:, j] = c
    return table


def records(res: Result) -> np.ndarray:
    """The time series as a NumPy record array with the fields of :func:`columns` (vehicle,
    role and mode as integers)."""
    names = columns(res).split(",")
    ints = {"vehicle", "role", "mode"}
    dtype = [(c, np.int64 if c in ints else np.float64) for c in names]
    table = _table(res)
    out = np.empty(len(table), dtype=dtype)
    for i, c in enumerate(names):
        out[c] = table[:, i]
    return out.view(np.recarray)


KINDS = np.array([F4, INT, INT, INT] + [G9] * 18, dtype=np.int64)  # t, ids, the rest
ENERGY_KINDS = np.array([G9] * len(SAMPLE_NAMES), dtype=np.int64)


def write_csv(res: Result, path: Path) -> None:
    """``timeseries.csv``: t as %.4f, vehicle, role and mode as %d, the rest as %.9g."""
    kinds = np.concatenate((KINDS, ENERGY_KINDS)) if _energy(res) else KINDS
    write_table(path, columns(res), _table(res), kinds)


PARQUET_ROWS = 1 << 20  # rows per row group (at most, whole samples): a few MB per column
DICTIONARY = ("t", "vehicle", "role", "mode")  # the columns of few distinct values


def write_parquet(res: Result, path: Path) -> None:
    """``timeseries.parquet``: the columns of :func:`columns`, vehicle, role and mode as
    int32, the rest as float64, zstd-compressed; written one row group of whole samples at
    a time, each column handed to pyarrow as a NumPy array it takes without a copy, so no
    more than :data:`PARQUET_ROWS` rows are ever copied out of the records. Dictionary
    encoding only where values repeat (:data:`DICTIONARY`): on the measured floats it made
    the file larger and the writing 2.6 times slower (docs/performance.md)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = columns(res).split(",")
    ints = {"vehicle", "role", "mode"}
    schema = pa.schema([(c, pa.int32() if c in ints else pa.float64()) for c in names])
    rn, n = res.states.shape[:2]
    per_group = max(1, PARQUET_ROWS // max(n, 1))
    tmp = path.with_name(f".{path.name}.tmp")
    with pq.ParquetWriter(tmp, schema, compression="zstd", use_dictionary=list(DICTIONARY)) as w:
        for s0 in range(0, max(rn, 1), per_group):
            cols = [_arrow(pa, c) for c in _column_values(res, s0, min(s0 + per_group, rn))]
            w.write_table(pa.Table.from_arrays(cols, schema=schema))
    tmp.replace(path)


def _arrow(pa: Any, values: np.ndarray) -> Any:
    """The Arrow array over ``values``' own memory (a contiguous float64 or int32 array).
    ``pa.array`` would do the same but imports pandas first where it is installed (0.4 s)."""
    kind = pa.int32() if values.dtype == np.int32 else pa.float64()
    return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(values)])
