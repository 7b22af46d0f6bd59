"""``io.iter_batches``: the record-batch stream every reader yields, and the numpy hot path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from child_process import run_python

from cvatool import io


@pytest.mark.parametrize("suffix", [".parquet", ".mcap"])
def test_batches_hold_the_contract_types(tmp_path: Path, make_log, suffix: str) -> None:
    path = tmp_path / f"x{suffix}"
    log = make_log(rows=40)
    io.write_log(log, path)
    batches = list(io.iter_batches(path, chunk_rows=16))
    assert [b.num_rows for b in batches] == [16, 16, 8]
    types = {f.name: f.type for f in batches[0].schema}
    assert types == {
        "timestamp": pa.int64(),
        "episode": pa.int64(),
        "u.v": pa.float64(),
        "u.phi": pa.float64(),
        "y.ball.xc": pa.float64(),
        "y.ball.yc": pa.float64(),
        "reward": pa.float64(),
        "done": pa.bool_(),
    }
    got = np.vstack([io.batch_matrix(b, ["y.ball.xc", "u.v"]) for b in batches])
    want = log.table[["y.ball.xc", "u.v"]].to_numpy()
    np.testing.assert_array_equal(got, want)  # NaN where not observed, in both
    frames = list(io.iter_chunks(path, chunk_rows=16))
    for b, f in zip(batches, frames, strict=True):
        assert list(f.columns) == b.schema.names
        np.testing.assert_array_equal(f["episode"].to_numpy(), io.batch_arrays(b)["episode"])


def test_a_null_is_not_observed_like_nan(tmp_path: Path) -> None:
    path = tmp_path / "n.parquet"
    pq.write_table(
        pa.table(
            {"u.v": [1.0, 2.0, 3.0], "y.a.x": [1.0, None, float("nan")], "y.a.y": pa.nulls(3)}
        ),
        path,
    )
    (batch,) = io.iter_batches(path)
    assert batch.schema.names == ["episode", "u.v", "y.a.x", "y.a.y"]
    arrays = io.batch_arrays(batch)
    assert np.isnan(arrays["y.a.x"][1:]).all() and arrays["y.a.x"][0] == 1.0
    assert np.isnan(arrays["y.a.y"]).all()
    assert io.read_log(path).table["y.a.x"].isna().tolist() == [False, True, True]


def test_identify_of_a_parquet_log_never_imports_pandas(tmp_path: Path, make_log) -> None:
    path = tmp_path / "x.parquet"
    io.write_log(make_log(rows=400, episodes=1), path)
    code = (
        "import sys; sys.modules['pandas'] = None\n"
        "from cvatool.jobs.pipeline import identify_path\n"
        f"r = identify_path({str(path)!r})\n"
        "print(len(r.agents))\n"
    )
    out = run_python(code)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1"
