"""The Foxglove topics of a whole log, encoded a block of rows at a time (vectorised).

:mod:`cvatool.sim.foxglove` builds one step's messages as dicts; serialising
them one by one costs about 100 us a step, as much as simulating it.  This
module makes the same messages for a block of rows with Arrow: each message
kind becomes a template once (the dict builder's output for sentinel values,
split where the sentinels are), and a block's messages are the templates'
parts joined with the block's columns as JSON numbers
(:mod:`cvatool.sim._json_template`), with no Python loop over rows.  Every
message parses to the dict builder's message for that row, each number
rounded to the decimals of its kind (:data:`DIGITS`: 1 um, 1e-9 of a
quaternion, 1e-4 pixel; tested).  These are display topics: the exact numbers
are the log's own.

Inputs are the log's contract columns: ``timestamp`` (ns), ``episode``, the
``y.<agent>.<name>`` features and the simulator's ``truth.*`` columns
(:data:`TRUTH`).  Without the truth columns only the calibration and the
annotations can be made.  The poses are the ``/tf`` frames (the numbers
themselves are the log's own ``/truth/<object>`` topics).

:func:`cvatool.sim.foxglove_mcap.foxglove_channels` gives a sim log's topics as
MCAP extra channels, encoded with this module block by block while the file is
written.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
from numpy.typing import NDArray

from ..errors import OptionError
from ..io import json_text as jt
from ..io._pool import POOL
from . import foxglove as fx
from ._foxglove_scene import yaw_transforms
from ._json_template import COMPACT, NSEC, SEC, T_SENTINEL, Template, sentinel
from ._json_template import DIGITS as DIGITS
from .render import PALETTE, TRAIL_SECONDS, Renderer, Snapshot
from .settings import Settings

FloatArray = NDArray[np.float64]
TRUTH: dict[str, tuple[str, ...]] = {
    "learner": ("x", "y", "theta"),
    "agent": ("x", "y", "theta"),
    "ball": ("x", "y", "vx", "vy"),
}
"""The ``truth.<object>.<name>`` columns the simulator writes (docs/contract.md, section 1)."""
RENDER_MODES: dict[str, str] = {"camera": "/camera/image", "top": "/top/image"}
"""What can be rendered into a log, and its topic: the learner's camera view, the top view."""


@dataclass(frozen=True)
class Block:
    """The messages of one topic in a block of rows.

    Attributes
    ----------
    rows : ndarray of int
        The block's row positions that have a message (in order).
    messages : pyarrow.BinaryArray
        Their JSON messages, one per entry of ``rows``.
    """

    rows: NDArray[np.int64]
    messages: pa.Array


