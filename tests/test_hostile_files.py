"""Hostile files for every reader (issue 18): each a named error of the library, naming the file
and, past a limit, the limit -- never another exception, a hang or an allocation of what the
file declares.

The hostile bytes are built by the same functions as ``benchmarks/hostile_cases/readers.py``
(run there in child processes with time and memory limits); here each class of input is
checked in this process, message by message.
"""

import json
import os
import struct
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import aam
from aam.errors import AAMError, DatasetError, ImageError, LandmarkFileError, ModelFileError, ParameterTypeError
from aam.evaluation import read_boxes
from aam.files import read_file
from aam.limits import MAX_ARRAY_VALUES, MAX_IMAGE_PIXELS, MAX_MODEL_FILE_BYTES, MAX_POINTS, MAX_TEXT_BYTES
from aam.model_file import MAX_MODEL_MEMBERS, read_model_file, write_model_file
from conftest import SYNTHETIC

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from hostile_cases.readers import (bmp_bytes, bomb_zip, gif_bytes, jpeg_bytes, meta_npy, model_zip,  # noqa: E402
                                   npy_bytes, png_bytes, tiff_bytes, webp_bytes, zip_bytes)

GOOD_PTS = "version: 1\nn_points: 2\n{\n10 20\n30 40\n}\n"
DEEP = "[" * 100_000 + "]" * 100_000
ROOT_USER = hasattr(os, "geteuid") and os.geteuid() == 0
POSIX = pytest.mark.skipif(not hasattr(os, "mkfifo") or not os.path.exists("/dev/zero"),
                           reason="needs POSIX special files (FIFOs, /dev/zero)")


def write(path, data):
    path = Path(path)
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def pts(*lines, n=None):
    return f"version: 1\nn_points: {len(lines) if n is None else n}\n{{\n" + "".join(f"{s}\n" for s in lines) + "}\n"


def ljson(points_text):
    return '{"version": 2, "labels": [], "landmarks": {"points": ' + points_text + "}}"


# -- 1. numbers the parsers accept but the library does not expect -----------------------------

@pytest.mark.parametrize("token,value", [
    ("0E1000000000000000000", -1.0),            # decimal.InvalidOperation before
    ("-0e+999999999999999999999", -1.0),
    ("1E-1000000000000000000", -1.0),            # 1e-10^18 - 1 rounds to -1
    ("9" * 300, float("9" * 300) - 1),
])
def test_pts_far_exponents_and_long_integers_that_are_numbers(tmp_path, token, value):
    points = aam.read_pts(write(tmp_path / "a.pts", pts(f"{token} 5", "1 1")))
    assert points[0].tolist() == [value, 4.0]


@pytest.mark.parametrize("token,words", [
    ("1E1000000000000000000", "beyond the float64 range"),
    ("-7E999999999999999999", "beyond the float64 range"),
    ("9" * 400, "beyond the float64 range"),
    ("1e" + "9" * 2000, "MAX_NUMBER_DIGITS"),
    ("0." + "1" * 2000, "MAX_NUMBER_DIGITS"),
    ("1" * 5000, "MAX_NUMBER_DIGITS"),           # int() refuses 4300 digits: a ValueError before
    ("\u0661\u0662", "not a number"),             # Arabic-Indic digits: float() reads them
    ("\uff11\uff12", "not a number"),             # fullwidth
    ("1_000", "not a number"), ("0x10", "not a number"), ("+-1", "not a number"),
    ("nan", "not finite"), ("-Infinity", "not finite"), ("nan(1)", "not a number"),
])
def test_pts_numbers_the_format_does_not_write(tmp_path, token, words):
    path = write(tmp_path / "a.pts", pts("1 1", f"{token} 5"))
    with pytest.raises(LandmarkFileError, match=words) as info:
        aam.read_pts(path)
    assert info.value.path == str(path) and info.value.line == 5
    assert len(str(info.value)) < 1500


@pytest.mark.parametrize("header,words", [
    ("n_points: " + "1" * 5000, "n_points"),
    (f"n_points: {MAX_POINTS + 1}", "MAX_POINTS"),
    ("n_points: \u0663", "n_points"),
    ("version: " + "1" * 100_000 + "\nn_points: 1", "unsupported version"),
    ("version: 0E1000000000000000000\nn_points: 1", "unsupported version"),
])
def test_pts_header_numbers(tmp_path, header, words):
    path = write(tmp_path / "a.pts", f"{header}\n{{\n1 1\n}}\n")
    with pytest.raises(LandmarkFileError, match=words) as info:
        aam.read_pts(path)
    assert len(str(info.value)) < 300


