"""The classification plot: the file is written and holds the expected points and regions."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cvatool.classify import DEFAULT_PROTOTYPES, classify_point
from cvatool.classify.plot import GRID_SIZE, plot_classification

ROWS = [
    {"agent": "ball", "n_over_p": 2.0, "l": 2, "class": "passive"},
    {"agent": "goal", "n_over_p": 1 / 3, "l": 1, "class": "stationary"},
    {"agent": "agent", "n_over_p": 1.5, "l": 3, "class": "active", "label": "agent (random)"},
]


@pytest.mark.parametrize("suffix", [".png", ".svg", ".pdf"])
def test_plot_written_by_extension(tmp_path: Path, suffix: str) -> None:
    out = tmp_path / f"space{suffix}"
    data = plot_classification(ROWS, out)
    magic = {".png": b"\x89PNG", ".svg": b"<?xml", ".pdf": b"%PDF"}[suffix]
    assert out.read_bytes().startswith(magic)
    assert data.path == out
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary left over


def test_plot_data_holds_the_points_and_regions(tmp_path: Path) -> None:
    data = plot_classification(ROWS, tmp_path / "space.svg")
    assert [(a.label, a.n_over_p, a.l, a.agent_class) for a in data.agents] == [
        ("ball", 2.0, 2.0, "passive"),
        ("goal", 1 / 3, 1.0, "stationary"),
        ("agent (random)", 1.5, 3.0, "active"),
    ]
    assert [(p.label, p.n_over_p, p.l) for p in data.prototypes] == [
        (p.name, p.n_over_p, p.l) for p in DEFAULT_PROTOTYPES
    ]
    (x0, x1), (y0, y1) = data.xlim, data.ylim
    assert x0 <= 1 / 3 and x1 >= 2.0 and y0 <= 1.0 and y1 >= 3.0
    # The shading agrees with the rule: check the grid cell at each prototype, and a few others.
    assert data.regions.shape == (GRID_SIZE, GRID_SIZE)
    gx = np.linspace(x0, x1, GRID_SIZE)
    gy = np.linspace(y0, y1, GRID_SIZE)
    for i in range(0, GRID_SIZE, 37):
        for j in range(0, GRID_SIZE, 41):
            assert data.regions[i, j] == classify_point(gx[j], gy[i])[0].agent_class
    for proto in DEFAULT_PROTOTYPES:
        i = int(np.argmin(abs(gy - proto.l)))
        j = int(np.argmin(abs(gx - proto.n_over_p)))
        assert data.regions[i, j] == proto.agent_class


def test_svg_holds_the_labels(tmp_path: Path) -> None:
    out = tmp_path / "space.svg"
    plot_classification(ROWS, out)
    svg = out.read_text()
    for label in (
        "ball",
        "goal",
        "agent (random)",
        "goal and line",
        "stationary opponent",
        "moving opponent",
        "n/p (state dimension per output feature)",
    ):
        assert f">{label}</text>" in svg, label


def test_bad_extension(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="plot format must be one of .png, .svg, .pdf"):
        plot_classification(ROWS, tmp_path / "space.gif")
    assert not list(tmp_path.iterdir())


def test_importing_cvatool_does_not_import_matplotlib() -> None:
    code = (
        "import sys, cvatool, cvatool.classify, cvatool.classify.plot, cvatool.cli; "
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_agents_at_one_position_share_one_label(tmp_path: Path) -> None:
    rows = [
        {"agent": "ball", "n_over_p": 2.0, "l": 2, "class": "passive"},
        {"agent": "line", "n_over_p": 0.75, "l": 1, "class": "stationary"},
        {"agent": "ball", "n_over_p": 2.0, "l": 2, "class": "passive"},
        {"agent": "agent", "n_over_p": 0.75, "l": 1, "class": "stationary"},
    ]
    data = plot_classification(rows, tmp_path / "space.svg")
    assert len(data.agents) == 4
    assert data.labels == ("ball x 2", "line\nagent")
