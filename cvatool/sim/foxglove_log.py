"""The Foxglove topics of a whole log, encoded a block of rows at a time (vectorised).

:mod:`cvatool.sim.foxglove` builds one step's messages as dicts; serialising
them one by one costs about 100 us a step, as much as simulating it.  This
module makes the same JSON text for a block of rows with numpy: each message
kind becomes a template once (the dict builder's output for sentinel values,
split where the sentinels are), and a block's messages are the templates'
parts joined with the block's columns formatted as JSON numbers (``repr``, as
``json.dumps`` writes them).  Every message is, byte for byte, ``json.dumps``
of the dict builder's message for that row (tested).

Inputs are the log's contract columns: ``timestamp`` (ns), ``episode``, the
``y.<agent>.<name>`` features and the simulator's ``truth.*`` columns
(:data:`TRUTH`).  Without the truth columns only the calibration and the
annotations can be made.
"""

from __future__ import annotations

import base64
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import foxglove as fx
from .render import Renderer, Snapshot
from .settings import Settings

FloatArray = NDArray[np.float64]
TRUTH: dict[str, tuple[str, ...]] = {
    "learner": ("x", "y", "theta"),
    "agent": ("x", "y", "theta"),
    "ball": ("x", "y", "vx", "vy"),
}
"""The ``truth.<object>.<name>`` columns the simulator writes (docs/contract.md, section 1)."""

_SEC, _NSEC = 987_654_321, 123_456_789
_T_SENTINEL = _SEC * 1_000_000_000 + _NSEC


def _sentinel(k: int) -> float:
    """A float whose ``repr`` appears nowhere else in a message: (k + 0.5) * 1e300."""
    return (int(k) + 0.5) * 1e300


class _Template:
    """A message's JSON text with its slots as ``%r`` (floats) and ``%d`` (ints) fields.

    ``%r`` of a float is its shortest round-trip ``repr``, as ``json.dumps``
    writes it; the caller passes finite values only.
    """

    def __init__(self, message: Any, slots: Mapping[str, str], text: str | None = None,
                 ints: frozenset[str] = frozenset({"sec", "nsec"})) -> None:
        """``slots`` maps each sentinel's text to the name of the column it stands for."""
        text = json.dumps(message) if text is None else text
        pattern = "|".join(re.escape(k) for k in sorted(slots, key=len, reverse=True))
        pieces: list[str] = []
        self.names: list[str] = []
        pos = 0
        for m in re.finditer(rf"(?<![\d.])(?:{pattern})(?![\d.e])", text):
            name = slots[m.group(0)]
            pieces.append(text[pos:m.start()].replace("%", "%%"))
            pieces.append("%d" if name in ints else "%r")
            self.names.append(name)
            pos = m.end()
        pieces.append(text[pos:].replace("%", "%%"))
        self.format = "".join(pieces)

    def fill(self, values: Mapping[str, list[Any]], n: int) -> list[bytes]:
        """The ``n`` messages of rows whose slot values are given (one list per slot name)."""
        fmt = self.format
        if not self.names:
            return [fmt.encode()] * n
        return [(fmt % row).encode() for row in zip(*(values[k] for k in self.names),
                                                     strict=True)]


@dataclass(frozen=True)
class Block:
    """The messages of one topic in a block of rows.

    Attributes
    ----------
    rows : ndarray of int
        The block's row positions that have a message (in order).
    messages : list of bytes
        Their JSON messages.
    """

    rows: NDArray[np.int64]
    messages: list[bytes]


