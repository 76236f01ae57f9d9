"""The size an encoded image declares in its header, read without decoding it.

A PNG of a few hundred bytes can declare 100,000 x 100,000 pixels; a decoder given it
allocates first (or, past OpenCV's own limit, raises ``cv2.error``).  `declared_size` reads the
width and height from the header of the formats OpenCV decodes -- PNG, JPEG, BMP, TIFF
(and BigTIFF), GIF, WebP, PNM / PAM / PFM, Sun raster, Radiance HDR, JPEG 2000 and AVIF -- so
that `aam.validation.read_image` can refuse an image past ``MAX_IMAGE_PIXELS`` before any
pixel is allocated.  It reads only the bytes it is given and never loops more than a bounded
number of times.

Examples
--------
>>> import struct, zlib
>>> ihdr = struct.pack(">IIBBBBB", 100_000, 100_000, 8, 2, 0, 0, 0)
>>> png = b"\\x89PNG\\r\\n\\x1a\\n" + struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
>>> declared_size(png)
(100000, 100000)
>>> declared_size(b"not an image") is None
True
"""

from __future__ import annotations

import re
import struct

__all__ = ["declared_size"]

# JPEG markers that carry the frame size (SOF0..SOF15 but DHT, JPG and DAC).
_JPEG_SOF = {0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7, 0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF}
# A JPEG's frame header comes after a few APPn / DQT / DHT segments; walking more than this
# many is a hostile file (OpenCV's own limit then applies).
_MAX_SEGMENTS = 1000
_PNM_TOKEN = re.compile(rb"(?:\s|#[^\n]*\n?)*(\S+)")
_HDR_SIZE = re.compile(rb"\n([-+])([XY]) +(\d{1,12}) +([-+])([XY]) +(\d{1,12})")
# Where the size of formats that do not put it at a fixed place is looked for.
_SEARCH_BYTES = 1 << 16


