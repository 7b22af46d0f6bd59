"""Write the conformance-style MCAP files of ``tests/data/mcap-conformance/`` (run from the repo).

The mcap repository's conformance set (``tests/conformance/data/``) writes a
few small inputs (one message, ten messages out of log-time order, one
attachment, one metadata record, a schemaless message, no data) with every
combination of writer features.  This script writes the same inputs, with
the same records as that suite's ``.json`` descriptions, through the ``mcap``
package's own :class:`mcap.writer.Writer`, for a dozen feature combinations
(chunked or not, chunk and message indexes, compression, repeated channels
and schemas, statistics, summary offsets).  None of them is a cvatool log, so
every reader must refuse each with one clear line and never crash.

    python tests/data/make_mcap_conformance.py [OUT_DIR]

The header's ``library`` field is fixed, so the bytes do not depend on the
installed mcap version's name; ``tests/test_cli_io.py`` checks that the
committed files are what this script writes.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from mcap.writer import CompressionType, IndexType, Writer

LIBRARY = "cvatool tests/data/make_mcap_conformance.py"
HERE = Path(__file__).resolve().parent / "mcap-conformance"

TEN = [(0, 0), (2, 1), (1, 2), (3, 3), (3, 4), (5, 5), (4, 6), (7, 7), (8, 8), (9, 9)]
"""TenMessages: (log_time = publish_time, sequence), out of log-time order as upstream."""


def _example_channel(w: Writer) -> int:
    schema = w.register_schema("Example", "c", bytes([4, 5, 6]))
    return w.register_channel("example", "a", schema, {"foo": "bar"})


def one_message(w: Writer) -> None:
    w.add_message(
        _example_channel(w), log_time=2, data=bytes([1, 2, 3]), publish_time=1, sequence=10
    )


def ten_messages(w: Writer) -> None:
    channel = _example_channel(w)
    for time, seq in TEN:
        w.add_message(
            channel, log_time=time, data=bytes([1, 2, 3]), publish_time=time, sequence=seq
        )


def one_attachment(w: Writer) -> None:
    w.add_attachment(
        create_time=1,
        log_time=2,
        name="myFile",
        media_type="application/octet-stream",
        data=bytes([1, 2, 3]),
    )


def one_metadata(w: Writer) -> None:
    w.add_metadata("myMetadata", {"foo": "bar"})


def one_schemaless_message(w: Writer) -> None:
    channel = w.register_channel("example", "text", 0, {})
    w.add_message(channel, log_time=2, data=bytes([1, 2, 3]), publish_time=1, sequence=10)


def no_data(w: Writer) -> None:
    """Nothing between the header and the footer."""


INPUTS: dict[str, Callable[[Writer], None]] = {
    "OneMessage": one_message,
    "TenMessages": ten_messages,
    "OneAttachment": one_attachment,
    "OneMetadata": one_metadata,
    "OneSchemalessMessage": one_schemaless_message,
    "NoData": no_data,
}

ALL_INDEXES = IndexType.ALL
NO_CHUNK_INDEX = IndexType.ALL & ~IndexType.CHUNK

VARIANTS: list[tuple[str, str, dict[str, object]]] = [
    # (input, feature label as in the upstream file names, Writer options)
    (
        "OneMessage",
        "",
        dict(
            use_chunking=False,
            index_types=IndexType.NONE,
            repeat_channels=False,
            repeat_schemas=False,
            use_statistics=False,
            use_summary_offsets=False,
        ),
    ),
    ("OneMessage", "ch-chx-mx-rch-rsh-st-sum", dict(compression=CompressionType.NONE)),
    ("OneMessage", "ch-chx-mx-rch-rsh-st-sum-zstd", dict(compression=CompressionType.ZSTD)),
    ("OneMessage", "ch-chx-mx-rch-rsh-st-sum-lz4", dict(compression=CompressionType.LZ4)),
    (
        "OneMessage",
        "ch-mx-st",
        dict(
            compression=CompressionType.NONE,
            index_types=NO_CHUNK_INDEX,
            repeat_channels=False,
            repeat_schemas=False,
            use_summary_offsets=False,
        ),
    ),
    (
        "TenMessages",
        "ch-chx-mx-rch-rsh-st-sum",
        dict(compression=CompressionType.NONE, chunk_size=40),
    ),
    ("TenMessages", "rch-rsh-st-sum", dict(use_chunking=False)),
    (
        "OneAttachment",
        "st-sum",
        dict(use_chunking=False, repeat_channels=False, repeat_schemas=False),
    ),
    (
        "OneMetadata",
        "",
        dict(
            use_chunking=False,
            index_types=IndexType.NONE,
            use_statistics=False,
            use_summary_offsets=False,
        ),
    ),
    ("OneSchemalessMessage", "ch-chx-mx-st-sum", dict(compression=CompressionType.ZSTD)),
    (
        "OneSchemalessMessage",
        "",
        dict(
            use_chunking=False,
            index_types=IndexType.NONE,
            use_statistics=False,
            use_summary_offsets=False,
        ),
    ),
    ("NoData", "st-sum", dict(use_chunking=False)),
]
"""A dozen (input, features, writer options) combinations."""


def variant_bytes(name: str, options: dict[str, object]) -> bytes:
    """The bytes of one input written with one set of writer options."""
    import io

    buf = io.BytesIO()
    writer = Writer(buf, **options)  # type: ignore[arg-type]
    writer.start(profile="", library=LIBRARY)
    INPUTS[name](writer)
    writer.finish()
    return buf.getvalue()


def file_name(name: str, features: str) -> str:
    """``<Input>/<Input>[-<features>].mcap``, the upstream layout."""
    return f"{name}/{name}{'-' + features if features else ''}.mcap"


def write_all(out: Path = HERE) -> list[Path]:
    """Write every variant below ``out``; return the paths."""
    paths = []
    for name, features, options in VARIANTS:
        path = out / file_name(name, features)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(variant_bytes(name, options))
        paths.append(path)
    return paths


if __name__ == "__main__":
    for written in write_all(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE):
        print(written)
