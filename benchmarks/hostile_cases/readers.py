"""Hostile files for every reader of the library: landmark files (.pts, .asf, .ljson), dataset
folders, boxes files, images and model files (issue 18, "readers").

Classes of input: numbers the parsers accept but the library does not expect (huge exponents,
long digit strings, NaN spellings, unicode digits), sizes that exhaust memory or time (declared
image sizes, declared array sizes, zip bombs, files past the byte limits), things that are not
regular files (FIFOs, devices, folders, symlink loops), bad bytes (BOMs, NUL bytes, other
encodings), deep JSON nesting, and odd archives (member names, compression, encryption, dtypes).
Each case writes its files into `folder` when the list is built; large files are sparse.
"""

import json
import os
import struct
import zlib
from pathlib import Path

import numpy as np

import aam
from aam.evaluation import read_boxes
from aam.model_file import read_model_file, write_model_file

from . import Case

__all__ = ["cases", "png_bytes", "zip_bytes", "npy_bytes"]

GOOD_PTS = "version: 1\nn_points: 3\n{\n10 20\n30 40\n50 10\n}\n"


# ---------------------------------------------------------------------------
# builders of hostile bytes

def png_bytes(width, height, *, bit_depth=8, color_type=2, idat=b"\0" * 16):
    """A PNG whose IHDR declares `width` x `height` (the image data is `idat`, compressed)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, color_type, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(idat))
            + chunk(b"IEND", b""))


def jpeg_bytes(width, height):
    """A JPEG whose SOF0 declares `width` x `height` (no image data)."""
    app0 = b"\xff\xe0" + struct.pack(">H", 16) + b"JFIF\0\x01\x01\0\0\x01\0\x01\0\0"
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 17, 8, height, width, 3) + b"\x01\x22\x00\x02\x11\x01\x03\x11\x01"
    return b"\xff\xd8" + app0 + sof + b"\xff\xd9"


def bmp_bytes(width, height):
    """A 24-bit BMP header declaring `width` x `height` (no pixels)."""
    info = struct.pack("<IiiHHIIiiII", 40, width, height, 1, 24, 0, 0, 2835, 2835, 0, 0)
    return b"BM" + struct.pack("<IHHI", 54, 0, 0, 54) + info


def tiff_bytes(width, height, *, big_endian=False):
    """A TIFF whose first IFD declares `width` x `height` (LONG tags, no strips)."""
    e = ">" if big_endian else "<"
    tags = [(256, 4, 1, width), (257, 4, 1, height), (258, 3, 1, 8), (259, 3, 1, 1), (262, 3, 1, 1),
            (273, 4, 1, 0), (277, 3, 1, 1), (278, 4, 1, height), (279, 4, 1, 0)]
    ifd = struct.pack(e + "H", len(tags))
    for tag, typ, count, value in tags:
        ifd += struct.pack(e + "HHII", tag, typ, count, value) if typ == 4 else \
            struct.pack(e + "HHIHH", tag, typ, count, value, 0)
    ifd += struct.pack(e + "I", 0)
    return (b"MM" if big_endian else b"II") + struct.pack(e + "HI", 42, 8) + ifd


def gif_bytes(width, height):
    """A GIF whose screen and image descriptors declare `width` x `height`."""
    return (b"GIF89a" + struct.pack("<HHBBB", width, height, 0, 0, 0)
            + b"\x2c" + struct.pack("<HHHHB", 0, 0, width, height, 0) + b"\x02\x02\x44\x01\x00\x3b")


def webp_bytes(width, height):
    """An extended (VP8X) WebP whose canvas is `width` x `height`."""
    vp8x = b"VP8X" + struct.pack("<I", 10) + b"\0\0\0\0" + (width - 1).to_bytes(3, "little") \
        + (height - 1).to_bytes(3, "little")
    return b"RIFF" + struct.pack("<I", 4 + len(vp8x)) + b"WEBP" + vp8x


def npy_bytes(shape, dtype="<f8", *, data=b"", header=None):
    """A .npy file declaring `shape` and `dtype` (followed by `data`, maybe shorter than declared)."""
    text = header if header is not None else repr({"descr": dtype, "fortran_order": False, "shape": tuple(shape)})
    if len(text) < 65000:                                  # format 1.0: a 2-byte header length
        text = text + " " * ((-(len(text) + 11)) % 64) + "\n"
        return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(text)) + text.encode("latin1") + data
    text = text + " " * ((-(len(text) + 13)) % 64) + "\n"   # format 2.0: 4 bytes
    return b"\x93NUMPY\x02\x00" + struct.pack("<I", len(text)) + text.encode("latin1") + data


def zip_bytes(members, *, method=8, flags=0, declared=None, raw=None):
    """A zip archive of ``(name, data)`` members written by hand, so that anything can be odd:
    the compression `method`, the `flags` (bit 0: encrypted), a `declared` uncompressed size;
    `raw` = ``(compressed body, crc, size)`` is used for every member instead of its data."""
    local, central, offset = [], [], 0
    for name, data in members:
        name = name.encode("utf-8")
        if raw is not None:
            body, crc, size = raw
        else:
            if method == 8:
                c = zlib.compressobj(9, zlib.DEFLATED, -15)
                body = c.compress(data) + c.flush()
            else:
                body = data
            size = len(data) if declared is None else declared
            crc = zlib.crc32(data)
        head = struct.pack("<IHHHHHIIIHH", 0x04034B50, 20, flags, method, 0, 0, crc, len(body), size, len(name), 0)
        central.append(struct.pack("<IHHHHHHIIIHHHHHII", 0x02014B50, 20, 20, flags, method, 0, 0, crc, len(body),
                                   size, len(name), 0, 0, 0, 0, 0, offset) + name)
        local += [head, name, body]
        offset += len(head) + len(name) + len(body)
    central = b"".join(central)
    end = struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, len(members), len(members), len(central), offset, 0)
    return b"".join(local) + central + end


def bomb_zip(n_members, values):
    """A zip of `n_members` members, each a .npy of `values` uint8 zeros: tiny on disk, huge inflated.

    The deflate stream is made once and shared by every member."""
    head = npy_bytes((values,), "|u1")
    c = zlib.compressobj(1, zlib.DEFLATED, -15)
    # after a full flush the compressor forgets what came before, so every full chunk of zeros
    # compresses to the same bytes: compress one and repeat it
    chunk = b"\0" * 2 ** 22
    prefix = c.compress(head) + c.flush(zlib.Z_FULL_FLUSH)
    block = c.compress(chunk) + c.flush(zlib.Z_FULL_FLUSH)
    n_full, rest = divmod(values, len(chunk))
    tail = c.compress(chunk[:rest]) + c.flush()
    crc = zlib.crc32(head)
    for _ in range(n_full):
        crc = zlib.crc32(chunk, crc)
    crc = zlib.crc32(chunk[:rest], crc)
    parts = [prefix] + [block] * n_full + [tail]
    return zip_bytes([(f"level{i}_bomb.npy", b"") for i in range(n_members)],
                     raw=(b"".join(parts), crc, len(head) + values))


def meta_npy(text):
    """The ``__meta__`` member: a 0-d unicode array holding `text`."""
    arr = np.array(text)
    return npy_bytes((), arr.dtype.str, data=arr.tobytes())


def model_zip(meta_text=None, extra=(), **kw):
    """A model-file-like zip with `meta_text` as ``__meta__`` (a minimal good one by default)."""
    if meta_text is None:
        meta_text = json.dumps({"format": "aam-model", "version": 1, "kind": "AAM", "n_points": 3})
    members = [("__meta__.npy", meta_npy(meta_text))] + list(extra)
    return zip_bytes(members, **kw)


# ---------------------------------------------------------------------------
# the cases

def cases(folder):
    folder = Path(folder)
    out = []

    def put(name, data):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            data = data.encode("utf-8")
        path.write_bytes(data)
        return str(path)

    def sparse(name, size):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:
            f.truncate(size)
        return str(path)

    def fifo(name):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        os.mkfifo(path)
        return str(path)

    def loop(name):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        os.symlink(path, path)            # a link to itself: ELOOP on open
        return str(path)

    def case(name, fn, expect="error"):
        out.append(Case(name, fn, expect))

    root = os.geteuid() == 0

    # -- .pts: numbers ---------------------------------------------------------
    def pts(points, n=None):
        body = "".join(f"{p}\n" for p in points)
        return f"version: 1\nn_points: {len(points) if n is None else n}\n{{\n{body}}}\n"

    pts_numbers = [
        ("exp_zero_huge", "0E1000000000000000000 5", "ok"),         # zero, whatever its exponent
        ("exp_zero_huge_neg", "0E-1000000000000000000 5", "ok"),
        ("exp_tiny", "1E-1000000000000000000 5", "ok"),             # rounds to 0, then 0 - 1
        ("exp_huge", "1E1000000000000000000 5", "error"),
        ("exp_huge_neg_value", "-7E999999999999999999 5", "error"),
        ("exp_many_digits", "1e" + "9" * 2000 + " 5", "error"),
        ("int_400_digits", "9" * 400 + " 5", "error"),               # beyond float64
        ("int_300_digits", "9" * 300 + " 5", "ok"),
        ("decimal_2000_digits", "0." + "1" * 2000 + " 5", "error"),  # past MAX_NUMBER_DIGITS
        ("int_5000_digits", "1" * 5000 + " 5", "error"),
        ("nan", "nan 5", "error"), ("NaN_upper", "NaN 5", "error"), ("minus_nan", "-nan 5", "error"),
        ("inf", "inf 5", "error"), ("Infinity", "Infinity 5", "error"), ("plus_inf", "+inf 5", "error"),
        ("nan_payload", "nan(123) 5", "error"),
        ("arabic_digits", "\u0661\u0662 \u0663", "error"), ("fullwidth_digits", "\uff11\uff12 3", "error"),
        ("devanagari_digits", "\u0967.\u0968 3", "error"),
        ("underscore", "1_000 5", "error"), ("hex", "0x10 5", "error"), ("sign_only", "- 5", "error"),
        ("double_sign", "+-1 5", "error"), ("dot_only", ". 5", "error"), ("comma_decimal", "1,5 5", "error"),
        ("exp_no_digits", "1e 5", "error"),
        ("leading_zeros", "0000000000000000000001.5 5", "ok"), ("plus_sign", "+1.5 +5", "ok"),
    ]
    for name, line, expect in pts_numbers:
        p = put(f"pts/{name}.pts", pts(["1 1", line]))
        case(f"pts number {name}", lambda p=p: aam.read_pts(p), expect)

    header_cases = [
        ("n_points_5000_digits", "version: 1\nn_points: " + "1" * 5000 + "\n{\n1 1\n}\n"),
        ("n_points_past_limit", "version: 1\nn_points: 100001\n{\n1 1\n}\n"),
        ("n_points_exp", "version: 1\nn_points: 1e3\n{\n1 1\n}\n"),
        ("n_points_unicode", "version: 1\nn_points: \u0661\n{\n1 1\n}\n"),
        ("version_huge_exp", "version: 1e999999999\nn_points: 1\n{\n1 1\n}\n"),
        ("version_zero_exp", "version: 0E1000000000000000000\nn_points: 1\n{\n1 1\n}\n"),
        ("version_long", "version: " + "1" * 200000 + "\nn_points: 1\n{\n1 1\n}\n"),
        ("version_nan", "version: nan\nn_points: 1\n{\n1 1\n}\n"),
    ]
    for name, text in header_cases:
        p = put(f"pts/{name}.pts", text)
        case(f"pts header {name}", lambda p=p: aam.read_pts(p))
    p = put("pts/many_tokens.pts", "version: 1\nn_points: 1\n{\n" + "1 " * 2_000_000 + "\n}\n")
    case("pts line of 2,000,000 values", lambda p=p: aam.read_pts(p))

    # -- text files: bytes and encodings ---------------------------------------
    text_cases = [
        ("empty", b"", "error"), ("bom_only", b"\xef\xbb\xbf", "error"),
        ("bom_good", b"\xef\xbb\xbf" + GOOD_PTS.encode(), "ok"),
        ("cr_only", GOOD_PTS.replace("\n", "\r").encode(), "ok"),
        ("crlf", GOOD_PTS.replace("\n", "\r\n").encode(), "ok"),
        ("nul_bytes", GOOD_PTS.replace("30 40", "30\x0040").encode(), "error"),
        ("utf16", GOOD_PTS.encode("utf-16"), "error"),
        ("latin1", GOOD_PTS.replace("version", "v\xe9rsion").encode("latin-1"), "error"),
        ("surrogate", GOOD_PTS.encode() + b"\xed\xa0\x80", "error"),
        ("only_newlines", b"\n" * 100000, "error"), ("only_cr", b"\r" * 100000, "error"),
        ("binary", bytes(range(256)) * 64, "error"),
        ("form_feeds", GOOD_PTS.replace(" ", "\x0c").encode(), "ok"),
    ]
    for name, data, expect in text_cases:
        p = put(f"text/{name}.pts", data)
        case(f"pts bytes {name}", lambda p=p: aam.read_pts(p), expect)

    # -- not regular files, for every reader ------------------------------------
    readers = [
        ("pts", aam.read_pts), ("asf", lambda p: aam.read_asf(p, (100, 100))), ("ljson", aam.read_ljson),
        ("json", aam.read_landmarks), ("boxes.json", read_boxes), ("png", aam.read_image),
        ("npz", aam.load_model), ("model.npz", read_model_file),
    ]
    for ext, reader in readers:
        kinds = {"fifo": fifo(f"special/fifo.{ext}"), "loop": loop(f"special/loop.{ext}"),
                 "folder": str((folder / f"special/folder.{ext}").resolve()),
                 "missing": str(folder / f"special/missing.{ext}"),
                 "dangling": str(folder / f"special/dangling.{ext}")}
        os.makedirs(kinds["folder"], exist_ok=True)
        if not os.path.lexists(kinds["dangling"]):
            os.symlink(folder / "special/nothing-here", kinds["dangling"])
        for kind, path in kinds.items():
            case(f"{ext} {kind}", lambda p=path, r=reader: r(p))
        for device in ("/dev/zero", "/dev/null", "/dev/urandom"):
            case(f"{ext} {device}", lambda p=device, r=reader: r(p))
        case(f"{ext} path with NUL", lambda r=reader, e=ext: r(str(folder / f"a\0b.{e}")))
        case(f"{ext} path is an int", lambda r=reader: r(12345))
        case(f"{ext} path is None", lambda r=reader: r(None))
        big = sparse(f"big/past_limit.{ext}", 3 * 2 ** 30)        # 3 GiB of holes
        case(f"{ext} 3 GiB file", lambda p=big, r=reader: r(p))
    locked = put("special/locked.pts", GOOD_PTS)
    os.chmod(locked, 0)
    case("pts permission denied", lambda: aam.read_pts(locked), "ok" if root else "error")
    p = sparse("big/past_text_limit.pts", 64 * 2 ** 20 + 1)
    case("pts one byte past MAX_TEXT_BYTES", lambda p=p: aam.read_pts(p))
    p = sparse("big/past_model_limit.npz", 2 ** 31 + 1)
    case("model one byte past MAX_MODEL_FILE_BYTES", lambda p=p: read_model_file(p))

    # -- .asf ------------------------------------------------------------------
    def asf(rows, n=None, host=None):
        body = "\n".join(rows)
        text = f"# test\n{len(rows) if n is None else n}\n{body}\n"
        return text + (f"{host}\n" if host else "")

    good_rows = ["0 0 0.1 0.2 0 2 1", "0 0 0.5 0.6 1 0 2", "0 0 0.9 0.2 2 1 0"]
    asf_cases = [
        ("count_5000_digits", asf(good_rows, n="7" * 5000), "error"),
        ("count_past_limit", asf(good_rows, n=100001), "error"),
        ("count_unicode", asf(good_rows, n="\u0663"), "error"),
        ("path_5000_digits", asf(["9" * 5000 + " 0 0.1 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("connect_5000_digits", asf([good_rows[0][:-1] + "1" * 5000] + good_rows[1:]), "error"),
        ("type_past_int64", asf(["0 9223372036854775808 0.1 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("path_past_int64", asf(["99999999999999999999 0 0.1 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("x_exp_huge", asf(["0 0 1E1000000000000000000 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("x_exp_zero_huge", asf(["0 0 0E1000000000000000000 0.2 0 2 1"] + good_rows[1:]), "ok"),
        ("x_2000_digits", asf(["0 0 0." + "1" * 2000 + " 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("x_nan", asf(["0 0 nan 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("x_arabic", asf(["0 0 \u0660.\u0661 0.2 0 2 1"] + good_rows[1:]), "error"),
        ("user_exp_huge", asf([r + " 1e99999999999999999999" for r in good_rows]), "error"),
        ("many_columns", asf(["0 0 0.1 0.2 0 2 1" + " 1" * 1_000_000] + good_rows[1:]), "error"),
        ("empty", "", "error"), ("nul", asf(good_rows).replace("0.5", "0\x005"), "error"),
        ("cr_only", asf(good_rows).replace("\n", "\r"), "ok"),
    ]
    for name, text, expect in asf_cases:
        p = put(f"asf/{name}.asf", text)
        case(f"asf {name}", lambda p=p: aam.read_asf(p, (100, 100)), expect)
    hosts = {"fifo": fifo("asf/host.fifo"), "zero": "/dev/zero", "bomb": put("asf/bomb.png", png_bytes(100000, 100000)),
             "folder": str(folder / "asf"), "nul": "a\0b.png", "loop": loop("asf/host_loop.png")}
    for name, host in hosts.items():
        p = put(f"asf/host_{name}.asf", asf(good_rows, host=host.replace("\0", "\\0") if name != "nul" else "x.png"))
        if name == "nul":
            p = put(f"asf/host_{name}.asf", asf(good_rows) + "a\0b.png\n")
        case(f"asf host image {name}", lambda p=p: aam.read_asf(p))

    # -- .ljson ----------------------------------------------------------------
    def ljson(points, **extra):
        return json.dumps({"version": 2, "labels": [], "landmarks": {"points": points, **extra}})

    deep = "[" * 100000 + "]" * 100000
    ljson_cases = [
        ("int_400_digits", '{"version": 2, "landmarks": {"points": [[1, ' + "9" * 400 + ']]}}', "error"),
        ("int_5000_digits", '{"version": 2, "landmarks": {"points": [[1, ' + "9" * 5000 + ']]}}', "error"),
        ("float_5000_digits", '{"version": 2, "landmarks": {"points": [[1, 0.' + "9" * 5000 + ']]}}', "error"),
        ("exp_huge", '{"version": 2, "landmarks": {"points": [[1, 1e1000000000000000000]]}}', "error"),
        ("exp_zero_huge", '{"version": 2, "landmarks": {"points": [[1, 0e1000000000000000000]]}}', "ok"),
        ("NaN", '{"version": 2, "landmarks": {"points": [[NaN, 1]]}}', "error"),
        ("Infinity", '{"version": 2, "landmarks": {"points": [[-Infinity, 1]]}}', "error"),
        ("nested_100000", '{"version": 2, "landmarks": {"points": ' + deep + '}}', "error"),
        ("nested_top", deep, "error"),
        ("nested_objects", '{"a":' * 100000 + "1" + "}" * 100000, "error"),
        ("nested_unclosed", "[" * 1_000_000, "error"),
        ("nested_in_string", json.dumps({"version": 2, "x": "[" * 100000, "landmarks": {"points": [[1, 2]]}}), "ok"),
        ("nested_65", '{"version": 2, "landmarks": {"points": [[1, 2]]}, "x": ' + "[" * 65 + "]" * 65 + "}", "error"),
        ("version_400_digits", '{"version": ' + "2" * 400 + ', "landmarks": {"points": []}}', "error"),
        ("version_string", '{"version": "2", "landmarks": {"points": []}}', "error"),
        ("version_true", '{"version": true, "landmarks": {"points": []}}', "error"),
        ("version_float", '{"version": 2.0, "landmarks": {"points": [[1, 2]]}}', "ok"),
        ("version_list", '{"version": [2], "landmarks": {"points": []}}', "error"),
        ("version_huge_string", '{"version": "' + "x" * 10_000_000 + '"}', "error"),
        ("points_dict", '{"version": 2, "landmarks": {"points": {"0": [1, 2]}}}', "error"),
        ("points_string", '{"version": 2, "landmarks": {"points": "[[1, 2]]"}}', "error"),
        ("points_3d", ljson([[1, 2, 3]]), "error"),
        ("point_huge_list", ljson([[0, 1]])[:-3] + ", [" + "1, " * 1_000_000 + "1]]}}", "error"),
        ("point_huge_string", ljson([["x", 1]]).replace('"x"', '"' + "x" * 10_000_000 + '"'), "error"),
        ("points_past_limit", ljson([[1, 2]] * 100001), "error"),
        ("points_bool", ljson([[True, False]]), "error"),
        ("connectivity_400_digits", '{"version": 2, "landmarks": {"points": [[1, 2]], "connectivity": [[0, '
         + "9" * 400 + ']]}}', "error"),
        ("connectivity_huge_float", ljson([[1, 2], [3, 4]], connectivity=[[0, 1e300]]), "error"),
        ("connectivity_nan", '{"version": 2, "landmarks": {"points": [[1, 2]], "connectivity": [[0, NaN]]}}',
         "error"),
        ("connectivity_strings", ljson([[1, 2], [3, 4]], connectivity=[["0", "1"]]), "error"),
        ("connectivity_ragged", ljson([[1, 2], [3, 4]], connectivity=[[0, 1], [1]]), "error"),
        ("connectivity_dict", ljson([[1, 2], [3, 4]], connectivity={"a": 1}), "error"),
        ("v3_groups_list", '{"version": 3, "groups": [1, 2]}', "error"),
        ("v3_group_not_object", '{"version": 3, "groups": {"a": [1, 2]}}', "error"),
        ("v3_huge_group_names", json.dumps({"version": 3, "groups": {f"g{i}": 1 for i in range(100000)}}), "error"),
        ("v1_groups_string", '{"version": 1, "groups": "abc"}', "error"),
        ("v1_landmark_not_object", '{"version": 1, "groups": [{"label": "a", "landmarks": [[1, 2]]}]}', "error"),
        ("v1_label_object", '{"version": 1, "groups": [{"label": {"a": 1}, "landmarks": [{"point": [1]}]}]}',
         "error"),
        ("v1_many_groups_past_limit", json.dumps({"version": 1, "groups": [
            {"label": str(i), "landmarks": [{"point": [1, 2]}] * 1000} for i in range(101)]}), "error"),
        ("top_string", '"hello"', "error"), ("top_null", "null", "error"), ("top_number", "1e999", "error"),
        ("empty", "", "error"), ("bom_good", "\ufeff" + ljson([[1, 2]]), "ok"),
        ("trailing_garbage", ljson([[1, 2]]) + " x", "error"),
        ("lone_surrogate_key", '{"version": 3, "groups": {"\\ud800": {"landmarks": {"points": [[1, 2]]}}}}', "ok"),
        ("duplicate_keys", '{"version": 2, "version": 7, "landmarks": {"points": []}}', "error"),
    ]
    for name, text, expect in ljson_cases:
        p = put(f"ljson/{name}.ljson", text)
        case(f"ljson {name}", lambda p=p: aam.read_ljson(p, return_connectivity=True), expect)
    p = put("ljson/group_arg.ljson", '{"version": 3, "groups": {"a": {"landmarks": {"points": [[1, 2]]}}}}')
    case("ljson group argument unhashable", lambda p=p: aam.read_ljson(p, group=["a"]))

    # -- boxes files -------------------------------------------------------------
    boxes_cases = [
        ("nested_100000", '{"boxes": {"a.jpg": ' + deep + "}}", "error"),
        ("nested_top", deep, "error"),
        ("int_400_digits", '{"a.jpg": [1, 2, 3, ' + "9" * 400 + "]}", "error"),
        ("int_5000_digits", '{"a.jpg": [1, 2, 3, ' + "9" * 5000 + "]}", "error"),
        ("exp_huge", '{"a.jpg": [1, 2, 3, 1e1000000000000000000]}', "error"),
        ("exp_zero_huge", '{"a.jpg": [0e1000000000000000000, 2, 3, 4]}', "ok"),
        ("nan", '{"a.jpg": [NaN, 2, 3, 4]}', "error"), ("negative_size", '{"a.jpg": [1, 2, -3, 4]}', "error"),
        ("boxes_not_object", '{"boxes": 5}', "error"), ("top_list", "[[1, 2, 3, 4]]", "error"),
        ("box_huge_list", '{"a.jpg": [' + "1, " * 1_000_000 + "1]}", "error"),
        ("box_huge_string", '{"a.jpg": "' + "x" * 10_000_000 + '"}', "error"),
        ("box_strings", '{"a.jpg": ["1", "2", "3", "4"]}', "error"),
        ("box_object", '{"a.jpg": {"x": 1}}', "error"),
        ("latin1", '{"\xe9.jpg": [1, 2, 3, 4]}'.encode("latin-1"), "error"),
        ("nul", '{"a.jpg": [1, 2, 3, 4]}\0', "error"), ("empty", "", "error"),
        ("bom_good", "\ufeff" + '{"a.jpg": [1, 2, 3, 4]}', "ok"), ("empty_object", "{}", "ok"),
        ("many", json.dumps({f"{i}.jpg": [1, 2, 3, 4] for i in range(100000)}), "ok"),
    ]
    for name, text, expect in boxes_cases:
        p = put(f"boxes/{name}.json", text)
        case(f"boxes {name}", lambda p=p: read_boxes(p), expect)

    # -- images ------------------------------------------------------------------
    image_cases = [
        ("png_100000", png_bytes(100000, 100000)), ("png_20000", png_bytes(20000, 20000)),
        ("png_2e31_wide", png_bytes(2 ** 31 - 1, 1)), ("png_zero", png_bytes(0, 0)),
        ("png_16bit_huge", png_bytes(50000, 50000, bit_depth=16)),
        ("jpeg_65000", jpeg_bytes(65000, 65000)), ("bmp_100000", bmp_bytes(100000, 100000)),
        ("bmp_topdown_100000", bmp_bytes(100000, -100000)), ("bmp_min_int", bmp_bytes(1, -2 ** 31)),
        ("tiff_100000", tiff_bytes(100000, 100000)), ("tiff_be_100000", tiff_bytes(100000, 100000, big_endian=True)),
        ("gif_65535", gif_bytes(65535, 65535)), ("webp_16m", webp_bytes(2 ** 24, 2 ** 24)),
        ("pnm_100000", b"P6\n100000 100000\n255\n"), ("pgm_comment", b"P5\n# c\n100000 # c\n100000\n255\n"),
        ("pam_100000", b"P7\nWIDTH 100000\nHEIGHT 100000\nDEPTH 3\nMAXVAL 255\nTUPLTYPE RGB\nENDHDR\n"),
        ("pfm_100000", b"PF\n100000 100000\n-1.0\n"),
        ("sunras_100000", struct.pack(">8I", 0x59A66A95, 100000, 100000, 24, 0, 1, 0, 0)),
        ("hdr_100000", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n"),
        ("empty", b""), ("random", bytes(np.random.default_rng(0).integers(0, 256, 5000, dtype=np.uint8))),
        ("text", b"hello, not an image\n"), ("png_truncated", png_bytes(64, 64)[:40]),
        ("png_signature_only", b"\x89PNG\r\n\x1a\n"), ("jpeg_soi_only", b"\xff\xd8"),
        ("jpeg_marker_loop", b"\xff\xd8" + b"\xff\xe1\x00\x02" * 100000),
        ("tiff_ifd_loop", b"II*\x00\x08\x00\x00\x00\x00\x00\x08\x00\x00\x00"),
    ]
    for name, data in image_cases:
        p = put(f"images/{name}.png", data)
        case(f"image {name}", lambda p=p: aam.read_image(p))
    p = put("images/good.png", png_bytes(4, 3, idat=(b"\0" + b"\x80" * 12) * 3))
    case("image a good 4 x 3 PNG", lambda p=p: aam.read_image(p), "ok")

    # -- dataset folders -----------------------------------------------------------
    d = folder / "dataset_bomb"
    put("dataset_bomb/a.png", png_bytes(100000, 100000))
    put("dataset_bomb/a.pts", GOOD_PTS)
    case("dataset with a PNG bomb", lambda d=d: aam.load_dataset(d))
    case("dataset with a PNG bomb, lazily", lambda d=d: aam.load_dataset(d, read_images=False)[0])
    d = folder / "dataset_fifo"
    put("dataset_fifo/a.png", png_bytes(4, 3, idat=(b"\0" + b"\x80" * 12) * 3))
    fifo("dataset_fifo/a.pts")
    case("dataset with a FIFO landmark file", lambda d=d: aam.load_dataset(d))
    d = folder / "dataset_loop"
    put("dataset_loop/a.png", png_bytes(4, 3, idat=(b"\0" + b"\x80" * 12) * 3))
    loop("dataset_loop/a.pts")
    case("dataset with a symlink loop", lambda d=d: aam.load_dataset(d))
    d = folder / "dataset_asf_fifo_image"
    fifo("dataset_asf_fifo_image/a.png")
    put("dataset_asf_fifo_image/a.asf", asf(good_rows))
    case("dataset with a FIFO image", lambda d=d: aam.load_dataset(d))
    d = folder / "dataset_deep_json"
    put("dataset_deep_json/a.png", png_bytes(4, 3, idat=(b"\0" + b"\x80" * 12) * 3))
    put("dataset_deep_json/a.ljson", deep)
    case("dataset with a deep ljson", lambda d=d: aam.load_dataset(d))
    case("dataset folder is a FIFO", lambda: aam.load_dataset(fifo("dataset.fifo")))
    case("dataset folder is a symlink loop", lambda: aam.load_dataset(loop("dataset.loop")))
    case("dataset folder is /dev/zero", lambda: aam.load_dataset("/dev/zero"))
    locked_dir = folder / "dataset_locked"
    locked_dir.mkdir()
    os.chmod(locked_dir, 0)
    case("dataset folder unreadable", lambda: aam.load_dataset(locked_dir), "error")

    # -- model files -----------------------------------------------------------------
    meta = {"format": "aam-model", "version": 1, "kind": "AAM", "n_points": 3}
    model_cases = [
        ("array_2e40_values", model_zip(extra=[("a.npy", npy_bytes((2 ** 40,), "<f8"))])),
        ("array_2e34_values", model_zip(extra=[("a.npy", npy_bytes((2 ** 17, 2 ** 17), "<f8"))])),
        ("array_past_limit_short", model_zip(extra=[("a.npy", npy_bytes((2 ** 28 + 1,), "|u1"))])),
        ("array_2e63", model_zip(extra=[("a.npy", npy_bytes((2 ** 62, 4), "<f8"))])),
        ("array_negative_shape", model_zip(extra=[("a.npy", npy_bytes((-1,), "<f8"))])),
        ("array_truncated_data", model_zip(extra=[("a.npy", npy_bytes((1000,), "<f8", data=b"\0" * 80))])),
        ("array_object", model_zip(extra=[("a.npy", npy_bytes((1,), "|O", data=b"\x80\x04N."))])),
        ("array_struct_object", model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
            {"descr": [("a", "|O")], "fortran_order": False, "shape": (1,)})))])),
        ("array_structured", model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
            {"descr": [("a", "<f8"), ("b", "<i4")], "fortran_order": False, "shape": (1,)}), data=b"\0" * 12))])),
        ("array_header_code", model_zip(extra=[("a.npy", npy_bytes((1,), header="__import__('os').system('true')"))])),
        ("array_header_huge", model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
            {"descr": "<f8", "fortran_order": False, "shape": (1,), "x": "y" * 100000})))])),
        ("array_header_not_dict", model_zip(extra=[("a.npy", npy_bytes((1,), header="[1, 2, 3]"))])),
        ("array_fortran_text", model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
            {"descr": "<f8", "fortran_order": "yes", "shape": (1,)})))])),
        ("array_shape_floats", model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
            {"descr": "<f8", "fortran_order": False, "shape": (1.5,)})))])),
        ("array_bad_dtype", model_zip(extra=[("a.npy", npy_bytes((1,), "<q9"))])),
        ("array_void", model_zip(extra=[("a.npy", npy_bytes((4,), "|V8", data=b"\0" * 32))])),
        ("array_datetime", model_zip(extra=[("a.npy", npy_bytes((1,), "<M8[s]", data=b"\0" * 8))])),
        ("not_npy_member", model_zip(extra=[("a.npy", b"just bytes")])),
        ("member_not_npy_name", model_zip(extra=[("readme.txt", b"hello")])),
        ("member_dotdot", model_zip(extra=[("../x.npy", npy_bytes((1,), "<f8", data=b"\0" * 8))])),
        ("member_absolute", model_zip(extra=[("/etc/x.npy", npy_bytes((1,), "<f8", data=b"\0" * 8))])),
        ("member_duplicate_meta", model_zip(extra=[("__meta__.npy", meta_npy(json.dumps({**meta, "kind": "ASM"})))])),
        ("member_duplicate", model_zip(extra=[("a.npy", npy_bytes((1,), "<f8", data=b"\0" * 8))] * 2)),
        ("member_nul_name", model_zip(extra=[("a\0b.npy", npy_bytes((1,), "<f8", data=b"\0" * 8))])),
        ("encrypted", model_zip(flags=1)), ("method_99", model_zip(method=99)), ("method_bzip2", model_zip(method=12)),
        ("declared_size_lie", model_zip(declared=2 ** 31)),
        ("meta_int_array", zip_bytes([("__meta__.npy", npy_bytes((3,), "<i8", data=b"\0" * 24))])),
        ("meta_bytes_array", zip_bytes([("__meta__.npy", npy_bytes((), "|S20", data=b'{"format": 1}'.ljust(20)))])),
        ("meta_2d_strings", zip_bytes([("__meta__.npy", npy_bytes((2, 1), "<U4", data=np.array(
            [["{}"], ["[]"]]).astype("<U4").tobytes()))])),
        ("meta_nested_100000", model_zip("[" * 100000 + "]" * 100000)),
        ("meta_nested_in_value", model_zip(json.dumps(meta)[:-1] + ', "x": ' + "[" * 100000 + "]" * 100000 + "}")),
        ("meta_int_5000_digits", model_zip(json.dumps(meta)[:-1] + ', "x": ' + "9" * 5000 + "}")),
        ("meta_version_400_digits", model_zip(json.dumps(meta).replace('"version": 1', '"version": ' + "1" * 400))),
        ("meta_kind_list", model_zip(json.dumps({**meta, "kind": ["AAM"]}))),
        ("meta_kind_object", model_zip(json.dumps({**meta, "kind": {"a": 1}}))),
        ("meta_format_list", model_zip(json.dumps({**meta, "format": ["aam-model"]}))),
        ("meta_not_json", model_zip("{not json")), ("meta_empty", model_zip("")),
        ("meta_nan_version", model_zip(json.dumps(meta).replace('"version": 1', '"version": NaN'))),
        ("meta_huge_kind", model_zip(json.dumps({**meta, "kind": "K"}).replace('"K"', '"' + "K" * 10_000_000 + '"'))),
        ("no_meta", zip_bytes([("a.npy", npy_bytes((1,), "<f8", data=b"\0" * 8))])),
        ("empty_zip", zip_bytes([])), ("empty_file", b""), ("text", b"hello"),
        ("truncated", model_zip()[:-10]), ("zip_garbage_end", model_zip() + b"\0" * 100),
        ("many_members", zip_bytes([(f"m{i}.npy", npy_bytes((0,), "<f8")) for i in range(20000)])),
        ("central_directory_lie", model_zip()[:-22] + struct.pack("<IHHHHIIH", 0x06054B50, 0, 0, 65535, 65535,
                                                                   2 ** 31, 0, 0)),
    ]
    # a file read_model_file reads (a zip with bytes after its end record, as zip tools allow)
    # but that holds no model load_model can build
    readable = {"zip_garbage_end"}
    for name, data in model_cases:
        p = put(f"models/{name}.npz", data)
        case(f"model {name}", lambda p=p: read_model_file(p), "ok" if name in readable else "error")
        case(f"load_model {name}", lambda p=p: aam.load_model(p))
    p = put("models/bomb_one.npz", bomb_zip(1, 2 ** 28 + 64))
    case("model zip bomb: one member past MAX_ARRAY_VALUES", lambda p=p: read_model_file(p))
    p = put("models/bomb_many.npz", bomb_zip(24, 2 ** 28 - 2 ** 20))
    case("model zip bomb: 24 members of 2^28 bytes", lambda p=p: read_model_file(p))
    good = folder / "models" / "good.npz"
    write_model_file(good, "AAM", {"n_points": 3}, {"mean": np.zeros((3, 2))})
    case("model a good file", lambda: read_model_file(good), "ok")
    case("model a good file, another kind", lambda: read_model_file(good, kind="ASM"))
    case("model kind argument unhashable", lambda: read_model_file(good, kind=[["AAM"]]))

    # -- the command line: one bad image does not stop a folder ----------------------
    images = folder / "cli_images"
    images.mkdir()
    (images / "a_bomb.png").write_bytes(png_bytes(100000, 100000))
    os.mkfifo(images / "b_fifo.png")
    (images / "c_tiff_bomb.tif").write_bytes(tiff_bytes(100000, 100000))
    model_path = folder / "cli_model.npz"

    def cli(*args):
        from aam.cli import main
        if not model_path.exists():
            data = aam.load_dataset(Path(aam.__file__).resolve().parents[1] / "data" / "synthetic" / "train")
            aam.ASM.train(data.images[:6], data.shapes[:6]).save(model_path)
        return main([str(a) for a in args])

    out_dir = folder / "cli_out"
    case("cli fit a folder with bombs and a FIFO", lambda: cli("fit", model_path, images, "--box", "10,10,50,50",
                                                                 "--out", out_dir, "--quiet"), "exit")
    case("cli fit --boxes nested 100000", lambda: cli("fit", model_path, images, "--boxes",
                                                      folder / "boxes/nested_100000.json", "--out", out_dir), "exit")
    case("cli fit --boxes FIFO", lambda: cli("fit", model_path, images, "--boxes", fifo("cli_boxes.json"),
                                             "--out", out_dir), "exit")
    case("cli fit model is a FIFO", lambda: cli("fit", fifo("cli_model.fifo.npz"), images, "--box", "1,1,5,5",
                                                "--out", out_dir), "exit")
    case("cli fit model is a zip bomb", lambda: cli("fit", folder / "models/bomb_one.npz", images, "--box",
                                                    "1,1,5,5", "--out", out_dir), "exit")
    return out


if __name__ == "__main__":           # list the cases
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        for c in cases(tmp):
            print(c.expect, c.name, sep="\t")