def declared_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` as the header of encoded image `data` declares them, or None.

    None when the format is not one of those read here or the header is cut short; the
    decoder then decides.  The sizes are as written, not checked (they may be 0 or huge).
    """
    for sniff, read in _READERS:
        if sniff(data):
            try:
                return read(data)
            except (struct.error, ValueError, IndexError):
                return None
    return None


def _png(data):
    if data[12:16] != b"IHDR":
        return None
    return struct.unpack_from(">II", data, 16)


def _jpeg(data):
    i = 2
    for _ in range(_MAX_SEGMENTS):
        if i + 4 > len(data) or data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:                             # a fill byte
            i += 1
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:   # no length
            i += 2
            continue
        if marker in (0xD9, 0xDA):                     # end of image, or scan data before a frame
            return None
        if marker in _JPEG_SOF:
            height, width = struct.unpack_from(">HH", data, i + 5)
            return width, height
        length = struct.unpack_from(">H", data, i + 2)[0]
        if length < 2:
            return None
        i += 2 + length
    return None


def _bmp(data):
    header = struct.unpack_from("<I", data, 14)[0]
    if header == 12:                                   # OS/2 BITMAPCOREHEADER
        return struct.unpack_from("<HH", data, 18)
    width, height = struct.unpack_from("<ii", data, 18)
    return abs(width), abs(height)                     # a negative height is a top-down image


def _tiff(data):
    e = "<" if data[:2] == b"II" else ">"
    magic = struct.unpack_from(e + "H", data, 2)[0]
    if magic == 42:
        offset = struct.unpack_from(e + "I", data, 4)[0]
        count = struct.unpack_from(e + "H", data, offset)[0]
        entry, start, head = 12, offset + 2, e + "HHI"
    elif magic == 43:                                  # BigTIFF
        offset = struct.unpack_from(e + "Q", data, 8)[0]
        count = struct.unpack_from(e + "Q", data, offset)[0]
        entry, start, head = 20, offset + 8, e + "HHQ"
    else:
        return None
    found = {}
    for k in range(min(count, 4096)):
        at = start + k * entry
        tag, typ, _ = struct.unpack_from(head, data, at)
        if tag in (256, 257):
            value_at = at + struct.calcsize(head)
            fmt = {3: "H", 4: "I", 16: "Q"}.get(typ)
            if fmt is None:
                return None
            found[tag] = struct.unpack_from(e + fmt, data, value_at)[0]
            if len(found) == 2:
                return found[256], found[257]
    return None


def _gif(data):
    return struct.unpack_from("<HH", data, 6)


def _webp(data):
    chunk = data[12:16]
    if chunk == b"VP8X":
        return int.from_bytes(data[24:27], "little") + 1, int.from_bytes(data[27:30], "little") + 1
    if chunk == b"VP8L":
        bits = struct.unpack_from("<I", data, 21)[0]
        return (bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1
    if chunk == b"VP8 ":
        width, height = struct.unpack_from("<HH", data, 26)
        return width & 0x3FFF, height & 0x3FFF
    return None


def _pnm(data):
    head = data[:_SEARCH_BYTES]
    if head[:2] == b"P7":                              # PAM: WIDTH / HEIGHT lines up to ENDHDR
        fields = dict(re.findall(rb"^(WIDTH|HEIGHT)[ \t]+(\d{1,12})", head.split(b"ENDHDR")[0], re.M))
        return (int(fields[b"WIDTH"]), int(fields[b"HEIGHT"])) if len(fields) == 2 else None
    tokens = []
    at = 2
    while len(tokens) < 2:
        m = _PNM_TOKEN.match(head, at)
        if m is None:
            return None
        tokens.append(m.group(1))
        at = m.end()
    return int(tokens[0]), int(tokens[1])


def _sun(data):
    return struct.unpack_from(">II", data, 4)


def _hdr(data):
    m = _HDR_SIZE.search(data[:_SEARCH_BYTES])
    if m is None:
        return None
    first, second = int(m.group(3)), int(m.group(6))
    return (second, first) if m.group(2) == b"Y" else (first, second)


def _jpeg2000(data):
    at = data[:_SEARCH_BYTES].find(b"\xff\x4f\xff\x51")      # SOC then SIZ
    if at < 0:
        return None
    xsiz, ysiz, xosiz, yosiz = struct.unpack_from(">IIII", data, at + 8)
    return max(xsiz - xosiz, 0), max(ysiz - yosiz, 0)


def _avif(data):
    sizes = []
    at = data.find(b"ispe", 0, _SEARCH_BYTES)
    while at >= 0 and len(sizes) < 64:                  # the largest image: the full one, not a tile
        sizes.append(struct.unpack_from(">II", data, at + 8))
        at = data.find(b"ispe", at + 4, _SEARCH_BYTES)
    return max(sizes, key=lambda s: s[0] * s[1]) if sizes else None


_READERS = (
    (lambda d: d[:8] == b"\x89PNG\r\n\x1a\n", _png),
    (lambda d: d[:2] == b"\xff\xd8", _jpeg),
    (lambda d: d[:2] == b"BM", _bmp),
    (lambda d: d[:4] in (b"II*\0", b"MM\0*", b"II+\0", b"MM\0+"), _tiff),
    (lambda d: d[:6] in (b"GIF87a", b"GIF89a"), _gif),
    (lambda d: d[:4] == b"RIFF" and d[8:12] == b"WEBP", _webp),
    (lambda d: d[:1] == b"P" and d[1:2] in b"1234567Ff" and d[1:2] != b"", _pnm),
    (lambda d: d[:4] == b"\x59\xa6\x6a\x95", _sun),
    (lambda d: d[:2] == b"#?", _hdr),
    (lambda d: d[:4] == b"\xff\x4f\xff\x51" or d[4:8] == b"jP  ", _jpeg2000),
    (lambda d: d[4:8] == b"ftyp" and d[8:12] in (b"avif", b"avis", b"mif1", b"heic"), _avif),
)
