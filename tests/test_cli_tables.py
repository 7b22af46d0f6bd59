"""Every table fits 80 columns without cutting a value; --format json|csv|tsv give the same rows."""

from __future__ import annotations

import csv
import io as stdio
import json
import shutil
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log

WIDTH = 80


@pytest.fixture(autouse=True)
def _eighty_columns(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", str(WIDTH))


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def sim_models(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The sample explore log (under a name longer than 80 characters) and its models."""
    folder = tmp_path_factory.mktemp("tables") / ("a-folder-with-a-long-name-" * 3)
    folder.mkdir()
    log = folder / "explore_random_opponent_for_the_eighty_column_tables.parquet"
    shutil.copy(Path(__file__).resolve().parents[1] / "sample_data" / "explore_random.parquet", log)
    models = folder / "models"
    r = invoke("identify", str(log), "-o", str(models), "--json")
    assert r.exit_code == 0, r.stderr
    return log, models


def assert_fits(
    text: str,
    *,
    captions: tuple[str, ...] = (),
    values: tuple[str, ...] = (),
    whole: tuple[str, ...] = (),
) -> None:
    """No line over 80 columns but the captions and ``whole`` values (printed on one line),
    no ellipsis, every value intact."""
    assert "…" not in text
    for line in text.splitlines():
        if line.strip() in captions or any(line.startswith(c) for c in captions):
            continue
        if any(w in line for w in whole):
            continue
        assert len(line) <= WIDTH, f"{len(line)} columns: {line!r}"
    for v in values:
        assert v in text, f"{v!r} is cut or missing"


def cells(text: str) -> set[str]:
    """Every cell of the tables in ``text``."""
    out: set[str] = set()
    for line in text.splitlines():
        for sep in ("│", "┃"):
            if sep in line:
                out.update(part.strip() for part in line.split(sep))
    return out


def test_inspect_table_fits_and_its_caption_is_whole(sim_models) -> None:
    log, _ = sim_models
    r = invoke("inspect", str(log))
    assert r.exit_code == 0, r.stderr
    caption = f"{log} (parquet)"
    assert caption in r.stdout.splitlines()  # one line, never split by rich
    assert_fits(
        r.stdout,
        captions=(caption,),
        values=("truth.learner.theta", "y.agent.m2y", "truncated", "5 true"),
    )
    doc = json.loads(invoke("inspect", str(log), "--json").stdout)
    shown = cells(r.stdout)
    for c in doc["columns"]:
        assert c["name"] in shown
        if c["min"] is not None:
            assert f"{c['min']:.6g}" in shown and f"{c['max']:.6g}" in shown


def test_identify_table_fits(sim_models) -> None:
    log, _ = sim_models
    r = invoke("identify", str(log), "--agent", "ball")
    assert r.exit_code == 0, r.stderr
    caption = f"{log}: ball  (m=2, p=2)"
    assert caption in r.stdout.splitlines()
    assert_fits(r.stdout, captions=(caption,))
    (model,) = [
        json.loads(x)
        for x in invoke("identify", str(log), "--agent", "ball", "--json").stdout.splitlines()
    ]
    shown = cells(r.stdout)
    for row in model["search"]:
        assert f"{row['aic']:.4g}" in shown and f"{row['log_det_R']:.4g}" in shown


def test_classify_table_fits_with_errors_in_a_table_of_their_own(sim_models) -> None:
    log, models = sim_models
    r = invoke("classify", *sorted(str(p) for p in models.glob("*.json")))
    assert r.exit_code == 0, r.stderr
    caption = f"Classification in (n/p, l): {log}"
    assert caption in r.stdout.splitlines()  # grouped by the log the models came from
    rows = [
        json.loads(x)
        for x in invoke(
            "classify", *sorted(str(p) for p in models.glob("*.json")), "--json"
        ).stdout.splitlines()
    ]
    assert_fits(r.stdout, captions=(caption,), values=tuple(r["class"] for r in rows))
    shown = cells(r.stdout)
    for row in rows:
        assert row["class"] in shown and row["agent"] in shown
        for key, value in row.items():
            if key.startswith("prediction_error."):
                assert key.removeprefix("prediction_error.") in shown
                assert f"{value:.3g}" in shown


def test_predict_table_fits(sim_models) -> None:
    log, models = sim_models
    r = invoke("predict", str(models / "goal.json"), str(log))
    assert r.exit_code == 0, r.stderr
    caption = next(line for line in r.stdout.splitlines() if line.startswith(str(log)))
    assert_fits(r.stdout, captions=(caption,))
    rows = [
        json.loads(x)
        for x in invoke(
            "predict", str(models / "goal.json"), str(log), "--json"
        ).stdout.splitlines()
    ]
    assert [r["feature"] for r in rows] == [
        f"y.goal.{f}" for f in ("xl", "xr", "yul", "yur", "ybl", "ybr")
    ]
    shown = cells(r.stdout)
    for row in rows:
        assert row["feature"] in shown and str(row["steps"]) in shown
        assert f"{row['rms']:.4g}" in shown and f"{row['std']:.4g}" in shown


def test_a_table_too_wide_for_the_terminal_is_shown_as_records(tmp_path) -> None:
    # a column name too long for the inspect table: each row becomes a record instead
    long = "y.an_agent_with_a_rather_long_name." + "a_feature_whose_name_goes_on" * 2
    table = pd.DataFrame({"u.v": [0.0, 1.0, -1.0, 0.5], long: [1.25, None, 3.5, 2.0]})
    path = tmp_path / "wide.parquet"
    io.write_log(Log(table=table, metadata={}), path)
    r = invoke("inspect", str(path))
    assert r.exit_code == 0, r.stderr
    assert_fits(
        r.stdout, captions=(f"{path} (parquet)",), whole=(long,), values=(long, "75.0%", "3.5")
    )
    assert "-[ row 2 ]" in r.stdout


def test_reproduce_tables_fit(tmp_path) -> None:
    r = invoke(
        "reproduce",
        "tables",
        "--steps",
        "2000",
        "--seeds",
        "0",
        "--plot-file",
        str(tmp_path / "p.png"),
    )
    assert r.exit_code == 0, r.stderr
    assert "Table 3" in r.stdout and "missed" in r.stdout  # 2000 steps miss checks: prose lines
    assert_fits(
        r.stdout,
        captions=("Table 1: ", "Table 2: ", "Table 3: ", "Checks "),
        values=("stationary", "forward right"),
    )


def test_reproduce_learning_table_fits() -> None:
    from cvatool.cli.reproduce_cmd import _print_table

    runner = CliRunner()
    rows = [
        {
            "task": "shoot",
            "policy": "cva (ball, goal, line), tuned",
            "paper": "61.5",
            "ours": "13.0",
            "ci": "11.1-15.2",
            "steps": "283",
            "states": "1234",
        }
    ]
    cols = (
        ("task", "task"),
        ("policy", "policy"),
        ("paper", "paper %"),
        ("ours", "ours %"),
        ("ci", "95 % CI"),
        ("steps", "mean steps"),
        ("states", "states"),
    )
    import typer

    probe = typer.Typer()
    probe.command()(lambda: _print_table("Table 4", rows, cols))
    r = runner.invoke(probe, [])
    assert r.exit_code == 0, r.stderr
    assert_fits(r.stdout, values=("cva (ball, goal, line), tuned", "11.1-15.2"))


@pytest.mark.parametrize("fmt", ["csv", "tsv"])
def test_csv_and_tsv_hold_the_json_rows(sim_models, fmt: str) -> None:
    log, models = sim_models
    cases = [
        ("inspect", str(log)),
        ("identify", str(log), "--agent", "ball"),
        ("predict", str(models / "ball.json"), str(log)),
        ("classify", str(models / "ball.json")),
    ]
    for args in cases:
        text = invoke(*args, "--format", fmt).stdout
        rows = list(csv.DictReader(stdio.StringIO(text), delimiter="\t" if fmt == "tsv" else ","))
        assert rows, args
        if args[0] in ("predict", "classify"):
            docs = [json.loads(x) for x in invoke(*args, "--json").stdout.splitlines()]
            assert len(rows) == len(docs)
            for row, doc in zip(rows, docs, strict=True):
                for key, value in doc.items():
                    if isinstance(value, float):
                        assert float(row[key]) == value  # full precision
                    elif value is None:
                        assert row[key] == ""
                    elif not isinstance(value, bool):
                        assert row[key] == str(value)


def test_json_is_an_alias_and_disagreeing_formats_are_a_usage_error(sim_models) -> None:
    log, _ = sim_models
    assert (
        invoke("inspect", str(log), "--json").stdout
        == invoke("inspect", str(log), "--format", "json").stdout
    )
    r = invoke("inspect", str(log), "--json", "--format", "csv")
    assert r.exit_code == 2 and "--json" in r.stderr
    r = invoke("inspect", str(log), "--format", "xml")
    assert r.exit_code == 2
