"""`cvatool identify` and `cvatool predict` end to end through the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app
from cvatool.contract import Log


def _system_log(seed: int, steps: int = 1500) -> Log:
    """A known 2-state system seen as agent `obj` (2 features), 2 episodes, a NaN gap."""
    rng = np.random.default_rng(seed)
    a = np.array([[0.8, 0.2], [-0.1, 0.7]])
    b = np.array([[1.0, 0.0], [0.5, 1.0]])
    c = np.array([[1.0, 0.0], [0.3, 1.0]])
    u = rng.choice([-1.0, 0.0, 1.0], size=(steps, 2))
    x = np.zeros(2)
    y = np.empty((steps, 2))
    for t in range(steps):
        y[t] = c @ x + 0.05 * rng.standard_normal(2) + 10.0
        x = a @ x + b @ u[t] + 0.05 * rng.standard_normal(2)
    y[700:710, 0] = np.nan
    table = pd.DataFrame(
        {
            "timestamp": np.arange(steps, dtype=np.int64) * 100_000_000,
            "episode": (np.arange(steps) >= steps // 2).astype(np.int64),
            "u.a": u[:, 0],
            "u.b": u[:, 1],
            "y.obj.f0": y[:, 0],
            "y.obj.f1": y[:, 1],
            "y.flat.g": np.full(steps, 3.0),
        }
    )
    return Log(table=table, metadata={"cvatool.contract": "1"})


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    folder = tmp_path_factory.mktemp("logs")
    paths = []
    for i, ext in enumerate([".parquet", ".mcap", ".parquet"]):
        path = folder / f"run{i}{ext}"
        io.write_log(_system_log(i), path)
        paths.append(path)
    return paths


@pytest.fixture
def runner(monkeypatch: pytest.MonkeyPatch) -> CliRunner:
    monkeypatch.setenv("TTY_COMPATIBLE", "0")
    return CliRunner()


def test_identify_writes_schema_valid_models_and_reports_the_failed_agent(
    runner: CliRunner, logs: list[Path], tmp_path: Path
) -> None:
    out = tmp_path / "models"
    res = runner.invoke(app, ["identify", str(logs[0]), "-o", str(out), "--procedure", "aic"])
    # `flat` is a constant feature: that agent fails, `obj` still succeeds; exit 1.
    assert res.exit_code == 1
    assert sorted(p.name for p in out.iterdir()) == ["obj.json"]
    assert "constant" in res.stderr and "flat" in res.stderr
    doc = json.loads((out / "obj.json").read_text())
    schema = io.load_schema("model")
    jsonschema.validate(doc, schema)
    assert doc["n"] == 2 and doc["outputs"] == ["y.obj.f0", "y.obj.f1"]
    eig = np.sort(np.abs(np.linalg.eigvals(np.array(doc["theta"]["A"]))))
    assert eig == pytest.approx(
        np.sort(np.abs(np.linalg.eigvals([[0.8, 0.2], [-0.1, 0.7]]))), abs=0.02
    )


def test_json_lines_follow_argument_order_under_jobs_and_isolate_a_corrupt_log(
    runner: CliRunner, logs: list[Path], tmp_path: Path
) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(logs[1].read_bytes()[:200])
    args = [str(logs[2]), str(bad), str(logs[0]), str(logs[1])]
    res = runner.invoke(app, ["identify", *args, "--agent", "obj", "--json", "--jobs", "2"])
    assert res.exit_code == 1
    lines = [json.loads(line) for line in res.stdout.splitlines()]
    assert [d["log"] for d in lines] == args
    assert "error" in lines[1] and lines[1]["agent"] is None
    assert all(d["agent"] == "obj" and d["n"] >= 1 for i, d in enumerate(lines) if i != 1)
    assert res.stderr.count("cvatool: error: ") == 1 and str(bad) in res.stderr
    # The same log as Parquet and as MCAP gives the same model.
    single = runner.invoke(app, ["identify", str(logs[0]), "--agent", "obj", "--json"])
    assert json.loads(single.stdout)["theta"] == lines[2]["theta"]


def test_identify_reads_stdin(runner: CliRunner, logs: list[Path]) -> None:
    res = runner.invoke(
        app, ["identify", "-", "--agent", "obj", "--json"], input=logs[0].read_bytes()
    )
    assert res.exit_code == 0, res.stderr
    assert json.loads(res.stdout)["log"] == "-"


def test_identify_missing_file_and_missing_agent(runner: CliRunner, logs: list[Path]) -> None:
    res = runner.invoke(app, ["identify", "nope.mcap"])
    assert res.exit_code == 1
    assert res.stderr.startswith("cvatool: error: nope.mcap: ")
    res = runner.invoke(app, ["identify", str(logs[0]), "--agent", "ghost"])
    assert res.exit_code == 1 and "ghost" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_predict_errors_are_observation_minus_prediction(
    runner: CliRunner, logs: list[Path], tmp_path: Path
) -> None:
    out = tmp_path / "m"
    # The paper's threshold 0 is in pixel units; on this small-noise system the AIC grid applies.
    args = ["identify", str(logs[0]), "--agent", "obj", "-o", str(out), "--procedure", "aic"]
    runner.invoke(app, args)
    pred = tmp_path / "pred.parquet"
    plot = tmp_path / "pred.png"
    res = runner.invoke(
        app, ["predict", str(out / "obj.json"), str(logs[0]), "-o", str(pred), "--plot", str(plot)]
    )
    assert res.exit_code == 0, res.stderr
    table = pd.read_parquet(pred)
    err = table["y.obj.f0"] - table["pred.obj.f0"]
    np.testing.assert_allclose(table["err.obj.f0"], err)
    # Noise std 0.05 in state and output: one-step errors are of that size, far below the signal.
    ok = table["err.obj.f0"].notna()
    assert ok.sum() > 1000
    assert table.loc[ok, "err.obj.f0"].std() < 0.2 < table.loc[ok, "y.obj.f0"].std()
    assert plot.stat().st_size > 0
    bad = runner.invoke(app, ["predict", str(out / "obj.json"), str(logs[0]), "--plot", "x.gif"])
    assert bad.exit_code == 1 and not Path("x.gif").exists()


def test_predict_several_logs_isolates_a_missing_one(
    runner: CliRunner, logs: list[Path], tmp_path: Path
) -> None:
    out = tmp_path / "m"
    runner.invoke(app, ["identify", str(logs[0]), "--agent", "obj", "-o", str(out)])
    model = str(out / "obj.json")
    res = runner.invoke(app, ["predict", model, str(logs[0]), "nope.mcap", str(logs[1])])
    assert res.exit_code == 1
    assert res.stderr == "cvatool: error: nope.mcap: no such file\n"
    assert res.stdout.count("one-step prediction") == 2
    res = runner.invoke(app, ["predict", model, str(logs[0]), str(logs[1]), "-o", "x.parquet"])
    assert res.exit_code == 2 and not Path("x.parquet").exists()


def test_predict_to_mcap_gives_plot_panel_topics_at_the_log_times(
    runner: CliRunner, logs: list[Path], tmp_path: Path
) -> None:
    """`predict -o pred.mcap`: /obs, /pred, /err per agent, the same numbers as the table."""
    from mcap.reader import make_reader

    out = tmp_path / "m"
    args = ["identify", str(logs[1]), "--agent", "obj", "-o", str(out), "--procedure", "aic"]
    assert runner.invoke(app, args).exit_code == 0
    model = str(out / "obj.json")
    for name in ("pred.mcap", "pred.parquet"):
        res = runner.invoke(app, ["predict", model, str(logs[1]), "-o", str(tmp_path / name)])
        assert res.exit_code == 0, res.stderr
    table = pd.read_parquet(tmp_path / "pred.parquet")
    got: dict[str, dict[int, dict[str, float]]] = {}
    schemas: dict[str, str] = {}
    with open(tmp_path / "pred.mcap", "rb") as f:
        for s, c, m in make_reader(f).iter_messages():
            got.setdefault(c.topic, {})[m.log_time] = json.loads(m.data)
            schemas[c.topic] = s.name if s is not None else ""
    assert schemas == {
        "/obs/obj": "cvatool.Observation.obj",
        "/pred/obj": "cvatool.Prediction.obj",
        "/err/obj": "cvatool.PredictionError.obj",
    }
    t = table["timestamp"].to_numpy()
    for kind, topic in (("y", "/obs/obj"), ("pred", "/pred/obj"), ("err", "/err/obj")):
        # a message at each step with a defined value, at the step's log time, fields f0 and f1
        f0, f1 = table[f"{kind}.obj.f0"].to_numpy(), table[f"{kind}.obj.f1"].to_numpy()
        defined = ~(np.isnan(f0) & np.isnan(f1))
        assert sorted(got[topic]) == t[defined].tolist(), topic
        for i in np.flatnonzero(defined)[::97]:
            msg = got[topic][int(t[i])]
            for field, col in (("f0", f0), ("f1", f1)):
                if np.isnan(col[i]):
                    assert msg.get(field) is None
                else:
                    assert msg[field] == col[i]
    # the errors are observation minus prediction, message by message
    for when, e in got["/err/obj"].items():
        if e.get("f0") is not None:
            obs, pred = got["/obs/obj"][when]["f0"], got["/pred/obj"][when]["f0"]
            assert e["f0"] == pytest.approx(obs - pred)
    # the file reads back as a log of the observed features
    back = io.read_log(tmp_path / "pred.mcap").table
    np.testing.assert_array_equal(back["y.obj.f0"].to_numpy(), table["y.obj.f0"].to_numpy())


def test_prediction_log_refuses_a_table_without_its_triples(tmp_path: Path) -> None:
    from cvatool.errors import LogError
    from cvatool.io.predictions import prediction_log

    table = pd.DataFrame(
        {"episode": [0, 0], "timestamp": [0, 1], "y.a.f": [1.0, 2.0], "pred.a.f": [np.nan, 1.5]}
    )
    with pytest.raises(LogError, match="no err.a.f beside y.a.f"):
        prediction_log(table, tmp_path / "p.mcap")