ASF_ROWS = ["0 0 0.1 0.2 0 2 1", "0 0 0.5 0.6 1 0 2", "0 0 0.9 0.2 2 1 0"]


@pytest.mark.parametrize("count,row,words", [
    ("7" * 5000, ASF_ROWS[0], "number of model points"),
    (str(MAX_POINTS + 1), ASF_ROWS[0], "MAX_POINTS"),
    ("3", "9" * 5000 + " 0 0.1 0.2 0 2 1", "MAX_NUMBER_DIGITS"),
    ("3", "0 0 1E1000000000000000000 0.2 0 2 1", "beyond the float64 range"),
    ("3", "0 0 \u0660.\u0661 0.2 0 2 1", "not a number"),
    ("3", "0 0 0.1 0.2 0 2 1" + " 1" * 1_000_000, "columns, got more than 10"),
    ("3", "0 9223372036854775808 0.1 0.2 0 2 1", "point type 9223372036854775808 is beyond 64 bits"),  # OverflowError
    ("3", "99999999999999999999 0 0.1 0.2 0 2 1", "path number .* is beyond 64 bits"),
])
def test_asf_numbers_and_columns(tmp_path, count, row, words):
    text = f"# x\n{count}\n" + "\n".join([row] + ASF_ROWS[1:]) + "\n"
    with pytest.raises(LandmarkFileError, match=words):
        aam.read_asf(write(tmp_path / "a.asf", text), (100, 100))


def test_asf_zero_with_a_far_exponent_is_zero(tmp_path):
    text = "# x\n3\n" + "\n".join(["0 0 0E1000000000000000000 0.2 0 2 1"] + ASF_ROWS[1:]) + "\n"
    assert aam.read_asf(write(tmp_path / "a.asf", text), (100, 100))[0].tolist() == [0.0, 20.0]


@pytest.mark.parametrize("points,words", [
    ("[[1, " + "9" * 400 + "]]", "not finite"),                  # OverflowError before
    ("[[1, " + "9" * 5000 + "]]", "MAX_NUMBER_DIGITS"),          # ValueError (4300 digits) before
    ("[[1, 0." + "9" * 5000 + "]]", "MAX_NUMBER_DIGITS"),
    ("[[1, 1e1000000000000000000]]", "not finite"),
    ("[[NaN, 1]]", "not finite"), ("[[-Infinity, 1]]", "not finite"),
    ("[[true, false]]", "non-number"),
    ('[["' + "x" * 1_000_000 + '", 1]]', "non-number"),
])
def test_ljson_numbers(tmp_path, points, words):
    path = write(tmp_path / "a.ljson", ljson(points))
    with pytest.raises(LandmarkFileError, match=words) as info:
        aam.read_ljson(path)
    assert str(path) in str(info.value) and len(str(info.value)) < 500


@pytest.mark.parametrize("edges,words", [
    ("[[0, " + "9" * 400 + "]]", "not a list of"),
    ("[[0, 1e300]]", "beyond the 2 points"),
    ("[[0, NaN]]", "non-integers"),
    ('[["0", "1"]]', "not a list of"),                             # strings were converted before
    ("[[0, 1], [1]]", "not a list of"),
    ('{"a": 1}', "not a list of"),
])
def test_ljson_connectivity(tmp_path, edges, words):
    text = '{"version": 2, "landmarks": {"points": [[1, 2], [3, 4]], "connectivity": ' + edges + "}}"
    with pytest.raises(LandmarkFileError, match=words):
        aam.read_ljson(write(tmp_path / "a.ljson", text), return_connectivity=True)