class LogEncoder:
    """Encodes the Foxglove topics of a log's rows.

    Parameters
    ----------
    columns : sequence of str
        The log's columns.
    settings : Settings
        The simulator's settings (the log's ``cvatool.sim.settings``).
    render : bool
        Also ``/camera/image``: the rendered camera view (PNG), from the truth.
    truth : bool
        Also the ``/truth/<object>`` PoseInFrame topics.

    Attributes
    ----------
    topics : dict of str to str
        The topics this log gets, with their schema names.
    """

    def __init__(self, columns: Sequence[str], settings: Settings, *, render: bool = False,
                 truth: bool = True) -> None:
        self.settings = settings
        cols = set(columns)
        self.features = [c for c in columns if c.startswith("y.") and c.count(".") == 2]
        self.objects = [o for o, names in TRUTH.items()
                        if all(f"truth.{o}.{n}" in cols for n in names)]
        self.has_truth = "learner" in self.objects and "ball" in self.objects
        self.agent = "agent" in self.objects
        if render and not self.has_truth:
            raise ValueError("rendering needs the truth.learner.* and truth.ball.* columns")
        self.render = render
        self.with_truth = truth and self.has_truth
        topics = ["/camera/calibration", "/camera/annotations"]
        if self.has_truth:
            topics += ["/scene", "/tf"]
        if self.with_truth:
            topics += [f"/truth/{o}" for o in self.objects]
        if render:
            topics.append("/camera/image")
        self.topics = {t: fx.TOPICS[t] for t in topics}
        self._renderer = Renderer(settings) if render else None
        self._patterns: dict[bytes, _Template] = {}
        self._build_templates()

    def _build_templates(self) -> None:
        s = self.settings
        ts = fx.stamp(_T_SENTINEL)
        stamps = {str(_SEC): "sec", str(_NSEC): "nsec"}
        self._calibration = _Template(fx.calibration(s, _T_SENTINEL), stamps)
        self._scene = _Template(fx.scene(s, _T_SENTINEL, agent=self.agent), stamps)
        v = {name: _sentinel(k) for k, name in enumerate(
            ("lx", "ly", "lqz", "lqw", "ax", "ay", "aqz", "aqw", "bx", "by", "lth", "ath",
             "bvx", "bvy"))}
        slots = {**stamps, **{repr(val): name for name, val in v.items()}}
        agent = (v["ax"], v["ay"], v["aqz"], v["aqw"]) if self.agent else None
        self._tf = _Template(fx._transforms(ts, (v["lx"], v["ly"], v["lqz"], v["lqw"]), agent,
                                            (v["bx"], v["by"]), s), slots)
        r = s.ball.radius
        self._truth = {
            "learner": _Template(fx._truth(ts, v["lx"], v["ly"], 0.0, v["lqz"], v["lqw"],
                                           {"x": v["lx"], "y": v["ly"], "theta": v["lth"]}),
                                 slots),
            "agent": _Template(fx._truth(ts, v["ax"], v["ay"], 0.0, v["aqz"], v["aqw"],
                                         {"x": v["ax"], "y": v["ay"], "theta": v["ath"]}),
                               slots),
            "ball": _Template(fx._truth(ts, v["bx"], v["by"], r, 0.0, 1.0,
                                        {"x": v["bx"], "y": v["by"], "vx": v["bvx"],
                                         "vy": v["bvy"]}), slots),
        }
        image = fx.image(np.zeros((1, 1, 3), np.uint8), _T_SENTINEL)
        image["data"] = "@DATA@"
        head, tail = json.dumps(image).split('"@DATA@"')
        self._image = (_Template(None, stamps, text=head), tail)

    def encode(self, table: Mapping[str, Any], start: int = 0, stop: int | None = None
               ) -> dict[str, Block]:
        """The messages of rows ``start:stop`` of ``table`` (a mapping of column arrays).

        ``/camera/calibration`` and ``/scene`` come at each episode's first row
        (a row whose ``episode`` differs from the previous row's, and the
        table's first row); the other topics at every row, except rows whose
        truth is not finite (no ``/tf``, ``/truth``, image then).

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
        episode = (np.asarray(table["episode"], dtype=np.int64) if "episode" in table
                   else np.zeros(n_all, dtype=np.int64))
        ep = episode[start:stop]
        before = episode[start - 1:start] if start > 0 else ep[:1] - 1
        first = np.flatnonzero(np.diff(np.concatenate([before, ep])) != 0)
        out: dict[str, Block] = {}
        pick = {k: t[first].tolist() for k, t in stamps.items()}
        out["/camera/calibration"] = Block(first, self._calibration.fill(pick, len(first)))
        out["/camera/annotations"] = self._annotations(table, start, stop, stamps)
        if not self.has_truth:
            return out
        out["/scene"] = Block(first, self._scene.fill(pick, len(first)))
        cols = {f"{o}.{k}": np.asarray(table[f"truth.{o}.{k}"][start:stop], dtype=np.float64)
                for o in self.objects for k in TRUTH[o]}
        need = ["learner.x", "learner.y", "learner.theta", "ball.x", "ball.y"]
        if self.agent:
            need += ["agent.x", "agent.y", "agent.theta"]
        ok = np.flatnonzero(np.all([np.isfinite(cols[c]) for c in need], axis=0))
        values = {"lx": cols["learner.x"], "ly": cols["learner.y"], "lth": cols["learner.theta"],
                  "bx": cols["ball.x"], "by": cols["ball.y"],
                  "bvx": cols["ball.vx"], "bvy": cols["ball.vy"]}
        values["lqz"], values["lqw"] = np.sin(values["lth"] / 2), np.cos(values["lth"] / 2)
        if self.agent:
            values.update(ax=cols["agent.x"], ay=cols["agent.y"], ath=cols["agent.theta"])
            values["aqz"], values["aqw"] = np.sin(values["ath"] / 2), np.cos(values["ath"] / 2)
        rows = {k: v[ok].tolist() for k, v in values.items()}
        rows.update({k: t[ok].tolist() for k, t in stamps.items()})
        out["/tf"] = Block(ok, self._tf.fill(rows, len(ok)))
        if self.with_truth:
            for o in self.objects:
                out[f"/truth/{o}"] = Block(ok, self._truth[o].fill(rows, len(ok)))
        if self.render:
            out["/camera/image"] = Block(ok, self._images(values, ok, stamps))
        return out

    def _annotations(self, table: Mapping[str, Any], start: int, stop: int,
                     stamps: Mapping[str, NDArray[np.int64]]) -> Block:
        n = len(stamps["sec"])
        if not self.features:
            return Block(np.arange(n), self._pattern(b"", {}).fill(
                {k: t.tolist() for k, t in stamps.items()}, n))
        vals = np.column_stack([np.asarray(table[c][start:stop], dtype=np.float64)
                                for c in self.features])
        seen = np.isfinite(vals)
        keys = np.packbits(seen, axis=1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        messages: list[bytes] = [b""] * n
        for u, key in enumerate(uniq):
            rows = np.flatnonzero(inverse == u)
            cols = np.flatnonzero(seen[rows[0]])
            tmpl = self._pattern(key.tobytes(), {self.features[j]: j for j in cols.tolist()})
            fill = {k: t[rows].tolist() for k, t in stamps.items()}
            fill.update({f"f{j}": vals[rows, j].tolist() for j in cols})
            for i, msg in zip(rows.tolist(), tmpl.fill(fill, len(rows)), strict=True):
                messages[i] = msg
        return Block(np.arange(n), messages)

    def _pattern(self, key: bytes, observed: Mapping[str, int]) -> _Template:
        tmpl = self._patterns.get(key)
        if tmpl is None:
            feats = {c: _sentinel(j) for c, j in observed.items()}
            slots = {str(_SEC): "sec", str(_NSEC): "nsec",
                     **{repr(_sentinel(j)): f"f{j}" for j in observed.values()}}
            tmpl = self._patterns[key] = _Template(fx.image_annotations(feats, _T_SENTINEL),
                                                   slots)
        return tmpl

    def _images(self, values: Mapping[str, FloatArray], ok: NDArray[np.int64],
                stamps: Mapping[str, NDArray[np.int64]]) -> list[bytes]:
        assert self._renderer is not None
        head, tail = self._image
        sec, nsec = stamps["sec"].tolist(), stamps["nsec"].tolist()
        out = []
        for i in ok.tolist():
            agent = ((float(values["ax"][i]), float(values["ay"][i]), float(values["ath"][i]))
                     if self.agent else None)
            snap = Snapshot((float(values["lx"][i]), float(values["ly"][i]),
                             float(values["lth"][i])),
                            (float(values["bx"][i]), float(values["by"][i])), agent)
            data = base64.b64encode(fx.png(self._renderer.camera(snap))).decode("ascii")
            out.append((head.format % (sec[i], nsec[i]) + f'"{data}"' + tail).encode())
        return out

