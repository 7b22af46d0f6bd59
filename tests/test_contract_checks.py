"""The contract enforced on read (issue 17, items 6-10): each refusal is one line naming the row.

docs/contract.md, section 1, says what is accepted: integer and float32 data
columns are read as float64 (integers exactly, up to 2**53); bool data
columns, an unknown contract version and episodes that are not blocks of
consecutive rows are refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from child_process import run_python
from mcap.writer import Writer
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import LogError, ModelError

runner = CliRunner()


def _parquet(
    path: Path,
    columns: dict[str, object],
    metadata: dict[str, str] | None = None,
) -> Path:
    table = pa.table(columns)
    if metadata is not None:
        table = table.replace_schema_metadata(metadata)
    pq.write_table(table, path)
    return path


def _one_line(args: list[str], path: Path, problem: str) -> None:
    res = runner.invoke(app, args)
    assert res.exit_code == 1, res.output
    assert res.stderr == f"cvatool: error: {path}: {problem}\n"


def test_an_unknown_contract_version_is_refused_naming_it(tmp_path: Path) -> None:
    path = _parquet(tmp_path / "v2.parquet", {"u.v": [1.0, 0.0]}, {"cvatool.contract": "2"})
    problem = (
        "contract version '2' is not supported (this cvatool reads contract '1'; a newer "
        "cvatool may)"
    )
    _one_line(["inspect", str(path)], path, problem)
    with pytest.raises(LogError, match="contract version '2'"):
        list(io.iter_batches(path))


def test_an_unknown_contract_version_in_mcap_is_refused(tmp_path: Path, make_log) -> None:
    path = tmp_path / "v2.mcap"
    io.write_log(make_log(), path)
    data = path.read_bytes()
    # cvatool's metadata record holds "cvatool.contract" = "1"; the same length, another value
    old = b"\x10\x00\x00\x00cvatool.contract\x01\x00\x00\x001"
    assert data.count(old) == 1
    path.write_bytes(data.replace(old, old[:-1] + b"7"))
    with pytest.raises(LogError, match="contract version '7' is not supported"):
        io.read_log(path)


def test_a_foreign_parquet_without_the_marker_is_read(tmp_path: Path) -> None:
    path = _parquet(tmp_path / "mine.parquet", {"u.v": [1.0, 0.0], "y.a.b": [2.0, 3.0]})
    assert pq.read_schema(path).metadata is None or b"cvatool.contract" not in (
        pq.read_schema(path).metadata or {}
    )
    assert len(io.read_log(path).table) == 2


def test_bool_data_columns_are_refused(tmp_path: Path) -> None:
    path = _parquet(tmp_path / "b.parquet", {"u.v": [1.0, 0.0], "y.a.b": [True, False]})
    _one_line(["inspect", str(path)], path, "column 'y.a.b' is not numeric (bool)")
    with pytest.raises(LogError, match=r"column 'y\.a\.b' is not numeric \(bool\)"):
        io.write_log(
            Log(table=pd.DataFrame({"u.v": [1.0], "y.a.b": [True]})), tmp_path / "out.parquet"
        )


@pytest.mark.parametrize(
    "arrow_type", [pa.int64(), pa.int32(), pa.uint16(), pa.float32(), pa.float16()]
)
def test_integer_and_float32_data_columns_are_read_as_float64(
    tmp_path: Path, arrow_type: pa.DataType
) -> None:
    values = [1, -2, None, 40] if not pa.types.is_unsigned_integer(arrow_type) else [1, 2, None, 40]
    path = _parquet(
        tmp_path / "i.parquet",
        {"u.v": pa.array([0.0, 1.0, 0.0, 1.0]), "y.a.b": pa.array(values, arrow_type)},
    )
    table = io.read_log(path).table
    assert table["y.a.b"].dtype == np.float64
    expected = np.array([np.nan if v is None else v for v in values], np.float64)
    np.testing.assert_array_equal(table["y.a.b"].to_numpy(), expected)
    batch = next(io.iter_batches(path))
    assert batch.schema.field("y.a.b").type == pa.float64()


def test_integers_beyond_two_to_the_53_are_refused_naming_the_row(tmp_path: Path) -> None:
    big = 2**53 + 1  # float64 would round it to 2**53
    path = _parquet(
        tmp_path / "big.parquet",
        {"u.v": [0.0, 1.0, 0.0], "y.a.b": pa.array([1, 2, big], pa.int64())},
    )
    problem = (
        f"column 'y.a.b' holds the integer {big} (row 2), beyond 2**53: float64 cannot "
        "hold it exactly"
    )
    _one_line(["inspect", str(path)], path, problem)
    ok = _parquet(
        tmp_path / "ok.parquet", {"u.v": [0.0, 1.0], "y.a.b": pa.array([1, 2**53], pa.int64())}
    )
    assert io.read_log(ok).table["y.a.b"].iloc[1] == 2.0**53


def test_a_row_is_named_for_missing_episode_and_done_not_bool(tmp_path: Path) -> None:
    rows = 70000  # beyond one batch: the row is counted from the log's start
    ep = pa.array([0] * (rows - 3) + [None, 0, 0], pa.int64())
    path = _parquet(tmp_path / "e.parquet", {"episode": ep, "u.v": np.zeros(rows)})
    _one_line(["inspect", str(path)], path, f"column 'episode' has missing values (row {rows - 3})")
    done = np.zeros(10)
    done[7] = 0.5
    path = _parquet(tmp_path / "d.parquet", {"u.v": np.zeros(10), "done": done})
    _one_line(["inspect", str(path)], path, "column 'done' is not bool (float64; row 7 holds 0.5)")


def _mcap_with_bool(path: Path) -> Path:
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        schema = w.register_schema("obs", "jsonschema", b'{"type": "object"}')
        cmd = w.register_channel("/cmd", "json", schema)
        obs = w.register_channel("/obs/a", "json", schema)
        for t in range(3):
            w.add_message(cmd, log_time=t, publish_time=t, data=json.dumps({"v": 1.0}).encode())
            w.add_message(
                obs, log_time=t, publish_time=t, data=json.dumps({"b": t % 2 == 0}).encode()
            )
        w.finish()
    return path


def test_bool_observations_in_mcap_are_refused(tmp_path: Path) -> None:
    path = _mcap_with_bool(tmp_path / "b.mcap")
    with pytest.raises(LogError, match=r"y\.a\.b"):
        io.read_log(path)


def test_a_fake_footer_is_refused_before_it_is_read(tmp_path: Path) -> None:
    size = 8 * 2**20
    path = tmp_path / "fake.parquet"
    rng = np.random.default_rng(0)
    body = bytearray(rng.integers(0, 256, size, dtype=np.uint8).tobytes())
    body[:4] = b"PAR1"
    body[-4:] = b"PAR1"
    # a plausible length (inside the file) whose first byte is not FileMetaData's
    length = size - 4096
    body[-8:-4] = length.to_bytes(4, "little")
    body[size - 8 - length] = 0x00
    path.write_bytes(bytes(body))
    _one_line(["inspect", str(path)], path, "truncated or corrupt Parquet file (no valid footer)")
    # a length beyond the file
    body[-8:-4] = (size * 2).to_bytes(4, "little")
    path.write_bytes(bytes(body))
    _one_line(["inspect", str(path)], path, "truncated or corrupt Parquet file (no valid footer)")


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_a_fake_footer_costs_no_memory(tmp_path: Path) -> None:
    claimed = 60 * 2**20
    path = tmp_path / "fake.parquet"
    noise = np.random.default_rng(1).integers(0, 256, claimed, dtype=np.uint8).tobytes()
    with open(path, "wb") as f:  # PAR1, 60 MiB of random bytes claimed as the footer, PAR1
        f.write(b"PAR1" + b"\x00" + noise[1:] + claimed.to_bytes(4, "little") + b"PAR1")
    # VmHWM, not ru_maxrss: a child's ru_maxrss starts at its parent's (pytest's) size
    probe = (
        "import sys\nfrom cvatool import LogError, io\n"
        "if sys.argv[2] == 'read':\n"
        "    try:\n        io.read_log(sys.argv[1])\n    except LogError:\n        pass\n"
        "print(next(line.split()[1] for line in open('/proc/self/status')\n"
        "           if line.startswith('VmHWM')))"
    )
    peak = {}
    for what in ("import", "read"):
        out = run_python(probe, str(path), what, check=True)
        peak[what] = int(out.stdout)  # KiB
    grown = peak["read"] - peak["import"]
    assert grown < 30 * 1024, f"refusing a fake footer grew the process by {grown} KiB"


def test_a_log_given_as_the_model_says_so(tmp_path: Path, make_log) -> None:
    log = tmp_path / "run.parquet"
    io.write_log(make_log(), log)
    with pytest.raises(ModelError, match="is a Parquet log, not a model file"):
        io.read_model(log)
    res = runner.invoke(app, ["predict", str(log), str(log)])
    assert res.exit_code == 1
    assert res.stderr == (
        f"cvatool: error: {log}: is a Parquet log, not a model file (a model "
        "file is the JSON document that identification writes)\n"
    )
    binary = tmp_path / "x.json"
    binary.write_bytes(b"\x89\xff\x00binary")
    with pytest.raises(ModelError, match="not a model file"):
        io.read_model(binary)


def _model(tmp_path: Path, make_log) -> Path:
    log = tmp_path / "train.parquet"
    io.write_log(make_log(rows=3000, episodes=1), log)
    assert (
        runner.invoke(
            app, ["identify", str(log), "--procedure", "aic", "-o", str(tmp_path / "m")]
        ).exit_code
        == 0
    )
    return tmp_path / "m" / "ball.json"


def test_predict_with_nothing_to_predict_is_an_error(tmp_path: Path, make_log) -> None:
    model = _model(tmp_path, make_log)
    table = make_log(rows=40, episodes=1).table
    table["y.ball.xc"] = np.where(np.arange(40) % 2 == 0, np.nan, 1.0)  # no l+1 finite rows
    log = tmp_path / "holes.parquet"
    io.write_log(Log(table=table), log)
    res = runner.invoke(app, ["predict", str(model), str(log)])
    assert res.exit_code == 1
    assert res.stderr.startswith(f"cvatool: error: {log}: no step to predict with model 'ball'")
    assert res.stdout == ""


def test_learn_on_a_one_row_log_is_an_error(tmp_path: Path, make_log) -> None:
    model = _model(tmp_path, make_log)
    table = make_log(rows=1, episodes=1).table
    table["u.phi"] = 0.0
    table["done"] = False  # the first row of a longer run: no step, not even a terminal one
    log = tmp_path / "one.parquet"
    io.write_log(Log(table=table), log)
    out = tmp_path / "q.parquet"
    for state in (["--state", "current"], ["--models", str(model.parent), "--agents", "ball"]):
        res = runner.invoke(app, ["learn", "--offline", str(log), *state, "-o", str(out)])
        assert res.exit_code == 1, res.output
        assert res.stderr.startswith(f"cvatool: error: {log}: no transition to learn from")
        assert res.stderr.count("\n") == 1
        assert not out.exists()


def test_learn_on_a_missing_command_names_the_row(tmp_path: Path, make_log) -> None:
    table = make_log(rows=50, episodes=1).table
    table["u.phi"] = 0.0  # (v, 0) is an action for v in -1, 0, 1
    table.loc[17, "u.v"] = np.nan
    log = tmp_path / "nan.parquet"
    io.write_log(Log(table=table), log)
    res = runner.invoke(
        app,
        ["learn", "--offline", str(log), "--state", "current", "-o", str(tmp_path / "q.parquet")],
    )
    assert res.exit_code == 1
    assert res.stderr == (
        f"cvatool: error: {log}: input u.v is not finite at row 17: learning "
        "from a log needs every command\n"
    )


def test_online_learning_writes_the_same_bytes_for_the_same_seed(tmp_path: Path, make_log) -> None:
    model = _model(tmp_path, make_log)
    models = model.parent
    for agent in ("goal", "line"):  # the shoot task's other agents: the ball's model renamed
        doc = json.loads(model.read_text())
        doc["agent"] = agent
        doc["outputs"] = [c.replace("y.ball.", f"y.{agent}.") for c in doc["outputs"]]
        (models / f"{agent}.json").write_text(json.dumps(doc))
    outs = []
    for i in range(2):
        out = tmp_path / f"q{i}.parquet"
        res = runner.invoke(
            app,
            [
                "learn",
                "--task",
                "shoot",
                "--models",
                str(models),
                "--agents",
                "ball",
                "--episodes",
                "2",
                "--seed",
                "3",
                "-o",
                str(out),
            ],
        )
        assert res.exit_code == 0, res.output
        outs.append(out.read_bytes())
    assert outs[0] == outs[1]
