"""The classification space as in the paper's Figure 1: x = n/p, y = l.

Each agent is a labelled point, each prototype a marked point, and the class
regions (the Voronoi cells of the prototypes under the metric of
:mod:`cvatool.classify.space`) are shaded by classifying a grid with the same rule,
so the picture cannot disagree with the table.  matplotlib is imported only
when a plot is drawn (``import cvatool`` does not import it), with the
headless Agg backend.  The format follows the file's extension: ``.png``,
``.svg`` or ``.pdf``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import OptionError
from .prototypes import CLASSES, DEFAULT_PROTOTYPES, Prototype
from .space import classify_points

__all__ = ["CLASS_COLOURS", "PLOT_FORMATS", "PlotData", "PlottedPoint", "plot_classification"]

PLOT_FORMATS: tuple[str, ...] = (".png", ".svg", ".pdf")
"""File extensions a plot can be written as."""

CLASS_COLOURS: dict[str, str] = {
    "stationary": "#4c72b0",
    "passive": "#dd8452",
    "active": "#c44e52",
}
"""Colour of each class (region shading, agent points)."""

GRID_SIZE = 200
"""Grid cells per axis used to shade the class regions."""


@dataclass(frozen=True)
class PlottedPoint:
    """One point drawn on the figure (an agent or a prototype)."""

    label: str
    n_over_p: float
    l: float
    agent_class: str


@dataclass(frozen=True)
class PlotData:
    """What a figure shows, for tests and callers (points, not pixels).

    Attributes
    ----------
    agents, prototypes : tuple of PlottedPoint
        The labelled agent points and the marked prototypes, in drawing order.
    xlim, ylim : (float, float)
        Axis ranges.
    labels : tuple of str
        The texts drawn beside the agents: one per distinct position, the
        labels of the agents there one a line (``"ball x 4"`` for repeats).
    regions : ndarray of str, shape (GRID_SIZE, GRID_SIZE)
        Class of each shaded grid cell (row = l, column = n/p, from the
        bottom left).
    path : Path
        The file written.
    """

    agents: tuple[PlottedPoint, ...]
    prototypes: tuple[PlottedPoint, ...]
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    labels: tuple[str, ...]
    regions: np.ndarray[Any, np.dtype[np.str_]]
    path: Path


def _merged_labels(agents: Sequence[PlottedPoint]) -> dict[tuple[float, float], str]:
    """One text per distinct position: its labels in order, ``" x k"`` for repeats, one a line."""
    groups: dict[tuple[float, float], dict[str, int]] = {}
    for a in agents:
        counts = groups.setdefault((a.n_over_p, a.l), {})
        counts[a.label] = counts.get(a.label, 0) + 1
    return {
        pos: "\n".join(label if k == 1 else f"{label} x {k}" for label, k in counts.items())
        for pos, counts in groups.items()
    }


def _limits(values: Sequence[float], low: float, high: float, pad: float) -> tuple[float, float]:
    lo = min([low, *[v - pad for v in values]])
    hi = max([high, *[v + pad for v in values]])
    return float(lo), float(hi)


def plot_classification(
    rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    prototypes: Sequence[Prototype] = DEFAULT_PROTOTYPES,
    *,
    scale: tuple[float, float] = (1.0, 1.0),
    title: str = "Classification space (n/p, l)",
) -> PlotData:
    """Draw the classification space with the agents of ``rows`` and write it to ``path``.

    Parameters
    ----------
    rows : sequence of mapping
        Classification rows (:func:`cvatool.classify.classify_model`); each
        needs ``agent``, ``n_over_p``, ``l`` and ``class``.  Rows may carry
        ``label`` to override the point's text (default: ``agent``).
    path : str or Path
        Output file, ``.png``, ``.svg`` or ``.pdf``; written atomically.
    prototypes, scale
        The rule used for the rows (the regions are shaded with it).
    title : str
        Figure title.

    Returns
    -------
    PlotData
        The points, limits and shaded regions actually drawn.

    Raises
    ------
    OptionError
        If the extension is not one of :data:`PLOT_FORMATS`.
    """
    out = Path(path)
    if out.suffix.lower() not in PLOT_FORMATS:
        raise OptionError("plot_path", str(out), PLOT_FORMATS,
                          f"{out}: plot format must be one of {', '.join(PLOT_FORMATS)} "
                          "(by extension)")
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    from .. import io as cio

    agents = tuple(
        PlottedPoint(
            str(r.get("label", r["agent"])), float(r["n_over_p"]), float(r["l"]), str(r["class"])
        )
        for r in rows
    )
    protos = tuple(PlottedPoint(p.name, p.n_over_p, p.l, p.agent_class) for p in prototypes)
    xs = [a.n_over_p for a in agents] + [p.n_over_p for p in protos]
    ys = [a.l for a in agents] + [p.l for p in protos]
    xlim = _limits(xs, 0.0, 2.5, 0.3)
    xlim = (max(0.0, xlim[0]), xlim[1])
    ylim = _limits(ys, 0.5, 3.5, 0.5)
    ylim = (max(0.0, ylim[0]), ylim[1])

    gx = np.linspace(xlim[0], xlim[1], GRID_SIZE)
    gy = np.linspace(ylim[0], ylim[1], GRID_SIZE)
    mx, my = np.meshgrid(gx, gy)
    index, _ = classify_points(np.column_stack([mx.ravel(), my.ravel()]), prototypes, scale=scale)
    cls_of_proto = np.array([p.agent_class for p in prototypes])
    regions = cls_of_proto[index].reshape(GRID_SIZE, GRID_SIZE)
    codes = np.vectorize(CLASSES.index)(regions)

    fig = Figure(figsize=(8.0, 5.5))
    ax = fig.add_subplot()
    cmap = ListedColormap([CLASS_COLOURS[c] for c in CLASSES])
    ax.imshow(
        codes,
        origin="lower",
        extent=(xlim[0], xlim[1], ylim[0], ylim[1]),
        aspect="auto",
        cmap=cmap,
        vmin=-0.5,
        vmax=len(CLASSES) - 0.5,
        alpha=0.18,
        interpolation="nearest",
    )
    for i, p in enumerate(protos):
        ax.scatter([p.n_over_p], [p.l], marker="x", s=70, color=CLASS_COLOURS[p.agent_class])
        ax.annotate(  # alternate rows so that close prototypes' labels do not overlap
            p.label, (p.n_over_p, p.l), textcoords="offset points", xytext=(6, -12 - 10 * (i % 2)),
            fontsize=8, color="0.35", gid="prototype-label",
        )
    for a in agents:
        ax.scatter(
            [a.n_over_p], [a.l], marker="o", s=45, color=CLASS_COLOURS.get(a.agent_class, "k"),
            edgecolors="k", zorder=3,
        )
    texts = _merged_labels(agents)
    for (x, y), text in texts.items():
        # Neighbours on one lag row alternate above and below so that their labels do not meet.
        rank = sorted(px for px, py in texts if py == y).index(x)
        above = rank % 2 == 0
        ax.annotate(
            text, (x, y), textcoords="offset points", xytext=(4, 6 if above else -8),
            fontsize=8, gid="agent-label", verticalalignment="bottom" if above else "top",
        )
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("n/p (state dimension per output feature)")
    ax.set_ylabel("l (lag)")
    ax.set_title(title)
    handles = [Patch(color=CLASS_COLOURS[c], alpha=0.5, label=c) for c in CLASSES]
    ax.legend(handles=handles, loc="upper left", fontsize=8, title="class (shaded)")
    fig.tight_layout()
    # SVG keeps its text as text (searchable, editable) rather than glyph paths.
    with matplotlib.rc_context({"svg.fonttype": "none"}), cio.atomic_output(out) as tmp:
        fig.savefig(tmp, format=out.suffix.lower().lstrip("."))
    return PlotData(agents, protos, xlim, ylim, tuple(texts.values()), regions, out)
