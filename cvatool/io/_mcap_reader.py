"""Reading the MCAP form of a log: streamed, in log-time order, fast, with salvage.

Where the messages come from (:mod:`cvatool.io._mcap_source`)
    A file written by cvatool (it has the ``cvatool.mcap`` layout record) is
    read front to back: its messages are in row order.  Any other file with a
    summary is read through its chunk index, chunks in order of their first
    log time, and messages are released in log-time order as soon as no
    unread chunk can hold an earlier one (so topic-ordered files read right,
    in memory bounded by the chunks that overlap in time).  A file without a
    usable summary (cut, or written without one) is read front to back and
    its messages sorted by log time at the end.

How chunks are split (:mod:`cvatool.io._mcap_split`)
    By their MessageIndex records with numpy, checked to tile each chunk
    exactly; else record by record.

How messages become rows (:mod:`cvatool.io._mcap_json`, :mod:`cvatool.io._mcap_rows`)
    Each channel's messages are decoded by a
    :class:`~cvatool.io._mcap_json.ChannelDecoder` (fast or reference, same
    answer), then grouped into rows.

Salvage
    At a cut, the complete chunks before it are read, and of the cut chunk
    what its codec still decodes; the last step seen there is dropped, since
    it may lack messages.

Batches are :class:`pyarrow.RecordBatch` of the contract's columns (null =
not observed); :meth:`McapLogReader.checked_batches` gives them the contract's
types and checks.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import IO, Any

import numpy as np
import pyarrow as pa

from ..contract import SPECIAL_COLUMNS, select_columns
from ..errors import LogError
from ._mcap_channels import Registry
from ._mcap_records import parse_metadata
from ._mcap_rows import Decoded, combine, concat, rows, tail, tail_start, to_batch, unify
from ._mcap_source import INT64_MAX, Piece, Source, _Cut
from ._mcap_split import Scratch, split
from ._select import resolve_globs
from ._threads import map_all
from ._validate import RowChecker, check_names, conform_arrow
from .mcap import SALVAGED_KEY

FOXGLOVE = "foxglove."
"""Schema names of Foxglove's well-known types (their channels are never the log's)."""
DECODE_BYTES = 1 << 25
"""Uncompressed record bytes decoded at a time (Arrow and numpy work on arrays this big)."""


class McapLogReader:
    """One pass over an MCAP log, yielding contract RecordBatches (or checked DataFrames).

    Parameters
    ----------
    path : str
        The log, for messages.
    stream : binary file object
        The MCAP bytes, at the start (seekable streams use the summary).
    globs : sequence of str, optional
        Column globs to keep (special columns always kept).
    salvage : bool
        Stop quietly at a cut or corruption instead of raising; then
        :attr:`salvaged` is the number of messages recovered.

    Attributes
    ----------
    metadata : dict of str to str
        The ``cvatool`` Metadata record (complete once iteration ends).
    salvaged : int or None
        Messages recovered before a cut, or None if the file was whole.
    """

    def __init__(
        self, path: str, stream: IO[bytes], globs: Sequence[str] | None, salvage: bool
    ) -> None:
        self.path = path
        self.globs = globs
        self.salvage = salvage
        self.salvaged: int | None = None
        self.reg = Registry(path)
        self.source = Source(path, stream, self.reg.record)
        self._keep: set[str] | None = None
        self._messages = 0
        self._scratch = Scratch()

    @property
    def metadata(self) -> dict[str, str]:
        """The ``cvatool`` Metadata record (complete once iteration ends)."""
        return self.reg.metadata

    def _open(self) -> None:
        self.source.open(lambda body: self.reg.take_metadata(*parse_metadata(body)))

    def layout_columns(self) -> list[str] | None:
        """The column list of cvatool's layout record, if the summary indexes it (no data read)."""
        self._open()
        return None if self.reg.layout is None else list(self.reg.layout)

    def other_topics(self) -> list[dict[str, Any]]:
        """The channels outside the contract (ignored): topic, schema, encodings, message count."""
        return self.reg.other_topics()

    def columns(self) -> list[str]:
        """Every column of the log as known so far, in table order."""
        return self.reg.columns()

    # -- decoding -------------------------------------------------------------------------

    def _decode(self, pieces: list[Piece]) -> tuple[Decoded, _Cut | None]:
        """Decode the contract messages of some pieces (file order kept).

        Returns the decoded messages and, if a piece was corrupt, its cut (the
        messages are then those of the pieces before it).
        """
        batch, cut = split(pieces, self.reg.record, self._scratch)
        cids = batch.channel.astype(np.int64)
        self.reg.count(cids)
        ch = self.reg.stream_of(cids)
        keep = ch >= 0
        episode = np.zeros(len(ch), dtype=np.int64)
        values: list[dict[str, np.ndarray]] = [{} for _ in self.reg.contract]
        chans = np.flatnonzero(np.bincount(ch[keep])).tolist()  # (as np.unique: no sort)
        sels = [np.flatnonzero(ch == c) for c in chans]

        def decode(c: int, sel: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
            return self.reg.contract[c].decoder.decode(batch.payloads(sel))

        # channel by channel, two at a time (Arrow lets go of the GIL); errors in channel order
        done = map_all(decode, chans, sels) if len(chans) > 1 else map(decode, chans, sels)
        for c, sel, (ep, fields) in zip(chans, sels, list(done), strict=True):
            episode[sel] = ep
            values[c] = fields
        out = Decoded(batch.log_time[keep], episode[keep], ch[keep], values, batch.partial[keep])
        return out, cut

    def _rows(self, d: Decoded, by_time: bool) -> dict[str, np.ndarray]:
        out = rows(d, [t.prefix for t in self.reg.contract], by_time)
        for col in out:
            if col not in ("", "episode"):
                self.reg.known.setdefault(col, None)
        self._messages += len(d)
        return out

    def _batch(self, row_data: dict[str, np.ndarray]) -> pa.RecordBatch:
        """A RecordBatch of the selected contract columns (null = not observed)."""
        names = self.columns()
        if self.reg.layout is not None:
            extra = [c for c in row_data if c not in ("", "episode") and c not in self.reg.layout]
            if extra:
                raise LogError(self.path, f"column {extra[0]!r} is not in the file's column list")
        if self._keep is None:
            check_names(self.path, names)
            self._keep = set(resolve_globs(self.path, names, self.globs))
        else:
            data = [c for c in names if c not in SPECIAL_COLUMNS]
            self._keep |= set(select_columns(data, list(self.globs or ["*"])))
            self._keep |= {c for c in names if c in SPECIAL_COLUMNS}
        return to_batch(self.path, row_data, names, self._keep, self.reg.synthesized)

    # -- the pass -------------------------------------------------------------------------

    def batches(self, chunk_rows: int | None = None) -> Iterator[pa.RecordBatch]:
        """Yield RecordBatches of exactly ``chunk_rows`` rows (the last may be shorter).

        With ``chunk_rows=None``, batches come as they are decoded (fewest
        copies).  Columns as in the contract (``timestamp`` unless
        synthesized, ``episode``, then the selected columns); null = not
        observed.  Rows are not yet checked for increasing timestamps
        (:meth:`checked_batches` does that).

        Raises
        ------
        LogError
            A cut or corrupt file (unless ``salvage``), a foreign file, or a
            message that breaks the contract.
        """
        pending: list[pa.RecordBatch] = []
        held = 0
        for group in self._row_groups():
            if not len(group[""]):
                continue
            if chunk_rows is None:
                yield self._batch(group)
                continue
            pending.append(self._batch(group))
            held += pending[-1].num_rows
            while held >= chunk_rows:
                table = combine(pending)
                yield table.slice(0, chunk_rows)
                rest = table.slice(chunk_rows)
                pending = [rest] if rest.num_rows else []
                held = rest.num_rows
        if held:
            yield combine(pending)

    def _row_groups(self) -> Iterator[dict[str, np.ndarray]]:
        """Rows group by group, in their final order; handles cuts and salvage."""
        src = self.source
        self._open()
        summary = src.summary
        indexed = summary is not None and self.reg.layout is None and bool(summary.chunks)
        if summary is not None and indexed:
            self.reg.schemas.update(summary.schemas)
            for cid, info in summary.channels.items():
                self.reg.channel(cid, info)
        held: list[Decoded] = []
        raw: list[Piece] = []
        size = 0
        cut: _Cut | None = None
        try:
            if indexed:
                for piece, horizon in src.indexed_pieces():
                    raw.append(piece)
                    size += piece.nbytes
                    if size < DECODE_BYTES and horizon != INT64_MAX:
                        continue
                    decoded, cut = self._decode(raw)
                    held.append(decoded)
                    raw, size = [], 0
                    if cut is not None:
                        raise cut
                    d = concat(held, len(self.reg.contract))
                    ready = d.t < np.uint64(horizon)
                    if ready.any():
                        yield self._rows(d.take(ready), by_time=True)
                    held = [d.take(~ready)] if not ready.all() else []
            else:
                for piece in src.pieces():
                    raw.append(piece)
                    size += piece.nbytes
                    if size < DECODE_BYTES:
                        continue
                    decoded, cut = self._decode(raw)
                    held.append(decoded)
                    raw, size = [], 0
                    if cut is not None:
                        raise cut
                    if self.reg.layout is None:
                        continue  # not cvatool's row order (as far as known): sorted at the end
                    d = concat(held, len(self.reg.contract))
                    done, rest = d.split_at(tail_start(d))  # the last step may go on
                    yield self._rows(done, by_time=False)
                    held = [rest]
        except _Cut as err:
            cut = err
        by_time = self.reg.layout is None  # (a stream shows its layout record only as it is read)
        if raw:
            decoded, late = self._decode(raw)
            held.append(decoded)
            cut = cut if late is None else late
        self._check_contract(cut)
        width = len(self.reg.contract)
        rest = concat(held, width) if held else Decoded.empty(width)
        if cut is not None:
            if indexed:  # what precedes the damaged chunk in log time is complete
                rest = rest.take(rest.t < np.uint64(cut.time or 0))
            elif by_time or rest.partial.any():
                rest = rest.take(~tail(rest, partial_only=not by_time))
            recovered = self._messages + len(rest)
            if not self.salvage or recovered == 0:
                self._fail(cut, recovered)
            self.salvaged = recovered
        if len(rest):
            yield self._rows(rest, by_time=by_time)

    def _check_contract(self, cut: _Cut | None) -> None:
        if self.reg.contract or (cut is not None and not self.reg.channels):
            return  # (cut before any channel: say it is cut)
        seen = ", ".join(sorted({t for t, _, _ in self.reg.channels.values()})[:5]) or "none"
        raise LogError(
            self.path,
            f"not a cvatool log: no /cmd, /obs/<agent> or /reward channel (channels: {seen})",
        )

    def _fail(self, cut: _Cut, recovered: int) -> None:
        hint = f" (salvage mode reads {recovered} messages)" if recovered else ""
        if cut.kind == "truncated" and self.source.complete == 0:
            problem = f"truncated MCAP: no complete chunk before byte {cut.at}{hint}"
        elif recovered:
            problem = f"{cut.kind} MCAP file after {recovered} messages (salvage mode reads them)"
        else:
            problem = f"{cut.kind} MCAP file at byte {cut.at}, with no log message before it"
        raise LogError(self.path, problem)

    def checked_batches(self, chunk_rows: int | None = None) -> Iterator[pa.RecordBatch]:
        """:meth:`batches` with the contract's types and checks (timestamps across batches too).

        Raises
        ------
        LogError
            As :meth:`batches`, and a table that breaks the contract (rows with
            equal timestamps in an episode, infinite values, ...), or no rows.
        """
        checker = RowChecker(self.path)
        for batch in self.batches(chunk_rows):
            batch = conform_arrow(self.path, batch, checker.rows)
            checker.check(batch)
            yield batch
        checker.finish()

    def read_table(self) -> pa.Table:
        """The whole log as one checked table (batches as decoded: the fewest copies)."""
        return unify(list(self.checked_batches()))


def read_columns(path: str, stream: IO[bytes]) -> tuple[list[str], dict[str, str]]:
    """Column names and metadata of an MCAP log (from its layout record, or its first rows)."""
    reader = McapLogReader(path, stream, None, salvage=True)
    names = reader.layout_columns()
    if names is None:
        for _ in reader.batches(1):
            break
        names = reader.columns()
    check_names(path, names)
    return names, dict(reader.metadata)


def salvage_metadata(reader: McapLogReader) -> dict[str, str]:
    """The log metadata, plus :data:`SALVAGED_KEY` when the reader stopped at a cut."""
    meta = dict(reader.metadata)
    if reader.salvaged is not None:
        meta[SALVAGED_KEY] = str(reader.salvaged)
    return meta