@pytest.mark.parametrize("text", [
    DEEP,                                                        # RecursionError before
    ljson(DEEP),
    '{"a":' * 100_000 + "1" + "}" * 100_000,
    "[" * 1_000_000,
    ljson("[[1, 2]]")[:-1] + ', "x": ' + "[" * 65 + "]" * 65 + "}",   # one level past the limit
])
def test_deep_json_is_refused_in_every_reader(tmp_path, text):
    ljson_path = write(tmp_path / "a.ljson", text)
    with pytest.raises(LandmarkFileError, match="MAX_JSON_DEPTH") as info:
        aam.read_ljson(ljson_path)
    assert info.value.line == 1
    with pytest.raises(AAMError, match=r"boxes.json, line 1: nested deeper than 64 .*MAX_JSON_DEPTH"):
        read_boxes(write(tmp_path / "boxes.json", text))
    with pytest.raises(ModelFileError, match="metadata is nested deeper .*MAX_JSON_DEPTH"):
        read_model_file(write(tmp_path / "m.npz", model_zip(text)))


def test_brackets_inside_strings_do_not_count(tmp_path):
    doc = {"version": 2, "x": "[" * 100_000, "landmarks": {"points": [[1, 2]]}}
    assert aam.read_ljson(write(tmp_path / "a.ljson", json.dumps(doc))).tolist() == [[2.0, 1.0]]
    nested_64 = ljson("[[1, 2]]")[:-1] + ', "x": ' + "[" * 62 + "]" * 62 + "}"   # 64 with the outer {}
    assert aam.read_ljson(write(tmp_path / "b.ljson", nested_64)).shape == (1, 2)


def test_deep_json_line_is_named(tmp_path):
    with pytest.raises(LandmarkFileError) as info:
        aam.read_ljson(write(tmp_path / "a.ljson", '{\n"version": 2,\n"x": ' + "[" * 100 + "\n"))
    assert info.value.line == 3


@pytest.mark.parametrize("text,words", [
    ('{"a.jpg": [1, 2, 3, ' + "9" * 400 + "]}", "not a valid"),      # OverflowError before
    ('{"a.jpg": [1, 2, 3, ' + "9" * 5000 + "]}", "MAX_NUMBER_DIGITS"),
    ('{"a.jpg": [1, 2, 3, 1e1000000000000000000]}', "not a valid"),
    ('{"a.jpg": [NaN, 2, 3, 4]}', "not a valid"),
    ('{"a.jpg": ["1", "2", "3", "4"]}', "not a valid"),              # strings were converted before
    ('{"a.jpg": [true, 1, 1, 1]}', "not a valid"),
    ('{"a.jpg": "' + "x" * 1_000_000 + '"}', "not a valid"),
])
def test_boxes_numbers(tmp_path, text, words):
    with pytest.raises(AAMError, match=words) as info:
        read_boxes(write(tmp_path / "boxes.json", text))
    assert "boxes.json" in str(info.value) and len(str(info.value)) < 500


def test_boxes_zero_with_a_far_exponent_and_a_bom(tmp_path):
    boxes = read_boxes(write(tmp_path / "b.json", '\ufeff{"a.jpg": [0e1000000000000000000, 2, 3, 4]}'))
    assert boxes["a"].tolist() == [0.0, 2.0, 3.0, 4.0]


@pytest.mark.parametrize("meta,words", [
    ('{"format": "aam-model", "version": 1, "kind": "AAM", "x": ' + "9" * 5000 + "}", "MAX_NUMBER_DIGITS"),
    ('{"format": "aam-model", "version": ' + "1" * 400 + ', "kind": "AAM"}', "beyond 64 bits"),   # OverflowError later
    ('{"format": "aam-model", "version": NaN, "kind": "AAM"}', "format version nan"),
    ('{"format": "aam-model", "version": true, "kind": "AAM"}', "format version True"),
    ('{"format": "aam-model", "version": 1, "kind": ["AAM"]}', "is not a name"),      # unhashable
    ('{"format": "aam-model", "version": 1, "kind": "' + "K" * 10_000 + '"}', "is not a name"),
    ('{"format": ["aam-model"], "version": 1, "kind": "AAM"}', "not an aam model file"),
])
def test_model_metadata_numbers_and_kinds(tmp_path, meta, words):
    path = write(tmp_path / "m.npz", model_zip(meta))
    for reader in (read_model_file, aam.load_model):
        with pytest.raises(ModelFileError, match=words) as info:
            reader(path)
        assert str(path) in str(info.value) and len(str(info.value)) < 500


# -- 2. sizes that exhaust memory or time ---------------------------------------------------------

