"""``cvatool inspect`` and ``cvatool convert`` through the CLI: outputs, and every bad input.

Each bad input must give exit code 1, exactly one line
``cvatool: error: <file>: <what is wrong>`` on stderr, and no output file.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import typer
from conftest import shared_path
from mcap.reader import make_reader
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log
from cvatool.errors import LogError

runner = CliRunner()
NOT_CVATOOL = "not a cvatool log: no /cmd, /obs/<agent> or /reward channel"


def _parquet(path: Path, table: pa.Table) -> Path:
    pq.write_table(table, path)
    return path


def _good(tmp_path: Path, make_log: Callable[..., Log], suffix: str, rows: int = 12) -> Path:
    path = tmp_path / f"good{suffix}"
    io.write_log(make_log(rows=rows), path)
    return path


def _cut(path: Path, keep: float, out: Path) -> Path:
    data = path.read_bytes()
    out.write_bytes(data[: int(len(data) * keep)])
    return out


def _flip(path: Path, start: int, out: Path) -> Path:
    data = bytearray(path.read_bytes())
    for i in range(start, start + 40):
        data[i] ^= 0xFF
    out.write_bytes(bytes(data))
    return out


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _chunks(path: Path) -> list[tuple[int, int]]:
    """(offset, length) of an MCAP file's chunks in file order, by the mcap package's reader."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    return sorted((c.chunk_start_offset, c.chunk_length) for c in summary.chunk_indexes)


def _messages_before_row(path: Path, rows: int) -> int:
    """Messages of the rows before ``rows`` (cvatool writes the row number as sequence)."""
    with open(path, "rb") as f:
        return sum(m.sequence < rows for _, _, m in make_reader(f).iter_messages())


def _cut_in_chunk(d: Path, m: Callable[..., Log], k: int) -> Path:
    """A 10000-row MCAP cut 30 bytes into its chunk ``k`` (chunks hold 256 rows)."""
    good = _good(d, m, ".mcap", 10000)
    offset, _ = _chunks(good)[k]
    return _write(d / "cut.mcap", good.read_bytes()[: offset + 30])


