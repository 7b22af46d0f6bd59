"""cvatool's outputs read by the Arrow ecosystem: not-observed is null; types survive JSONL."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log

duckdb = pytest.importorskip("duckdb")
pl = pytest.importorskip("polars")

SAMPLE = Path(__file__).resolve().parents[1] / "sample_data"


@pytest.fixture(scope="module")
def sim_parquet(tmp_path_factory) -> Path:
    return SAMPLE / "explore_random.parquet"


def test_not_observed_is_a_parquet_null(tmp_path: Path, make_log) -> None:
    log = make_log(rows=40, episodes=2)
    path = tmp_path / "x.parquet"
    io.write_log(log, path)
    table = pq.read_table(path)
    y = log.table["y.ball.xc"].to_numpy()
    assert table["y.ball.xc"].null_count == int(np.isnan(y).sum()) > 0
    assert not pc_is_nan(table["y.ball.xc"])  # no NaN left beside the nulls
    schema = table.schema
    assert schema.field("y.ball.xc").nullable and not schema.field("episode").nullable
    assert table["done"].null_count == table["timestamp"].null_count == 0
    # read back: null -> NaN, the same log
    pd.testing.assert_frame_equal(io.read_log(path).table, log.table)


def pc_is_nan(column: pa.ChunkedArray) -> bool:
    import pyarrow.compute as pc

    return bool(pc.any(pc.is_nan(column.drop_null())).as_py() or False)


def test_duckdb_and_polars_aggregate_the_sim_log_like_nan_aware_numpy(sim_parquet) -> None:
    log = io.read_log(sim_parquet)
    x = log.table["y.ball.xc"].to_numpy()
    seen = x[np.isfinite(x)]
    q = f'SELECT avg("y.ball.xc"), count("y.ball.xc"), count(*) FROM \'{sim_parquet}\''
    ((mean, count, rows),) = duckdb.sql(q).fetchall()
    assert (count, rows) == (len(seen), len(x)) and mean == pytest.approx(seen.mean(), rel=1e-12)
    frame = pl.read_parquet(sim_parquet)
    assert frame["y.ball.xc"].null_count() == len(x) - len(seen)
    assert frame["y.ball.xc"].mean() == pytest.approx(seen.mean(), rel=1e-12)
    assert frame.schema["episode"] == pl.Int64 and frame.schema["done"] == pl.Boolean
    assert frame.schema["timestamp"] == pl.Int64 and frame.schema["u.v"] == pl.Float64


def test_a_log_with_nan_and_one_with_nulls_are_the_same_log(tmp_path: Path) -> None:
    values = [1.0, math.nan, 3.0, math.nan]
    with_nan = tmp_path / "nan.parquet"
    pq.write_table(
        pa.table({"u.v": [0.0, 1.0, 0.0, 1.0], "y.a.x": pa.array(values, type=pa.float64())}),
        with_nan,
    )
    with_null = tmp_path / "null.parquet"
    pl.DataFrame({"u.v": [0.0, 1.0, 0.0, 1.0], "y.a.x": [1.0, None, 3.0, None]}).write_parquet(
        with_null
    )
    a, b = io.read_log(with_nan), io.read_log(with_null)
    pd.testing.assert_frame_equal(a.table, b.table)
    assert np.isnan(a.table["y.a.x"]).sum() == 2


def test_predict_jsonl_keeps_its_types_for_duckdb_and_polars(tmp_path: Path) -> None:
    models = tmp_path / "models"
    log = SAMPLE / "explore_random.parquet"
    runner = CliRunner()
    assert (
        runner.invoke(app, ["identify", str(log), "--agent", "ball", "-o", str(models)]).exit_code
        == 0
    )
    out = tmp_path / "pred.jsonl"
    r = runner.invoke(app, ["predict", str(models / "ball.json"), str(log), "-o", str(out)])
    assert r.exit_code == 0, r.stderr
    reference = pd.read_json(out, lines=True)
    err = reference["err.ball.xc"].to_numpy(dtype=float)
    assert np.isnan(err[:100]).all() and np.isfinite(err).any()  # polars' inference window
    types = dict(
        zip(
            duckdb.sql(f"SELECT * FROM read_json_auto('{out}')").columns,
            map(str, duckdb.sql(f"SELECT * FROM read_json_auto('{out}')").types),
            strict=True,
        )
    )
    assert types["timestamp"] == types["episode"] == "BIGINT"
    assert {types[c] for c in types if "." in c} == {"DOUBLE"}
    ((mean,),) = duckdb.sql(f"SELECT avg(\"err.ball.xc\") FROM read_json_auto('{out}')").fetchall()
    assert mean == pytest.approx(np.nanmean(err), rel=1e-12)
    # polars infers from the first 100 lines unless told to read them all
    frame = pl.read_ndjson(out, infer_schema_length=None)
    assert frame.schema["err.ball.xc"] == pl.Float64 and frame.schema["episode"] == pl.Int64
    assert frame["err.ball.xc"].mean() == pytest.approx(np.nanmean(err), rel=1e-12)


def test_jsonl_floats_stay_floats_at_full_precision(tmp_path: Path) -> None:
    table = pd.DataFrame(
        {
            "episode": np.arange(3, dtype=np.int64),
            "x": [1.0, 2.0, np.nan],
            "third": [1 / 3, 0.1 + 0.2, 2.5e-300],
            "ok": [True, False, True],
        }
    )
    path = tmp_path / "t.jsonl"
    io.write_table(table, path)
    lines = path.read_text().splitlines()
    assert lines[0] == '{"episode":0,"x":1.0,"third":0.3333333333333333,"ok":true}'
    frame = pl.read_ndjson(path)  # values in the first rows: the default inference is right
    assert frame.schema == pl.Schema(
        {"episode": pl.Int64, "x": pl.Float64, "third": pl.Float64, "ok": pl.Boolean}
    )
    assert frame["third"].to_list() == table["third"].tolist()  # not rounded
    got = duckdb.sql(f"SELECT x, third FROM read_json_auto('{path}')").fetchall()
    assert got[2][0] is None and got[1][1] == 0.1 + 0.2


def test_classify_rows_as_jsonl_and_parquet_agree(tmp_path: Path) -> None:
    runner = CliRunner()
    models = tmp_path / "m"
    assert (
        runner.invoke(
            app, ["identify", str(SAMPLE / "explore_random.parquet"), "-o", str(models)]
        ).exit_code
        == 0
    )
    files = sorted(str(p) for p in models.glob("*.json"))
    for suffix in (".jsonl", ".parquet"):
        assert (
            runner.invoke(app, ["classify", *files, "-o", str(tmp_path / f"c{suffix}")]).exit_code
            == 0
        )
    a = pl.read_ndjson(tmp_path / "c.jsonl", infer_schema_length=None)
    b = pl.read_parquet(tmp_path / "c.parquet")
    assert a.schema["n_over_p"] == b.schema["n_over_p"] == pl.Float64
    assert a.schema["l"] == b.schema["l"] == pl.Int64
    assert a["n_over_p"].to_list() == b["n_over_p"].to_list()


def test_log_object_round_trip_unchanged(tmp_path: Path) -> None:
    table = pd.DataFrame({"u.v": [1.0, 0.0], "y.b.x": [np.nan, 2.0]})
    io.write_log(Log(table=table, metadata={"k": "v"}), tmp_path / "r.parquet")
    back = io.read_log(tmp_path / "r.parquet")
    assert back.metadata["k"] == "v" and np.isnan(back.table["y.b.x"][0])