@pytest.mark.parametrize("name,data,size", [
    ("png", png_bytes(100_000, 100_000), "100000 x 100000"),
    ("png16", png_bytes(50_000, 50_000, bit_depth=16), "50000 x 50000"),
    ("png_wide", png_bytes(2 ** 31 - 1, 1), "2147483647 x 1"),
    ("jpeg", jpeg_bytes(65_000, 64_000), "65000 x 64000"),
    ("bmp", bmp_bytes(100_000, 100_000), "100000 x 100000"),
    ("bmp_top_down", bmp_bytes(100_000, -100_000), "100000 x 100000"),
    ("tiff", tiff_bytes(100_000, 90_000), "100000 x 90000"),
    ("tiff_be", tiff_bytes(90_000, 100_000, big_endian=True), "90000 x 100000"),
    ("gif", gif_bytes(65_535, 65_535), "65535 x 65535"),
    ("webp", webp_bytes(2 ** 24, 2 ** 24), "16777216 x 16777216"),
    ("ppm", b"P6\n# comment\n100000 100000\n255\n", "100000 x 100000"),
    ("hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 90000\n", "90000 x 100000"),
    ("ras", struct.pack(">8I", 0x59A66A95, 100_000, 100_000, 24, 0, 1, 0, 0), "100000 x 100000"),
])
def test_image_declaring_too_many_pixels_is_refused_before_decoding(tmp_path, monkeypatch, name, data, size):
    def no_decoding(*args):
        raise AssertionError("decoded")
    monkeypatch.setattr(aam.validation.cv2, "imdecode", no_decoding)
    path = write(tmp_path / f"{name}.png", data)
    with pytest.raises(ImageError, match=f"declares {size} pixels, more than {MAX_IMAGE_PIXELS} "
                                         r"\(MAX_IMAGE_PIXELS\)") as info:
        aam.read_image(path)
    assert str(info.value).startswith(str(path))


def test_real_images_of_every_format_still_read(tmp_path):
    cv2 = aam.validation.cv2
    image = (np.random.default_rng(0).random((37, 53, 3)) * 255).astype(np.uint8)
    for ext in (".png", ".jpg", ".bmp", ".tif", ".webp", ".ppm", ".ras", ".jp2", ".gif"):
        ok, buf = cv2.imencode(ext, image)
        assert ok, ext
        out = aam.read_image(write(tmp_path / f"a{ext}", buf.tobytes()))
        assert out.shape == (37, 53, 3) and out.dtype == np.uint8, ext
        np.testing.assert_array_equal(out, cv2.imdecode(buf, cv2.IMREAD_COLOR))