def _damage_chunk(d: Path, m: Callable[..., Log], k: int) -> Path:
    """A 10000-row MCAP with 40 bytes flipped in the middle of its chunk ``k``."""
    good = _good(d, m, ".mcap", 10000)
    offset, length = _chunks(good)[k]
    return _flip(good, offset + length // 2, d / "bad.mcap")


def _salvage_problem(kind: str, rows: int) -> Callable[[Path], str]:
    def problem(src: Path) -> str:
        n = _messages_before_row(src.parent / "good.mcap", rows)
        return f"{kind} MCAP file after {n} messages (salvage mode reads them)"

    return problem


def _ts_table() -> pa.Table:
    return pa.table({"timestamp": [0, 10, 10], "u.v": [0.0, 1.0, 0.0]})


# name -> (build the bad file in tmp_path, expected problem, or a function of the file giving it)
BAD: dict[str, tuple[Callable[[Path, Callable[..., Log]], Path], str | Callable[[Path], str]]] = {
    "missing": (lambda d, m: d / "nope.parquet", "no such file"),
    "folder": (lambda d, m: d, "is a folder, not a log file"),
    "empty_file": (lambda d, m: _write(d / "e.mcap", b""), "empty file (not a log)"),
    "unknown_format": (
        lambda d, m: _write(d / "x.parquet", b"timestamp,u.v\n0,1\n"),
        "unknown format (neither Parquet nor MCAP)",
    ),
    "truncated_parquet": (
        lambda d, m: _cut(_good(d, m, ".parquet"), 0.6, d / "cut.parquet"),
        "truncated or corrupt Parquet file (no valid footer)",
    ),
    "corrupt_parquet": (
        lambda d, m: _flip(_good(d, m, ".parquet", 2000), 1000, d / "bad.parquet"),
        "corrupt Parquet data",
    ),
    "truncated_mcap": (lambda d, m: _cut_in_chunk(d, m, 2), _salvage_problem("truncated", 512)),
    "truncated_before_any_chunk": (
        lambda d, m: _cut_in_chunk(d, m, 0),
        lambda src: f"truncated MCAP: no complete chunk before byte {src.stat().st_size}",
    ),
    "corrupt_mcap": (lambda d, m: _damage_chunk(d, m, 2), _salvage_problem("corrupt", 512)),
    "non_numeric": (
        lambda d, m: _parquet(d / "s.parquet", pa.table({"u.v": ["a", "b"]})),
        "column 'u.v' is not numeric (str)",
    ),
    "duplicate": (
        lambda d, m: _parquet(
            d / "d.parquet",
            pa.Table.from_arrays([pa.array([1.0]), pa.array([2.0])], names=["u.v", "u.v"]),
        ),
        "duplicate column 'u.v'",
    ),
    "bad_name": (
        lambda d, m: _parquet(d / "n.parquet", pa.table({"u.v": [1.0], "speed": [1.0]})),
        "bad column name 'speed' (expected u.<name>, y.<agent>.<name>, truth.<object>.<name>, "
        "timestamp, episode, reward, done or truncated)",
    ),
    "no_data_columns": (
        lambda d, m: _parquet(d / "r.parquet", pa.table({"reward": [1.0]})),
        "no u.<name> or y.<agent>.<name> columns",
    ),
    "timestamps": (
        lambda d, m: _parquet(d / "t.parquet", _ts_table()),
        "timestamps not strictly increasing in episode 0 (row 2)",
    ),
    "float_timestamps": (
        lambda d, m: _parquet(d / "f.parquet", pa.table({"timestamp": [0.5], "u.v": [1.0]})),
        "column 'timestamp' is not integer (float64)",
    ),
    "missing_done": (
        lambda d, m: _parquet(d / "m.parquet", pa.table({"u.v": [1.0, 2.0], "done": [True, None]})),
        "column 'done' has missing values (row 1)",
    ),
    "empty_log": (
        lambda d, m: _parquet(d / "z.parquet", pa.table({"u.v": pa.array([], pa.float64())})),
        "empty log (no rows)",
    ),
}


def _one_error_line(result, path: Path | str, problem: str) -> None:
    assert result.exit_code == 1, result.output
    assert result.stderr == f"cvatool: error: {path}: {problem}\n"
    assert "Traceback" not in result.output


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_gives_one_line_and_no_output(tmp_path: Path, make_log, case: str) -> None:
    build, expected = BAD[case]
    src = build(tmp_path, make_log)
    problem = expected if isinstance(expected, str) else expected(src)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for out in ("x.mcap", "x.parquet"):
        result = runner.invoke(app, ["convert", str(src), str(out_dir / out)])
        _one_error_line(result, src, problem)
    result = runner.invoke(app, ["inspect", str(src)])
    _one_error_line(result, src, problem)
    assert result.stdout == ""
    assert list(out_dir.iterdir()) == []


def test_corrupt_file_does_not_replace_an_existing_output(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".parquet")
    out = tmp_path / "out.mcap"
    assert runner.invoke(app, ["convert", str(good), str(out)]).exit_code == 0
    before = out.read_bytes()
    bad = _cut(good, 0.5, tmp_path / "cut.parquet")
    assert runner.invoke(app, ["convert", str(bad), str(out)]).exit_code == 1
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut.parquet", "good.parquet", "out.mcap"]


def test_unknown_output_extension(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".mcap")
    out = tmp_path / "x.txt"
    result = runner.invoke(app, ["convert", str(good), str(out)])
    _one_error_line(result, out, "unknown output extension '.txt' (use .parquet or .mcap)")
    assert not out.exists()


def test_selection_errors(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".mcap")
    result = runner.invoke(app, ["inspect", str(good), "--agent", "cat"])
    _one_error_line(result, good, "no agent 'cat' (agents: ball)")
    result = runner.invoke(app, ["inspect", str(good), "--inputs", "u.w"])
    _one_error_line(result, good, "no column matches 'u.w'")


def test_usage_errors_exit_2(tmp_path: Path) -> None:
    assert runner.invoke(app, ["convert", "only-one-argument"]).exit_code == 2
    assert runner.invoke(app, ["inspect", "x.mcap", "--no-such-option"]).exit_code == 2


def _conformance() -> list[Path]:
    """The MCAP conformance files of the shared data (the test skips when they are absent)."""
    files = sorted(shared_path("data", "mcap-conformance").glob("*/*.mcap"))
    assert files, "the shared mcap-conformance folder holds no <case>/<file>.mcap"
    return files


def _one_message() -> Path:
    return shared_path("data", "mcap-conformance", "OneMessage",
                       "OneMessage-ch-chx-mx-pad-rch-rsh.mcap")  # fmt: skip


def test_a_foreign_mcap_is_converted_only_through_a_mapping(tmp_path: Path) -> None:
    one = _one_message()
    out = tmp_path / "x.parquet"
    result = runner.invoke(app, ["convert", str(one), str(out)])
    problem = (
        NOT_CVATOOL + " (channels: example): its topics need a mapping onto columns; give --map "
        f"COLUMN=TOPIC:FIELD (list the fields: cvatool inspect --fields {one})"
    )
    _one_error_line(result, one, problem)
    assert not out.exists()
    result = runner.invoke(app, ["inspect", "--json", str(one)])  # its topics, instead
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    assert [(t["topic"], t["count"]) for t in doc["topics"]] == [("example", 1)]


def test_foreign_mcaps_are_refused_clearly(tmp_path: Path) -> None:
    out = tmp_path / "out.parquet"
    for path in _conformance()[::13]:
        result = runner.invoke(app, ["convert", str(path), str(out)])
        assert not out.exists()
        assert result.exit_code == 1, path
        assert result.stderr.startswith(f"cvatool: error: {path}: {NOT_CVATOOL} (channels: ")
        assert result.stderr.count("\n") == 1


def test_all_conformance_files_are_refused_without_crashing() -> None:
    for path in _conformance():
        with pytest.raises(LogError, match=NOT_CVATOOL):
            io.read_log(path)


def test_salvage_reads_up_to_the_cut(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".mcap", 10000)
    cut = _cut(good, 0.5, tmp_path / "cut.mcap")
    size = cut.stat().st_size
    whole = sum(offset + length <= size for offset, length in _chunks(good))
    out = tmp_path / "saved.parquet"
    result = runner.invoke(app, ["convert", "--salvage", str(cut), str(out)])
    assert result.exit_code == 0, result.output
    saved = io.read_log(out)
    rows = len(saved.table)
    assert 256 * whole <= rows <= 256 * (whole + 1)  # whole chunks, and what zstd still decodes
    n = _messages_before_row(good, rows)
    assert result.stderr == f"cvatool: warning: {cut}: salvaged {n} messages before the cut\n"
    full = make_log(rows=10000).table
    pd.testing.assert_frame_equal(saved.table, full.iloc[:rows])
    assert io.SALVAGED_KEY not in saved.metadata
    result = runner.invoke(app, ["inspect", "--salvage", "--json", str(cut)])
    assert result.exit_code == 0
    assert json.loads(result.stdout)["salvaged_messages"] == n


def test_inspect_json_figures(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".parquet")
    result = runner.invoke(app, ["inspect", str(good), "--json", "--agent", "ball"])
    assert result.exit_code == 0 and result.stderr == ""
    doc = json.loads(result.stdout)
    table = make_log().table
    assert doc["steps"] == 12 and doc["episodes"] == 2
    assert doc["duration_s"] == pytest.approx(2 * 0.05)
    assert doc["rate_hz"] == pytest.approx(100.0)
    cols = {c["name"]: c for c in doc["columns"]}
    assert list(cols) == ["u.v", "u.phi", "y.ball.xc", "y.ball.yc", "reward", "done"]
    xc = table["y.ball.xc"]
    assert cols["y.ball.xc"]["agent"] == "ball"
    assert cols["y.ball.xc"]["observed"] == xc.notna().sum()
    assert cols["y.ball.xc"]["min"] == xc.min() and cols["y.ball.xc"]["max"] == xc.max()
    assert cols["done"]["observed"] == 2
    assert doc["metadata"] == {"cvatool.contract": "1", "origin": "test"}
    only = runner.invoke(app, ["inspect", str(good), "--json", "--outputs", "y.*.yc"])
    names = [c["name"] for c in json.loads(only.stdout)["columns"]]
    assert names == ["u.v", "u.phi", "y.ball.yc", "reward", "done"]


def test_inspect_table_and_stdin(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".mcap")
    result = runner.invoke(app, ["inspect", "-"], input=good.read_bytes())
    assert result.exit_code == 0, result.output
    for text in ("steps", "episodes", "duration", "rate", "y.ball.xc", "ball", "%"):
        assert text in result.stdout


def test_convert_both_ways_is_lossless(tmp_path: Path, make_log) -> None:
    good = _good(tmp_path, make_log, ".parquet")
    assert runner.invoke(app, ["convert", str(good), str(tmp_path / "a.mcap")]).exit_code == 0
    assert (
        runner.invoke(app, ["convert", str(tmp_path / "a.mcap"), str(tmp_path / "b.pq")]).exit_code
        == 0
    )
    a, b = io.read_log(good), io.read_log(tmp_path / "b.pq")
    pd.testing.assert_frame_equal(a.table, b.table)
    assert a.metadata == b.metadata
    assert np.isnan(b.table["y.ball.xc"]).any()


def test_every_command_has_help() -> None:
    group = typer.main.get_command(app)
    commands = group.commands  # type: ignore[attr-defined]
    assert {"inspect", "convert"} <= set(commands)
    for name, command in commands.items():
        assert (command.help or "").strip(), f"{name} has no help text"
        result = runner.invoke(app, [name, "--help"])
        assert result.exit_code == 0, name
        assert "Usage" in result.stdout
        for param in command.params:
            if isinstance(param, typer.core.TyperOption) and param.name != "help":
                assert (param.help or "").strip(), f"{name} {param.opts} has no help"


def test_outputs_get_the_umask_mode_not_a_private_one(tmp_path: Path) -> None:
    import os

    from cvatool.io import atomic_output

    old = os.umask(0o022)
    try:
        with atomic_output(tmp_path / "out.txt") as tmp:
            tmp.write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "out.txt").stat().st_mode & 0o777 == 0o644
