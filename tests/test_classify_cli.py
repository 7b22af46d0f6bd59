"""`cvatool classify` on hand-made model files: outputs, schema, plot, and bad inputs.

Bad model files must give one line ``cvatool: error: <file>: <problem>`` on
stderr, exit code 1 and no output file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import jsonschema
import pandas as pd
import pytest
from test_classify import make_model
from typer.testing import CliRunner

from cvatool import io
from cvatool.cli import app

SCHEMA = io.load_schema("classification")


@pytest.fixture(autouse=True)
def _plain_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TTY_COMPATIBLE", "0")
    monkeypatch.setenv("COLUMNS", "200")


def write_models(folder: Path) -> list[Path]:
    """ball (n 4, p 2, l 2), goal (n 2, p 6, l 1) and opponent (n 6, p 4, l 3) model files."""
    specs: list[dict[str, Any]] = [
        {"agent": "ball", "n": 4, "p": 2, "l": 2, "r_diag": [4.0, 1.0], "variance": [400.0, 100.0]},
        {"agent": "goal", "n": 2, "p": 6, "l": 1, "r_diag": [0.25] * 6, "variance": [25.0] * 6},
        {"agent": "agent", "n": 6, "p": 4, "l": 3, "r_diag": [1.0] * 4, "variance": [1e4] * 4},
    ]
    paths = []
    for spec in specs:
        path = folder / f"{spec['agent']}.json"
        path.write_text(json.dumps(make_model(**spec)))
        paths.append(path)
    return paths


def run(*args: str) -> Any:
    return CliRunner().invoke(app, list(args))


def test_json_lines_follow_the_contract_and_the_schema(tmp_path: Path) -> None:
    paths = write_models(tmp_path)
    result = run("classify", *map(str, paths), "--json")
    assert result.exit_code == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    for row in rows:
        jsonschema.validate(row, SCHEMA)
    summary = [(r["agent"], r["l"], r["n"], r["p"], r["class"], r["mover"]) for r in rows]
    assert summary == [
        ("ball", 2, 4, 2, "passive", None),
        ("goal", 1, 2, 6, "stationary", None),
        ("agent", 3, 6, 4, "active", "predictable"),  # 10 log10(1e4 / 1) = 40 dB >= 26
    ]
    # ball: 10 log10(400 / 4) = 20 and 10 log10(100 / 1) = 20 -> 20 dB
    assert rows[0]["predictability"] == pytest.approx(20.0)
    assert rows[0]["prediction_error.y.ball.f0"] == pytest.approx(2.0)
    assert rows[1]["n_over_p"] == pytest.approx(1 / 3)
    assert rows[0]["source"] == str(paths[0])


def test_terminal_table(tmp_path: Path) -> None:
    result = run("classify", *map(str, write_models(tmp_path)))
    assert result.exit_code == 0, result.stderr
    for word in ("ball", "passive", "goal", "stationary", "agent", "active", "predictable"):
        assert word in result.stdout


@pytest.mark.parametrize("suffix", [".csv", ".parquet", ".jsonl"])
def test_output_file_by_extension(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"rows{suffix}"
    result = run("classify", *map(str, write_models(tmp_path)), "-o", str(out))
    assert result.exit_code == 0, result.stderr
    if suffix == ".csv":
        df = pd.read_csv(out)
    elif suffix == ".parquet":
        df = pd.read_parquet(out)
    else:
        df = pd.read_json(out, lines=True)
    assert df["agent"].tolist() == ["ball", "goal", "agent"]
    assert df["class"].tolist() == ["passive", "stationary", "active"]
    assert df["l"].tolist() == [2, 1, 3]


def test_custom_prototypes_file(tmp_path: Path) -> None:
    protos = tmp_path / "protos.csv"
    # Everything with l <= 2 is 'stationary' unless n/p is large.
    protos.write_text("name,class,n_over_p,l\nlow,stationary,1,1.5\nhigh,active,1,4\n")
    result = run(
        "classify", *map(str, write_models(tmp_path)), "--prototypes", str(protos), "--json"
    )
    assert result.exit_code == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    # ball (2, 2): low sqrt(1 + 0.25) = 1.118, high sqrt(1 + 4) = 2.236 -> stationary
    # agent (1.5, 3): low sqrt(0.25 + 2.25) = 1.58, high sqrt(0.25 + 1) = 1.118 -> active
    assert [r["class"] for r in rows] == ["stationary", "stationary", "active"]
    assert [r["prototype"] for r in rows] == ["low", "low", "high"]


def test_plot_file_holds_the_points(tmp_path: Path) -> None:
    plot = tmp_path / "space.svg"
    result = run("classify", *map(str, write_models(tmp_path)), "--plot-file", str(plot))
    assert result.exit_code == 0, result.stderr
    svg = plot.read_text()
    # svg.fonttype "none": each label is one text element of its own
    for label in ("ball", "goal", "agent", "moving opponent", "stationary opponent"):
        assert f">{label}<" in svg, label


def test_plot_flag_writes_beside_the_output(tmp_path: Path) -> None:
    out = tmp_path / "sub" / "rows.csv"
    out.parent.mkdir()
    result = run("classify", *map(str, write_models(tmp_path)), "-o", str(out), "--plot")
    assert result.exit_code == 0, result.stderr
    assert (out.parent / "classification.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _bad(folder: Path, kind: str) -> tuple[Path, str]:
    path = folder / "bad.json"
    model = make_model()
    if kind == "contract":
        model["contract"] = "7"
        path.write_text(json.dumps(model))
        return path, "contract version '7' is not supported"
    if kind == "missing":
        del model["n"]
        path.write_text(json.dumps(model))
        return path, "missing key 'n'"
    if kind == "not-json":
        path.write_text('{"contract": ')
        return path, "not JSON: Expecting value"
    path = folder / "absent.json"
    return path, "no such file"


@pytest.mark.parametrize("kind", ["contract", "missing", "not-json", "absent"])
def test_bad_model_files_give_one_line_and_no_output(tmp_path: Path, kind: str) -> None:
    good = write_models(tmp_path)
    bad, problem = _bad(tmp_path, kind)
    out = tmp_path / "rows.csv"
    plot = tmp_path / "plot.png"
    result = run("classify", str(bad), "-o", str(out), "--plot-file", str(plot))
    assert result.exit_code == 1
    # One line naming the file and the problem (the wording of model.py's checks).
    assert result.stderr.startswith(f"cvatool: error: {bad}: ")
    assert problem in result.stderr
    assert result.stderr.count("\n") == 1 and result.stderr.endswith("\n")
    assert result.stdout == ""
    assert not out.exists()
    assert not plot.exists()
    # Beside a good model (one bad input never stops the others), the good
    # one's row is still written and the exit code still says that one failed.
    result = run("classify", str(good[0]), str(bad), "-o", str(out), "--json")
    assert result.exit_code == 1
    assert result.stderr.count("\n") == 1 and problem in result.stderr
    lines = [json.loads(x) for x in result.stdout.splitlines()]
    assert [d.get("error") is None for d in lines] == [True, False]
    assert lines[1]["log"] == str(bad)
    assert len(pd.read_csv(out)) == 1


def test_bad_extensions_are_usage_errors(tmp_path: Path) -> None:
    good = write_models(tmp_path)
    result = run("classify", str(good[0]), "--plot-file", str(tmp_path / "p.gif"))
    assert result.exit_code == 2
    assert "plot must be .png, .svg or .pdf" in result.stderr
    result = run("classify", str(good[0]), "-o", str(tmp_path / "rows.xlsx"))
    assert result.exit_code == 2
    assert not (tmp_path / "rows.xlsx").exists()


# --- end to end on a short simulated log -----------------------------------------------------


def test_classify_a_sim_log_end_to_end(tmp_path: Path) -> None:
    from cvatool.classify import classify_point
    from cvatool.sim import run as sim_run

    log_path = tmp_path / "explore.parquet"
    io.write_log(sim_run("explore", "forward-left", episodes=5, steps=1000, seed=3), log_path)
    out = tmp_path / "rows.jsonl"
    plot = tmp_path / "space.svg"
    result = run("classify", str(log_path), "--json", "-o", str(out), "--plot-file", str(plot))
    assert result.exit_code == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    assert [r["agent"] for r in rows] == ["ball", "goal", "line", "agent"]
    for r in rows:
        jsonschema.validate(r, SCHEMA)
        assert r["n_over_p"] == pytest.approx(r["n"] / r["p"])
        assert r["class"] == classify_point(r["n_over_p"], r["l"])[0].agent_class
        assert r["source"] == str(log_path)
    assert pd.read_json(out, lines=True)["agent"].tolist() == ["ball", "goal", "line", "agent"]
    svg = plot.read_text()
    assert all(f">{a}</text>" in svg for a in ("ball", "goal", "line", "agent"))

    # Identifying first (same default options) and classifying the model files agrees.
    models = tmp_path / "models"
    ident = run("identify", str(log_path), "-o", str(models))
    assert ident.exit_code == 0, ident.stderr
    files = [str(models / f"{a}.json") for a in ("ball", "goal", "line", "agent")]
    again = run("classify", *files, "--json")
    assert again.exit_code == 0, again.stderr
    rows2 = [json.loads(line) for line in again.stdout.splitlines()]
    strip = [{k: v for k, v in r.items() if k not in ("source", "log")} for r in rows]
    assert strip == [{k: v for k, v in r.items() if k not in ("source", "log")} for r in rows2]


def test_classify_log_passes_identify_options(tmp_path: Path) -> None:
    from cvatool.sim import run as sim_run

    log_path = tmp_path / "explore.parquet"
    io.write_log(sim_run("explore", "stationary", episodes=1, steps=3000, seed=1), log_path)
    result = run("classify", str(log_path), "--agent", "ball", "--l", "3", "--n", "2", "--json")
    assert result.exit_code == 0, result.stderr
    rows = [json.loads(line) for line in result.stdout.splitlines()]
    # l = 3, n = 2, p = 2: n/p = 1; nearest is ball (2, 2) at sqrt(1 + 1), moving opponent
    # (1.5, 3) at 0.5 -> active
    assert [(r["agent"], r["l"], r["n"], r["class"]) for r in rows] == [("ball", 3, 2, "active")]


def test_scale_option(tmp_path: Path) -> None:
    path = tmp_path / "m.json"
    # (1.9, 3): plain Euclidean -> moving opponent (0.4 against 1.005); l / 10 -> ball
    path.write_text(json.dumps(make_model("agent", n=19, p=10, l=3)))
    plain = run("classify", str(path), "--json")
    scaled = run("classify", str(path), "--json", "--scale", "1,10")
    assert json.loads(plain.stdout)["class"] == "active"
    assert json.loads(scaled.stdout)["class"] == "passive"
    bad = run("classify", str(path), "--scale", "1,0")
    assert bad.exit_code == 2 and "both must be positive" in bad.stderr