@POSIX
def test_dataset_and_cli_go_on_past_an_image_bomb(tmp_path, capsys):
    folder = tmp_path / "data"
    folder.mkdir()
    write(folder / "a.png", png_bytes(100_000, 100_000))
    write(folder / "a.pts", GOOD_PTS)
    with pytest.raises(DatasetError, match="a.png: declares 100000 x 100000 pixels.*MAX_IMAGE_PIXELS"):
        aam.load_dataset(folder)
    lazy = aam.load_dataset(folder, read_images=False)
    with pytest.raises(ImageError, match="MAX_IMAGE_PIXELS"):
        lazy[0]

    from aam.cli import main
    data = aam.load_dataset(SYNTHETIC / "train")
    model = tmp_path / "asm.npz"
    aam.ASM.train(data.images[:6], data.shapes[:6]).save(model)
    images = tmp_path / "images"
    images.mkdir()
    write(images / "a_bomb.png", png_bytes(100_000, 100_000))
    os.mkfifo(images / "b_fifo.png")
    write(images / "c_face.jpg", (SYNTHETIC / "train" / "face_0000.jpg").read_bytes())
    status = main(["fit", str(model), str(images), "--box", "60,60,140,140", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 1 and "Traceback" not in err
    assert "a_bomb.png: declares 100000 x 100000 pixels" in err and "b_fifo.png: is a FIFO" in err
    assert (tmp_path / "out" / "c_face.pts").exists()            # the rest of the folder was fitted


@pytest.mark.parametrize("shape,words", [
    ((2 ** 40,), "1099511627776 values"),
    ((2 ** 17, 2 ** 17), "17179869184 values"),
    ((MAX_ARRAY_VALUES + 1,), f"{MAX_ARRAY_VALUES + 1} values"),
    ((2 ** 62, 4), "18446744073709551616 values"),
])
def test_model_array_declaring_too_many_values_is_refused_before_reading(tmp_path, monkeypatch, shape, words):
    def no_reading(*args, **kwargs):
        raise AssertionError("read")
    monkeypatch.setattr(aam.model_file.npy_format, "read_array", no_reading)
    path = write(tmp_path / "m.npz", model_zip(extra=[("a.npy", npy_bytes(shape, "<f8"))]))
    with pytest.raises(ModelFileError, match=f"array 'a' declares {words}.*MAX_ARRAY_VALUES"):
        read_model_file(path)


def test_zip_bombs_are_refused_from_their_declared_sizes(tmp_path):
    one = write(tmp_path / "one.npz", bomb_zip(1, MAX_ARRAY_VALUES + 64))
    with pytest.raises(ModelFileError, match="MAX_ARRAY_VALUES"):
        read_model_file(one)
    many = write(tmp_path / "many.npz", bomb_zip(8, 2 ** 26))     # 8 x 64 MiB of zeros from ~1 MB
    with pytest.raises(ModelFileError, match="zip bomb") as info:
        read_model_file(many)
    assert "MAX_INFLATION" in str(info.value)
    lie = write(tmp_path / "lie.npz", model_zip(declared=2 ** 31))   # a member claiming 2 GiB of 164 bytes
    with pytest.raises(ModelFileError, match="more than its compression can give"):
        read_model_file(lie)
    members = write(tmp_path / "members.npz",
                    zip_bytes([(f"m{i}.npy", npy_bytes((0,), "<f8")) for i in range(MAX_MODEL_MEMBERS + 1)]))
    with pytest.raises(ModelFileError, match="MAX_MODEL_MEMBERS"):
        read_model_file(members)


def test_a_truncated_array_is_refused_from_its_member_size(tmp_path):
    path = write(tmp_path / "m.npz", model_zip(extra=[("a.npy", npy_bytes((1000,), "<f8", data=b"\0" * 80))]))
    with pytest.raises(ModelFileError, match="declares 8000 bytes of data, but its member holds 80"):
        read_model_file(path)


def sparse(path, size):
    with open(path, "wb") as f:
        f.truncate(size)
    return path


def test_files_past_the_byte_limits_are_refused_before_reading(tmp_path):
    big = MAX_TEXT_BYTES + 1
    for name, reader in [("a.pts", aam.read_pts), ("a.asf", aam.landmarks.read_asf_file), ("a.ljson", aam.read_ljson),
                         ("a.json", aam.read_landmarks)]:
        with pytest.raises(LandmarkFileError, match=f"is {big} bytes, more than the {MAX_TEXT_BYTES} a landmark "
                                                    r"file may have \(MAX_TEXT_BYTES\)"):
            reader(sparse(tmp_path / name, big))
    with pytest.raises(AAMError, match="MAX_TEXT_BYTES"):
        read_boxes(sparse(tmp_path / "boxes.json", big))
    with pytest.raises(ImageError, match="MAX_IMAGE_FILE_BYTES"):
        aam.read_image(sparse(tmp_path / "a.png", aam.validation.MAX_IMAGE_FILE_BYTES + 1))
    path = sparse(tmp_path / "m.npz", MAX_MODEL_FILE_BYTES + 1)
    for reader in (read_model_file, aam.load_model):
        with pytest.raises(ModelFileError, match=f"is {MAX_MODEL_FILE_BYTES + 1} bytes.*MAX_MODEL_FILE_BYTES"):
            reader(path)


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc")
def test_a_file_growing_past_its_limit_is_read_only_to_the_limit(tmp_path):
    # /proc files tell no size: read on, up to the limit, and no further
    error = lambda message, line=None: AAMError(message)    # noqa: E731
    status = read_file("/proc/self/status", max_bytes=10 ** 6, limit="L", kind="a file", error=error)
    assert b"Name:" in status
    with pytest.raises(AAMError, match=r"more than the 10 bytes a file may have \(L\)"):
        read_file("/proc/self/status", max_bytes=10, limit="L", kind="a file", error=error)


def _readers():
    return [("pts", aam.read_pts, LandmarkFileError), ("asf", aam.landmarks.read_asf_file, LandmarkFileError),
            ("ljson", aam.read_ljson, LandmarkFileError), ("json", aam.read_landmarks, LandmarkFileError),
            ("boxes.json", read_boxes, AAMError), ("png", aam.read_image, ImageError),
            ("npz", aam.load_model, ModelFileError), ("model.npz", read_model_file, ModelFileError)]


@pytest.mark.parametrize("ext,reader,error", _readers(), ids=[r[0] for r in _readers()])
@POSIX
def test_things_that_are_not_regular_files(tmp_path, ext, reader, error):
    fifo = tmp_path / f"fifo.{ext}"
    os.mkfifo(fifo)                                          # opening it for reading blocked for ever
    with pytest.raises(error, match=r"fifo\..*: is a FIFO \(named pipe\), not an? .* file \(only regular files"):
        reader(fifo)
    for device in ("/dev/zero", "/dev/urandom"):                # never end
        if ext != "json":                                       # read_landmarks goes by the extension
            with pytest.raises(error, match=f"{device}: is a character device"):
                reader(device)
    folder = tmp_path / f"folder.{ext}"
    folder.mkdir()
    with pytest.raises(error, match=r"is a folder, not an? "):
        reader(folder)
    loop = tmp_path / f"loop.{ext}"
    os.symlink(loop, loop)
    with pytest.raises(error, match="cannot be read .*symbolic links"):
        reader(loop)
    with pytest.raises(error, match="no such"):
        reader(tmp_path / f"missing.{ext}")
    with pytest.raises(error, match="NUL byte"):
        reader(str(tmp_path / f"a\0b.{ext}"))
    for bad in (12, None, 1.5):
        with pytest.raises(ParameterTypeError, match="path: expected a file name"):
            reader(bad)


@pytest.mark.skipif(ROOT_USER or not hasattr(os, "geteuid"), reason="root reads any file")
def test_permission_denied(tmp_path):
    path = write(tmp_path / "a.pts", GOOD_PTS)
    os.chmod(path, 0)
    with pytest.raises(LandmarkFileError, match="cannot be read .*Permission denied"):
        aam.read_pts(path)


@POSIX
def test_fifos_and_loops_in_a_dataset_are_reported(tmp_path):
    good_png = (SYNTHETIC / "train" / "face_0000.jpg").read_bytes()
    folder = tmp_path / "d"
    folder.mkdir()
    write(folder / "a.jpg", good_png)
    os.mkfifo(folder / "a.pts")
    write(folder / "b.jpg", good_png)
    os.symlink(folder / "b.pts", folder / "b.pts")
    os.mkfifo(folder / "c.jpg")
    write(folder / "c.pts", GOOD_PTS)
    with pytest.raises(DatasetError) as info:
        aam.load_dataset(folder)
    problems = "\n".join(info.value.problems)
    assert "a.pts: is a FIFO" in problems and "b.pts: cannot be read" in problems and "c.jpg: is a FIFO" in problems
    with pytest.raises(DatasetError, match="not a folder"):
        aam.load_dataset(folder / "a.pts")


def test_model_files_get_the_umask_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        write_model_file(tmp_path / "a.npz", "AAM", {}, {"x": np.zeros(3)})
        os.umask(0o002)
        write_model_file(tmp_path / "b.npz", "AAM", {}, {"x": np.zeros(3)})
        os.umask(0o077)
        aam.write_pts(tmp_path / "c.pts", [[1.0, 2.0]])
    finally:
        os.umask(old)
    assert (tmp_path / "a.npz").stat().st_mode & 0o777 == 0o644      # mkstemp gave 0600
    assert (tmp_path / "b.npz").stat().st_mode & 0o777 == 0o664
    assert (tmp_path / "c.pts").stat().st_mode & 0o777 == 0o600
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


# -- 3. what else a hostile user tries ------------------------------------------------------------

@pytest.mark.parametrize("data,expect", [
    (b"", "empty file"), (b"\xef\xbb\xbf", "empty file"), (b"\n" * 10_000, "empty file"),
    (b"\r" * 10_000, "empty file"),
    (GOOD_PTS.replace("30 40", "30\x0040").encode(), "NUL bytes"),
    (GOOD_PTS.encode("utf-16"), "invalid UTF-8"),
    (GOOD_PTS.encode() + b"\xed\xa0\x80", "invalid UTF-8"),               # an encoded surrogate
    (b"\xef\xbb\xbf" + GOOD_PTS.encode(), None),
    (GOOD_PTS.replace("\n", "\r").encode(), None),
    (GOOD_PTS.replace(" ", "\x0c").encode(), None),
])
def test_bytes_and_line_ends(tmp_path, data, expect):
    path = write(tmp_path / "a.pts", data)
    if expect is None:
        assert aam.read_pts(path).tolist() == [[9.0, 19.0], [29.0, 39.0]]
    else:
        with pytest.raises(LandmarkFileError, match=expect):
            aam.read_pts(path)


def test_a_line_of_millions_of_values(tmp_path):
    with pytest.raises(LandmarkFileError, match="expected 2 values 'x y', got many more"):
        aam.read_pts(write(tmp_path / "a.pts", pts("1 " * 2_000_000, n=1)))
    with pytest.raises(LandmarkFileError, match="got 3"):
        aam.read_pts(write(tmp_path / "b.pts", pts("1 2 3", n=1)))


@pytest.mark.parametrize("text,words", [
    ('{"version": 7, "landmarks": {"points": []}}', "unknown ljson version 7"),
    ('{"version": "2", "landmarks": {"points": []}}', "unknown ljson version '2'"),
    ('{"version": [2]}', r"unknown ljson version \[2\]"),
    ('{"version": "' + "x" * 100_000 + '"}', r"unknown ljson version 'xxx.*\.\.\..*xxx'"),
    ('{"version": 2, "landmarks": {"points": {"0": [1, 2]}}}', "expected a list of points"),
    ('{"version": 2, "landmarks": {"points": [[1, 2, 3]]}}', "2-D point"),
    (ljson("[[1, 2], [" + "1, " * 100_000 + "1]]"), r"point 1 is not a 2-D point \[y, x\]: \[1, 1, 1, 1, 1, 1, \.\.\.\]"),
    (ljson(json.dumps([[1, 2]] * (MAX_POINTS + 1))), "MAX_POINTS"),
    (json.dumps({"version": 1, "groups": [{"label": str(i), "landmarks": [{"point": [1, 2]}] * 1000}
                                          for i in range(MAX_POINTS // 1000 + 1)]}), "MAX_POINTS"),
    ('{"version": 3, "groups": [1, 2]}', "'groups' is not a non-empty object"),
    ('{"version": 3, "groups": {"a": [1, 2]}}', "missing or malformed"),
    ('{"version": 1, "groups": "abc"}', "missing or malformed"),
    ('"hello"', "not an ljson object"), ("null", "not an ljson object"), ("", "not valid JSON"),
    (ljson("[[1, 2]]") + " x", "not valid JSON"),
])
def test_ljson_wrong_versions_and_shapes(tmp_path, text, words):
    with pytest.raises(LandmarkFileError, match=words) as info:
        aam.read_ljson(write(tmp_path / "a.ljson", text))
    assert len(str(info.value)) < 500


def test_ljson_group_argument_and_many_group_names(tmp_path):
    path = write(tmp_path / "a.ljson", json.dumps({"version": 3, "groups": {
        f"g{i}": {"landmarks": {"points": [[1, 2]]}} for i in range(10_000)}}))
    with pytest.raises(ParameterTypeError, match="group: expected a group name"):
        aam.read_ljson(path, group=["g1"])
    with pytest.raises(LandmarkFileError, match=r"no landmark group 'h' \(has \['g0', 'g1', .*\.\.\.\]\)") as info:
        aam.read_ljson(path, group="h")
    assert len(str(info.value)) < 300


def npz(members):
    return zip_bytes([(name, data) for name, data in members])


META = json.dumps({"format": "aam-model", "version": 1, "kind": "AAM", "n_points": 3})
F8 = npy_bytes((1,), "<f8", data=b"\0" * 8)


@pytest.mark.parametrize("data,words", [
    (b"", "not a model file, or truncated"), (b"hello", "not a model file, or truncated"),
    (model_zip()[:-10], "not a model file, or truncated"),
    (zip_bytes([]), "no metadata"),
    (model_zip(extra=[("../x.npy", F8)]), r"member '\.\./x\.npy' is not an array"),
    (model_zip(extra=[("/etc/x.npy", F8)]), "is not an array"),
    (model_zip(extra=[("readme.txt", b"hi")]), "is not an array"),
    (model_zip(extra=[("a.npy", F8)] * 2), "holds two arrays named 'a'"),
    (model_zip(extra=[("__meta__.npy", meta_npy(META))]), "holds two arrays named '__meta__'"),
    (model_zip(flags=1), "encrypted"),                                     # RuntimeError before
    (model_zip(method=99), "compression method 99"),                       # NotImplementedError before
    (model_zip(method=12), "compression method 12"),
    (model_zip(extra=[("a.npy", b"just bytes")]), "magic string"),        # raw bytes returned before
    (model_zip(extra=[("a.npy", npy_bytes((1,), "|O", data=b"\x80\x04N."))]), "pickled"),
    (model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
        {"descr": [("a", "|O")], "fortran_order": False, "shape": (1,)})))]), "pickled"),
    (model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
        {"descr": [("a", "<f8"), ("b", "<i4")], "fortran_order": False, "shape": (1,)}), data=b"\0" * 12))]),
     "numbers and strings only"),
    (model_zip(extra=[("a.npy", npy_bytes((4,), "|V8", data=b"\0" * 32))]), "numbers and strings only"),
    (model_zip(extra=[("a.npy", npy_bytes((1,), "<M8[s]", data=b"\0" * 8))]), "numbers and strings only"),
    (model_zip(extra=[("a.npy", npy_bytes((1,), header="__import__('os').system('true')"))]), "not a readable"),
    (model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
        {"descr": "<f8", "fortran_order": False, "shape": (1,), "x": "y" * 100_000})))]), "not a readable"),
    (model_zip(extra=[("a.npy", npy_bytes((-1,), "<f8"))]), "negative shape"),
    (zip_bytes([("__meta__.npy", npy_bytes((3,), "<i8", data=b"\0" * 24))]), "metadata is not a JSON string"),
    (zip_bytes([("__meta__.npy", npy_bytes((), "|S20", data=b'{"format": 1}'.ljust(20)))]), "not a JSON string"),
    (zip_bytes([("__meta__.npy", npy_bytes((2,), "<U2", data=np.array(["{}", "[]"]).tobytes()))]),
     "not a JSON string"),
    (model_zip("{not json"), "metadata is not valid JSON"),
])
def test_odd_archives(tmp_path, data, words):
    path = write(tmp_path / "m.npz", data)
    for reader in (read_model_file, aam.load_model):
        with pytest.raises(ModelFileError, match=words) as info:
            reader(path)
        assert str(path) in str(info.value)


