#!/usr/bin/env python3
"""Writes the decompression bombs of tests/data/fuzz/bombs/ (standard library
only): files of a few hundred bytes to a few KiB whose headers declare
20 000 × 20 000 px (0.4 Gpx: under the `image` crate's own 512 MiB default
limit, 1.96 GB of peak memory in `terranav signal` before the frame budget)
and 60 000 × 60 000 px (3.6 Gpx).

    python3 crates/terranav/tests/data/fuzz/make_bombs.py
"""
import os
import struct
import zlib

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bombs")
SIDES = (20_000, 60_000)


def png(w, h):
    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)  # 8-bit grey
    idat = zlib.compress(b"\0" * (w + 1) * 4, 9)  # the first 4 rows of zeros
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", idat) + chunk(b"IEND", b"")


def jpeg(w, h):
    """Baseline grey JPEG: one DC and one AC Huffman code; every block is
    'DC difference 0, end of block' (2 bits)."""
    seg = lambda marker, body: b"\xff" + marker + struct.pack(">H", len(body) + 2) + body
    dqt = seg(b"\xdb", b"\x00" + b"\x01" * 64)
    sof = seg(b"\xc0", struct.pack(">BHHB", 8, h, w, 1) + b"\x01\x11\x00")
    one_code = lambda cls_id, symbol: b"\x01" + b"\x00" * 15 + bytes([symbol])
    dht = seg(b"\xc4", b"\x00" + one_code(0, 0) + b"\x10" + one_code(1, 0))
    sos = seg(b"\xda", b"\x01\x01\x00\x00\x3f\x00")
    data = b"\x00" * 64  # 256 blocks of "00"
    return b"\xff\xd8" + dqt + sof + dht + sos + data + b"\xff\xd9"


def tiff(w, h, rows_per_strip=64):
    """Classic little-endian TIFF, 8-bit grey, Deflate strips of 64 rows; all
    strips share one real Deflate stream of 64 × w zero bytes."""
    strip = zlib.compress(b"\0" * (w * rows_per_strip), 9)
    n = (h + rows_per_strip - 1) // rows_per_strip
    entries = 9
    ifd_at = 8
    ifd_len = 2 + entries * 12 + 4
    offsets_at = ifd_at + ifd_len
    counts_at = offsets_at + 4 * n
    strip_at = counts_at + 4 * n
    e = lambda tag, typ, count, value: struct.pack("<HHII", tag, typ, count, value)
    short = lambda tag, v: struct.pack("<HHIHH", tag, 3, 1, v, 0)
    ifd = struct.pack("<H", entries) + b"".join([
        e(256, 4, 1, w),
        e(257, 4, 1, h),
        short(258, 8),
        short(259, 8),  # Deflate
        short(262, 1),  # MinIsBlack
        e(273, 4, n, offsets_at),
        short(277, 1),
        e(278, 4, 1, rows_per_strip),
        e(279, 4, n, counts_at),
    ]) + struct.pack("<I", 0)
    offsets = struct.pack(f"<{n}I", *([strip_at] * n))
    counts = struct.pack(f"<{n}I", *([len(strip)] * n))
    return b"II*\0" + struct.pack("<I", ifd_at) + ifd + offsets + counts + strip


def main():
    os.makedirs(OUT, exist_ok=True)
    for side in SIDES:
        for name, data in [
            (f"png_{side}x{side}.png", png(side, side)),
            (f"jpeg_{side}x{side}.jpg", jpeg(side, side)),
            (f"tiff_deflate_{side}x{side}.tif", tiff(side, side)),
        ]:
            with open(os.path.join(OUT, name), "wb") as f:
                f.write(data)
            print(name, len(data), "bytes")


if __name__ == "__main__":
    main()
