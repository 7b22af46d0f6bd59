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

__all__ = [
    "CLASS_COLOURS",
    "PLOT_FORMATS",
    "PlotData",
    "PlottedCloud",
    "PlottedPoint",
    "plot_classification",
]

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
class PlottedCloud:
    """One agent's bootstrap replicates on the figure (:mod:`cvatool.classify.bootstrap`).

    Attributes
    ----------
    label : str
        The agent's label (as its point's).
    points : tuple of (n/p, l, share)
        The distinct replicate points and their share of the replicates.
    ellipse : (x, y, width, height, angle_deg) or None
        The one-standard-deviation ellipse of (n/p, l) (Mahalanobis radius 1
        around the replicates' mean), None when the replicates do not spread
        in both coordinates.
    """

    label: str
    points: tuple[tuple[float, float, float], ...]
    ellipse: tuple[float, float, float, float, float] | None


ELLIPSE_RADIUS = 1.0
"""Mahalanobis radius of the clouds' ellipses (one standard deviation)."""
CLOUD_COLOURS = (
    "#1b9e77",
    "#d95f02",
    "#7570b3",
    "#e7298a",
    "#66a61e",
    "#e6ab02",
    "#a6761d",
    "#666666",
)
"""Colours of the agents' clouds (they are told apart from each other, not by class)."""


def _ellipse(
    mean: tuple[float, float], cov: np.ndarray[Any, Any]
) -> tuple[float, float, float, float, float] | None:
    c = np.asarray(cov, dtype=np.float64)
    if c.shape != (2, 2) or not np.all(np.isfinite(c)):
        return None
    vals, vecs = np.linalg.eigh(c)
    if vals[0] <= 1e-12 * max(vals[1], 1e-300):
        return None
    angle = float(np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1])))
    w, h = 2 * ELLIPSE_RADIUS * np.sqrt(vals[::-1])
    return float(mean[0]), float(mean[1]), float(w), float(h), angle


def cloud_of(label: str, summary: Any) -> PlottedCloud:
    """The cloud of a :class:`cvatool.classify.bootstrap.BootstrapSummary`."""
    b = max(int(summary.replicates), 1)
    pts = tuple((float(x), float(y), c / b) for x, y, c in summary.points)
    ell = None
    if pts:
        ell = _ellipse((summary.n_over_p_mean, summary.l_mean), summary.cov)
    return PlottedCloud(label, pts, ell)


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
    clouds : tuple of PlottedCloud
        The bootstrap clouds drawn (empty without).
    """

    agents: tuple[PlottedPoint, ...]
    prototypes: tuple[PlottedPoint, ...]
    xlim: tuple[float, float]
    ylim: tuple[float, float]
    labels: tuple[str, ...]
    regions: np.ndarray[Any, np.dtype[np.str_]]
    path: Path
    clouds: tuple[PlottedCloud, ...] = ()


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
    clouds: Sequence[tuple[str, Any]] | None = None,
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
    clouds : sequence of (label, BootstrapSummary), optional
        Bootstrap replicates to draw per agent: a bubble at each distinct
        replicate point (area proportional to its share; the agents' bubbles
        are set slightly apart along n/p where they share a point) and the
        one-standard-deviation ellipse of (n/p, l).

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
        raise OptionError(
            "plot_path",
            str(out),
            PLOT_FORMATS,
            f"{out}: plot format must be one of {', '.join(PLOT_FORMATS)} (by extension)",
        )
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
    drawn = tuple(cloud_of(label, sm) for label, sm in clouds or ())
    xs = [a.n_over_p for a in agents] + [p.n_over_p for p in protos]
    ys = [a.l for a in agents] + [p.l for p in protos]
    for c in drawn:
        xs += [x for x, _, _ in c.points]
        ys += [y for _, y, _ in c.points]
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

    fig = Figure(figsize=(10.0, 5.5) if drawn else (8.0, 5.5))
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
            p.label,
            (p.n_over_p, p.l),
            textcoords="offset points",
            xytext=(6, -12 - 10 * (i % 2)),
            fontsize=8,
            color="0.35",
            gid="prototype-label",
        )
    for a in agents:
        ax.scatter(
            [a.n_over_p],
            [a.l],
            marker="o",
            s=45,
            color=CLASS_COLOURS.get(a.agent_class, "k"),
            edgecolors="k",
            zorder=3,
        )
    _draw_clouds(ax, drawn)
    texts = _merged_labels(agents)
    for (x, y), text in texts.items():
        # Neighbours on one lag row alternate above and below so that their labels do not meet.
        rank = sorted(px for px, py in texts if py == y).index(x)
        above = rank % 2 == 0
        ax.annotate(
            text,
            (x, y),
            textcoords="offset points",
            xytext=(4, 6 if above else -8),
            fontsize=8,
            gid="agent-label",
            verticalalignment="bottom" if above else "top",
        )
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_xlabel("n/p (state dimension per output feature)")
    ax.set_ylabel("l (lag)")
    ax.set_title(title)
    handles: list[Any] = [Patch(color=CLASS_COLOURS[c], alpha=0.5, label=c) for c in CLASSES]
    if drawn:
        from matplotlib.lines import Line2D

        handles += [
            Line2D(
                [],
                [],
                marker="o",
                linestyle="--",
                color=CLOUD_COLOURS[i % len(CLOUD_COLOURS)],
                alpha=0.7,
                label=f"{c.label} (bootstrap)",
            )
            for i, c in enumerate(drawn)
        ]
    if drawn:  # beside the plane: the clouds may fill any corner
        ax.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=8,
            title="class (shaded);\nbootstrap: bubble\narea = share, 1-sd\nellipse",
            title_fontsize=8,
        )
    else:
        ax.legend(handles=handles, loc="upper left", fontsize=8, title="class (shaded)")
    fig.tight_layout()
    # SVG keeps its text as text (searchable, editable) rather than glyph paths.
    with matplotlib.rc_context({"svg.fonttype": "none"}), cio.atomic_output(out) as tmp:
        fig.savefig(tmp, format=out.suffix.lower().lstrip("."))
    return PlotData(agents, protos, xlim, ylim, tuple(texts.values()), regions, out, drawn)


def _draw_clouds(ax: Any, clouds: Sequence[PlottedCloud]) -> None:
    """Bubbles (area = share) and one-sd ellipses, one colour per agent."""
    from matplotlib.patches import Ellipse

    k = len(clouds)
    for i, c in enumerate(clouds):
        colour = CLOUD_COLOURS[i % len(CLOUD_COLOURS)]
        off = 0.03 * (i - (k - 1) / 2) if k > 1 else 0.0
        ax.scatter(
            [x + off for x, _, _ in c.points],
            [y for _, y, _ in c.points],
            s=[400 * share for _, _, share in c.points],
            color=colour,
            alpha=0.35,
            edgecolors="none",
            zorder=2,
            gid="bootstrap-cloud",
        )
        if c.ellipse is not None:
            x, y, w, h, angle = c.ellipse
            ax.add_patch(
                Ellipse(
                    (x, y),
                    w,
                    h,
                    angle=angle,
                    fill=False,
                    edgecolor=colour,
                    linestyle="--",
                    linewidth=1.2,
                    zorder=2,
                    gid="bootstrap-ellipse",
                )
            )