def test_the_pickle_message_is_only_for_pickles(tmp_path):
    path = write(tmp_path / "m.npz", model_zip(extra=[("a.npy", npy_bytes((1,), header=repr(
        {"descr": "<f8", "fortran_order": False, "shape": (1,), "x": "y" * 100_000})))]))
    with pytest.raises(ModelFileError) as info:
        read_model_file(path)
    assert "pickled" not in str(info.value)


def test_good_model_files_read_the_same_arrays(tmp_path):
    arrays = {"f8": np.arange(6.0).reshape(2, 3), "f4": np.ones((2, 2), np.float32), "i4": np.arange(3, dtype=np.int32),
              "fortran": np.asfortranarray(np.arange(6.0).reshape(2, 3)), "b": np.array([True, False]),
              "u": np.array(["a", "bc"]), "empty": np.zeros((0, 2)), "scalar": np.float64(3.5)}
    path = tmp_path / "m.npz"
    write_model_file(path, "AAM", {"n_points": 3}, arrays)
    meta, back = read_model_file(path, kind=("AAM", "ASM"))
    assert meta["n_points"] == 3 and back.keys() == arrays.keys()
    with np.load(path, allow_pickle=False) as plain:
        for key in arrays:
            assert back[key].dtype == plain[key].dtype and np.array_equal(back[key], plain[key]), key
            assert back[key].flags.writeable
    assert zipfile.ZipFile(path).namelist()[-1] == "__meta__.npy"
    with pytest.raises(ParameterTypeError, match="kind: expected"):
        read_model_file(path, kind=[["AAM"]])
    for bad in ({"x": np.zeros(1, dtype=[("a", "<f8")])}, {"x": np.array(["a"], dtype=object)}):
        with pytest.raises(ParameterTypeError):
            write_model_file(tmp_path / "bad.npz", "AAM", {}, bad)
    with pytest.raises(aam.ParameterError, match="array name"):
        write_model_file(tmp_path / "bad.npz", "AAM", {}, {"../x": np.zeros(1)})
