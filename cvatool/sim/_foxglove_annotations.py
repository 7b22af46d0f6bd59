"""foxglove.ImageAnnotations of a step's observed features, for :mod:`cvatool.sim.foxglove`.

Each agent's feature points, its outline and its name, in its colour, at the
camera model's pixel coordinates (Foxglove's convention too).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from ._foxglove_scene import Message, rgba, stamp

ANNOTATION_COLOURS: dict[str, tuple[float, float, float]] = {
    "ball": (1.0, 0.55, 0.0),
    "goal": (0.0, 0.9, 1.0),
    "line": (1.0, 0.2, 1.0),
    "agent": (0.3, 1.0, 0.2),
}
"""Annotation colour of each simulator agent (others cycle through :data:`EXTRA_COLOURS`)."""
EXTRA_COLOURS: tuple[tuple[float, float, float], ...] = (
    (1.0, 1.0, 0.3),
    (0.6, 0.6, 1.0),
    (1.0, 0.5, 0.5),
    (0.5, 1.0, 0.8),
)


def image_annotations(features: Mapping[str, float], t_ns: int) -> Message:
    """foxglove.ImageAnnotations of one step's observed features.

    Parameters
    ----------
    features : mapping of str to float
        Contract columns ``y.<agent>.<name>`` (pixels, camera-model convention);
        NaN or None = not observed, and nothing is drawn for it.
    t_ns : int

    Returns
    -------
    dict
        Per agent, in its colour: its feature points, its outline (the goal's
        four corners as a closed loop, the line's two ends and the opponent's
        two markers as a segment; a ring around a lone point such as the ball's
        centre) and its name at the first point.  The simulator's agents
        use the sim's feature names; any other agent's features pair up as
        ``<p>x``/``<p>y`` or ``x<p>``/``y<p>``.
    """
    ts = stamp(t_ns)
    by_agent: dict[str, dict[str, float]] = {}
    for col, value in features.items():
        parts = col.split(".")
        if len(parts) != 3 or parts[0] != "y" or value is None:
            continue
        v = float(value)
        if math.isfinite(v):
            by_agent.setdefault(parts[1], {})[parts[2]] = v
    points: list[Message] = []
    circles: list[Message] = []
    texts: list[Message] = []
    extra = 0
    for agent, feats in by_agent.items():
        if agent in ANNOTATION_COLOURS:
            rgb = ANNOTATION_COLOURS[agent]
        else:
            rgb = EXTRA_COLOURS[extra % len(EXTRA_COLOURS)]
            extra += 1
        pts, outline, loop = _shape(agent, feats)
        if not pts:
            continue
        colour = rgba(rgb)
        clear = rgba(rgb, 0.0)
        points.append(
            {
                "timestamp": ts,
                "type": 1,
                "points": [{"x": x, "y": y} for x, y in pts],
                "outline_color": colour,
                "outline_colors": [],
                "fill_color": colour,
                "thickness": 5.0,
            }
        )
        if len(outline) >= 2:
            points.append(
                {
                    "timestamp": ts,
                    "type": 2 if loop else 3,
                    "points": [{"x": x, "y": y} for x, y in outline],
                    "outline_color": colour,
                    "outline_colors": [],
                    "fill_color": clear,
                    "thickness": 2.0,
                }
            )
        elif len(pts) == 1:
            circles.append(
                {
                    "timestamp": ts,
                    "position": {"x": pts[0][0], "y": pts[0][1]},
                    "diameter": 14.0,
                    "thickness": 2.0,
                    "fill_color": clear,
                    "outline_color": colour,
                }
            )
        texts.append(
            {
                "timestamp": ts,
                "position": {"x": pts[0][0], "y": pts[0][1]},
                "text": agent,
                "font_size": 10.0,
                "text_color": colour,
                "background_color": rgba((0.0, 0.0, 0.0), 0.5),
            }
        )
    return {"timestamp": ts, "circles": circles, "points": points, "texts": texts}


def _shape(
    agent: str, f: dict[str, float]
) -> tuple[list[tuple[float, float]], list[tuple[float, float]], bool]:
    """(feature points, outline points, outline closed) of one agent's observed features."""

    def pick(*pairs: tuple[str, str]) -> list[tuple[float, float]]:
        return [(f[a], f[b]) for a, b in pairs if a in f and b in f]

    if agent == "goal" and set(f) >= {"xl", "xr", "yul", "yur", "ybl", "ybr"}:
        corners = pick(("xl", "yul"), ("xr", "yur"), ("xr", "ybr"), ("xl", "ybl"))
        return corners, corners, True
    if agent == "line":
        ends = pick(("xl", "yl"), ("xr", "yr"))
        return ends, ends if len(ends) == 2 else [], False
    if agent == "agent":
        marks = pick(("m1x", "m1y"), ("m2x", "m2y"))
        return marks, marks if len(marks) == 2 else [], False
    if agent == "ball":
        return pick(("xc", "yc")), [], False
    pairs = []
    for name in sorted(f):
        if name.endswith("x") and name[:-1] + "y" in f:
            pairs.append((name, name[:-1] + "y"))
        elif name.startswith("x") and "y" + name[1:] in f:
            pairs.append((name, "y" + name[1:]))
    pts = pick(*pairs)
    return pts, [], False
