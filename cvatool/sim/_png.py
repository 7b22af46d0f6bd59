"""PNG files from numpy images, with zlib from the standard library (no imaging dependency).

:func:`png` encodes an RGB image, :func:`png_indexed` a label image with its
palette (PNG colour type 3); both are what Foxglove's CompressedImage carries
(:mod:`cvatool.sim.foxglove`).
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from numpy.typing import NDArray

__all__ = ["png", "png_indexed"]


def _png(
    width: int,
    height: int,
    depth: int,
    colour_type: int,
    rows: NDArray[np.uint8],
    level: int,
    palette: bytes | None = None,
) -> bytes:
    """A PNG file of filtered ``rows`` (each row's filter byte first), zlib from the stdlib."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data))
            + kind
            + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
        )

    header = struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + (chunk(b"PLTE", palette) if palette is not None else b"")
        + chunk(b"IDAT", zlib.compress(rows.tobytes(), level))
        + chunk(b"IEND", b"")
    )


def png(rgb: NDArray[np.uint8], level: int = 1) -> bytes:
    """Encode an RGB image (H, W, 3) uint8 as PNG (zlib from the standard library).

    Every row uses PNG's ``Sub`` filter (each byte minus the same channel of
    the pixel to its left), which turns the flat colours of rendered views into
    runs of zeros: at zlib level 1 a camera frame takes about 0.4 ms and 2 KB.
    """
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an (H, W, 3) uint8 image, got {rgb.shape} {rgb.dtype}")
    h, w = rgb.shape[:2]
    flat = rgb.reshape(h, 3 * w)
    rows = np.empty((h, 1 + 3 * w), dtype=np.uint8)
    rows[:, 0] = 1  # filter type Sub
    rows[:, 1:4] = flat[:, :3]
    np.subtract(flat[:, 3:], flat[:, :-3], out=rows[:, 4:])  # modulo 256, as PNG wants
    return _png(w, h, 8, 2, rows, level)


def png_indexed(labels: NDArray[np.uint8], palette: NDArray[np.uint8], level: int = 1) -> bytes:
    """Encode a label image (H, W) uint8 as an indexed-colour PNG (PNG colour type 3).

    ``palette`` (N, 3) uint8 is the RGB of each label (N <= 256; every label
    must be below N).  Decoded, the image is ``palette[labels]``.  Rendered
    views are a few flat colours, so the labels themselves (filter type None)
    compress well: a camera frame takes about 0.1 ms and 1.3 KB at zlib level 1,
    a quarter of :func:`png`'s time (and no RGB image to make first).
    """
    if labels.ndim != 2 or labels.dtype != np.uint8:
        raise ValueError(f"expected an (H, W) uint8 label image, got {labels.shape} {labels.dtype}")
    if palette.ndim != 2 or palette.shape[1] != 3 or not 0 < len(palette) <= 256:
        raise ValueError(f"expected an (N, 3) palette with 1 <= N <= 256, got {palette.shape}")
    h, w = labels.shape
    rows = np.zeros((h, 1 + w), dtype=np.uint8)  # filter type None
    rows[:, 1:] = labels
    return _png(w, h, 8, 3, rows, level, np.ascontiguousarray(palette, np.uint8).tobytes())