class LogEncoder:
    """Encodes the Foxglove topics of a log's rows.

    Parameters
    ----------
    columns : sequence of str
        The log's columns.
    settings : Settings
        The simulator's settings (the log's ``cvatool.sim.settings``).
    render : sequence of str
        Pictures to draw from the truth, among :data:`RENDER_MODES`: ``camera``
        (``/camera/image``, the learner's camera view) and ``top``
        (``/top/image``, the top view with the ball's trail over the last
        :data:`~cvatool.sim.render.TRAIL_SECONDS`), each a PNG CompressedImage.

    Attributes
    ----------
    topics : dict of str to str
        The topics this log gets, with their schema names.

    Raises
    ------
    OptionError
        An unknown render mode (option ``render_mode``).
    ValueError
        Rendering without the ``truth.learner.*`` and ``truth.ball.*`` columns.
    """

    def __init__(
        self, columns: Sequence[str], settings: Settings, *, render: Sequence[str] = ()
    ) -> None:
        self.settings = settings
        self.render = check_render(render)
        cols = set(columns)
        self.features = [c for c in columns if c.startswith("y.") and c.count(".") == 2]
        self.objects = [
            o for o, names in TRUTH.items() if all(f"truth.{o}.{n}" in cols for n in names)
        ]
        self.has_truth = "learner" in self.objects and "ball" in self.objects
        self.agent = "agent" in self.objects
        if self.render and not self.has_truth:
            raise ValueError("rendering needs the truth.learner.* and truth.ball.* columns")
        topics = ["/camera/calibration", "/camera/annotations"]
        if self.has_truth:
            topics += ["/scene", "/tf", "/tf_static"]
        topics += [RENDER_MODES[m] for m in self.render]
        self.topics = {t: fx.TOPICS[t] for t in topics}
        self._renderer = Renderer(settings) if self.render else None
        self._trail_rows = max(1, round(TRAIL_SECONDS / settings.dt))
        self._patterns: dict[bytes, Template] = {}
        self._build_templates()

    def _build_templates(self) -> None:
        s = self.settings
        ts = fx.stamp(T_SENTINEL)
        stamps = {str(SEC): "sec", str(NSEC): "nsec"}
        self._calibration = Template(fx.calibration(s, T_SENTINEL), stamps)
        self._scene = Template(fx.scene(s, T_SENTINEL, agent=self.agent), stamps)
        self._mount = Template(fx.camera_mount(s, T_SENTINEL), stamps)
        v = {
            name: sentinel(k)
            for k, name in enumerate(
                ("lx", "ly", "lqz", "lqw", "ax", "ay", "aqz", "aqw", "bx", "by")
            )
        }
        slots = {**stamps, **{repr(val): name for name, val in v.items()}}
        agent = (v["ax"], v["ay"], v["aqz"], v["aqw"]) if self.agent else None
        kinds = {"x": "metre", "y": "metre", "qz": "quaternion", "qw": "quaternion"}
        self._tf = Template(
            yaw_transforms(
                ts, (v["lx"], v["ly"], v["lqz"], v["lqw"]), agent, (v["bx"], v["by"]), s
            ),
            slots,
            digits={name: DIGITS[kinds[name[1:]]] for name in v},
        )
        self._image: dict[str, tuple[Template, str]] = {}
        for mode in self.render:
            frame = fx.CAMERA if mode == "camera" else fx.TOP_VIEW
            message = fx.compressed_image(b"", T_SENTINEL, frame)
            message["data"] = "@DATA@"
            head, tail = json.dumps(message, separators=COMPACT).split('"@DATA@"')
            self._image[mode] = (Template(None, stamps, text=head), tail)

    def encode(
        self, table: Mapping[str, Any], start: int = 0, stop: int | None = None
    ) -> dict[str, Block]:
        """The messages of rows ``start:stop`` of ``table`` (a mapping of column arrays).

        ``/camera/calibration``, ``/scene`` and ``/tf_static`` come at each episode's first row
        (a row whose ``episode`` differs from the previous row's, and the
        table's first row); the other topics at every row, except rows whose
        truth is not finite (no ``/tf``, no picture then).  ``table`` holds
        whole columns (the top view's trail reaches back before ``start``).

        Raises
        ------
        ValueError
            On a negative timestamp.
        """
        n_all = len(table["timestamp"])
        stop = n_all if stop is None else stop
        times = np.asarray(table["timestamp"][start:stop], dtype=np.int64)
        n = len(times)
        if n and times.min() < 0:
            raise ValueError("a Foxglove timestamp cannot be negative")
        sec, nsec = np.divmod(times, 1_000_000_000)
        stamps = {"sec": sec, "nsec": nsec}
        episode = (
            np.asarray(table["episode"], dtype=np.int64)
            if "episode" in table
            else np.zeros(n_all, dtype=np.int64)
        )
        ep = episode[start:stop]
        before = episode[start - 1 : start] if start > 0 else ep[:1] - 1
        first = np.flatnonzero(np.diff(np.concatenate([before, ep])) != 0)
        out: dict[str, Block] = {}
        pick = {k: t[first] for k, t in stamps.items()}
        out["/camera/calibration"] = Block(first, self._calibration.fill(pick, len(first)))
        out["/camera/annotations"] = self._annotations(table, start, stop, stamps)
        if not self.has_truth:
            return out
        out["/scene"] = Block(first, self._scene.fill(pick, len(first)))
        out["/tf_static"] = Block(first, self._mount.fill(pick, len(first)))
        cols = {
            f"{o}.{k}": np.asarray(table[f"truth.{o}.{k}"][start:stop], dtype=np.float64)
            for o in self.objects
            for k in TRUTH[o]
        }
        need = ["learner.x", "learner.y", "learner.theta", "ball.x", "ball.y"]
        if self.agent:
            need += ["agent.x", "agent.y", "agent.theta"]
        ok = np.flatnonzero(np.all([np.isfinite(cols[c]) for c in need], axis=0))
        values = {
            "lx": cols["learner.x"],
            "ly": cols["learner.y"],
            "lth": cols["learner.theta"],
            "bx": cols["ball.x"],
            "by": cols["ball.y"],
        }
        values["lqz"], values["lqw"] = np.sin(values["lth"] / 2), np.cos(values["lth"] / 2)
        if self.agent:
            values.update(ax=cols["agent.x"], ay=cols["agent.y"], ath=cols["agent.theta"])
            values["aqz"], values["aqw"] = np.sin(values["ath"] / 2), np.cos(values["ath"] / 2)
        rows = {k: v[ok] for k, v in values.items()}
        rows.update({k: t[ok] for k, t in stamps.items()})
        out["/tf"] = Block(ok, self._tf.fill(rows, len(ok)))
        for mode in self.render:
            out[RENDER_MODES[mode]] = Block(
                ok, self._images(mode, table, episode, start, values, ok, stamps)
            )
        return out

    def _annotations(
        self,
        table: Mapping[str, Any],
        start: int,
        stop: int,
        stamps: Mapping[str, NDArray[np.int64]],
    ) -> Block:
        n = len(stamps["sec"])
        if not self.features:
            return Block(np.arange(n), self._pattern(b"", {}).fill(stamps, n))
        vals = np.column_stack(
            [np.asarray(table[c][start:stop], dtype=np.float64) for c in self.features]
        )
        seen = np.isfinite(vals)
        if len(self.features) < 63:  # each row's pattern as one integer: a fast 1-D unique
            bits = np.left_shift(1, np.arange(len(self.features), dtype=np.int64))
            codes, inverse = np.unique(seen.astype(np.int64) @ bits, return_inverse=True)
            keys = [int(c).to_bytes(8, "little") for c in codes.tolist()]
        else:
            packed, inverse = np.unique(np.packbits(seen, axis=1), axis=0, return_inverse=True)
            keys = [b"P" + p.tobytes() for p in packed]
        inverse = inverse.reshape(-1)
        # one template per pattern of observed features: the rows sorted by pattern, every
        # column's text made once in that order, each pattern's rows a slice of it
        order = np.argsort(inverse, kind="stable")
        bounds = np.searchsorted(inverse[order], np.arange(len(keys) + 1)).tolist()
        texts = {k: jt.int_text(t[order]) for k, t in stamps.items()}
        texts.update(
            {
                f"f{j}": jt.fixed_mantissa(vals[order, j], DIGITS["pixel"])
                for j in range(len(self.features))
            }
        )
        groups: list[pa.Array] = []
        for u, key in enumerate(keys):
            lo, hi = bounds[u], bounds[u + 1]
            cols = np.flatnonzero(seen[order[lo]])
            tmpl = self._pattern(key, {self.features[j]: j for j in cols.tolist()})
            groups.append(tmpl.join({k: texts[k][lo:hi] for k in tmpl.names}, hi - lo))
        back = np.empty_like(order)
        back[order] = np.arange(n)  # where each row's message is among the groups'
        messages = pc.take(pa.concat_arrays(groups, memory_pool=POOL), back, memory_pool=POOL)
        return Block(np.arange(n), messages)

    def _pattern(self, key: bytes, observed: Mapping[str, int]) -> Template:
        tmpl = self._patterns.get(key)
        if tmpl is None:
            feats = {c: sentinel(j) for c, j in observed.items()}
            slots = {
                str(SEC): "sec",
                str(NSEC): "nsec",
                **{repr(sentinel(j)): f"f{j}" for j in observed.values()},
            }
            tmpl = self._patterns[key] = Template(fx.image_annotations(feats, T_SENTINEL), slots)
        return tmpl

    def _images(
        self,
        mode: str,
        table: Mapping[str, Any],
        episode: NDArray[np.int64],
        start: int,
        values: Mapping[str, FloatArray],
        ok: NDArray[np.int64],
        stamps: Mapping[str, NDArray[np.int64]],
    ) -> pa.Array:
        """The PNG pictures of rows ``start + ok`` (camera: indexed colour; top: RGB)."""
        renderer = self._renderer
        assert renderer is not None
        head_tmpl, tail = self._image[mode]
        heads = head_tmpl.fill({k: t[ok] for k, t in stamps.items()}, len(ok)).to_pylist()
        n_rows = len(stamps["sec"])
        if mode == "top":
            k = self._trail_rows
            lo = max(0, start - k + 1)
            bx = np.asarray(table["truth.ball.x"][lo : start + n_rows], dtype=np.float64)
            by = np.asarray(table["truth.ball.y"][lo : start + n_rows], dtype=np.float64)
            seen = np.isfinite(bx) & np.isfinite(by)
            ep = episode[lo : start + n_rows]
        out = []
        for head, i in zip(heads, ok.tolist(), strict=True):
            agent = (
                (float(values["ax"][i]), float(values["ay"][i]), float(values["ath"][i]))
                if self.agent
                else None
            )
            snap = Snapshot(
                (float(values["lx"][i]), float(values["ly"][i]), float(values["lth"][i])),
                (float(values["bx"][i]), float(values["by"][i])),
                agent,
            )
            if mode == "camera":
                png = fx.png_indexed(renderer.camera_labels(snap), PALETTE)
            else:
                # the ball's positions over the trail's rows of this row's episode, oldest first
                j = start + i - lo
                w = slice(max(0, j - k + 1), j + 1)
                keep = seen[w] & (ep[w] == ep[j])
                trail = list(zip(bx[w][keep].tolist(), by[w][keep].tolist(), strict=True))
                png = fx.png(renderer.top(snap, trail))
            data = base64.b64encode(png).decode("ascii")
            out.append(head + f'"{data}"'.encode() + tail.encode())
        return pa.array(out, type=pa.binary())


def check_render(render: Sequence[str]) -> tuple[str, ...]:
    """The render modes asked for, in :data:`RENDER_MODES` order, each once.

    Raises
    ------
    OptionError
        An unknown mode (option ``render_mode``).
    """
    for mode in render:
        if mode not in RENDER_MODES:
            raise OptionError("render_mode", mode, tuple(RENDER_MODES))
    return tuple(m for m in RENDER_MODES if m in render)
