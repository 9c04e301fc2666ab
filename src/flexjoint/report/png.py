"""The figures' PNG encoder: the drawing matplotlib makes, written as an 8-bit RGBA PNG with one
filter ("up") on every row and one zlib pass (Pillow tries every filter on every row: the same
pixels at ~3× the encoding CPU; benchmarks/bench_figures.py)."""

from __future__ import annotations

import matplotlib
import numpy as np

__all__ = ["PNG_OPTIONS", "write_png"]

#: PNG encoder options: zlib level 1 (the same pixels; measured on the reproduction's 14 figures:
#: ~0.4 s less CPU than the default level 6 for ~10 % larger files)
PNG_OPTIONS = {"compress_level": 1}


def write_png(f, path, dpi) -> None:
    """Draw ``f`` as ``savefig(path, format="png", dpi=dpi)`` does (``savefig`` into the raw RGBA
    buffer: the same drawing, dpi, face colour) and write that buffer as an 8-bit RGBA PNG with the
    same metadata as matplotlib's (Software text, pixels per metre), encoded here: the "up" filter
    on every row (row minus the row above; a plot's rows repeat) and one zlib pass at
    :data:`PNG_OPTIONS`' level.

    Parameters
    ----------
    f : matplotlib.figure.Figure
        The figure.
    path : str or pathlib.Path
        The file written.
    dpi : float
        Resolution [dots per inch].
    """
    import io
    import struct
    import zlib

    f.savefig(io.BytesIO(), format="raw", dpi=dpi)
    a = np.asarray(f.canvas.buffer_rgba())  # (h, w, 4) uint8 of the drawing just made
    h, w, _ = a.shape
    rows = a.reshape(h, w * 4)
    filt = np.empty((h, w * 4 + 1), np.uint8)
    filt[:, 0] = 2  # PNG filter type 2, "up"
    filt[0, 1:] = rows[0]
    np.subtract(rows[1:], rows[:-1], out=filt[1:, 1:])  # modulo 256, as the filter is defined

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ppm = int(dpi / 0.0254 + 0.5)  # as Pillow writes matplotlib's dpi
    software = f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/".encode("latin-1")
    with open(path, "wb") as fh:
        fh.write(b"\x89PNG\r\n\x1a\n")
        fh.write(chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 6, 0, 0, 0)))  # 8 bit RGBA
        fh.write(chunk(b"tEXt", b"Software\0" + software))
        fh.write(chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)))
        fh.write(chunk(b"IDAT", zlib.compress(filt.tobytes(), PNG_OPTIONS["compress_level"])))
        fh.write(chunk(b"IEND", b""))
