"""Tests of aam.landmarks: .pts / .asf / .ljson files and dataset folders."""

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from aam.errors import DatasetError, ImageError, LandmarkFileError, ShapeError
from aam.landmarks import (
    IBUG68_CONTOURS,
    AsfFile,
    Dataset,
    contours_to_edges,
    default_contours,
    load_dataset,
    read_asf,
    read_asf_file,
    read_landmarks,
    read_ljson,
    read_pts,
    validate_contours,
    write_asf,
    write_ljson,
    write_pts,
)


def shared_data_dir():
    """``../shared/data`` beside the repository, or ``$AAM_SHARED_DATA``."""
    env = os.environ.get("AAM_SHARED_DATA")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1].parent / "shared" / "data"


def shared_folder(*parts):
    folder = shared_data_dir().joinpath(*parts)
    if not folder.is_dir():
        pytest.skip(f"real data folder {folder} is absent (set AAM_SHARED_DATA to its location)")
    return folder


IMM_CONTOURS = [
    (tuple(range(0, 13)), False),   # jaw
    (tuple(range(13, 21)), True),   # eye
    (tuple(range(21, 29)), True),   # eye
    (tuple(range(29, 34)), False),  # brow
    (tuple(range(34, 39)), False),  # brow
    (tuple(range(39, 47)), True),   # mouth
    (tuple(range(47, 58)), False),  # nose
]


def bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


def random_values(rng, n):
    """Finite float64 of every kind: ordinary, huge, tiny, subnormal, near -1, integers."""
    parts = [
        rng.uniform(-1000, 1000, n),
        rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-300, 300, n),
        rng.choice([-1.0, 1.0], n) * 10.0 ** rng.uniform(-20, 20, n),
        -1.0 + rng.uniform(-1e-9, 1e-9, n),
        np.round(rng.uniform(-500, 500, n)),
        np.array([5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                  -1.7976931348623157e308, -1.0, 0.0, 1.0, 0.1, 1e-17, -0.9999999999999999]),
    ]
    v = np.concatenate(parts)
    return rng.permutation(v)


def write(path, text, newline="\n"):
    path.write_bytes(text.replace("\n", newline).encode("utf-8"))
    return path


def pts_text(rows, n_points=None):
    n = len(rows) if n_points is None else n_points
    return "version: 1\nn_points: %d\n{\n%s}\n" % (n, "".join(f"{r}\n" for r in rows))


def tiny_image(path, width=64, height=48, seed=0):
    img = np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)
    assert cv2.imwrite(str(path), img)
    return path


# ---------------------------------------------------------------------------
# .pts

def test_pts_round_trip_is_bit_exact(tmp_path):
    rng = np.random.default_rng(12345)
    v = random_values(rng, 400)
    if v.size % 2:
        v = np.append(v, 3.25)
    pts = v.reshape(-1, 2)
    write_pts(tmp_path / "r.pts", pts)
    back = read_pts(tmp_path / "r.pts")
    assert back.dtype == np.float64 and back.shape == pts.shape
    np.testing.assert_array_equal(bits(back), bits(pts))


def test_pts_negative_zero_reads_as_zero(tmp_path):
    write_pts(tmp_path / "z.pts", [[-0.0, 0.0]])
    assert read_pts(tmp_path / "z.pts").tolist() == [[0.0, 0.0]]


def test_pts_is_one_based_in_the_file(tmp_path):
    f = write(tmp_path / "a.pts", pts_text(["1 1", "10.5 20", "0.25 -3"]))
    np.testing.assert_array_equal(read_pts(f), [[0.0, 0.0], [9.5, 19.0], [-0.75, -4.0]])
    write_pts(tmp_path / "b.pts", [[0.0, 0.0], [9.5, 19.0]])
    text = (tmp_path / "b.pts").read_text()
    assert text == "version: 1\nn_points: 2\n{\n1.0 1.0\n10.5 20.0\n}\n"


def test_pts_tolerates_crlf_blank_lines_and_header_variants(tmp_path):
    text = "\ufeff\n n_points :   3 \n\n  version:1\n{\n\n 1 2 \n3\t4\n\n5e0 6.0E+0\n}\n\n"
    for nl in ("\n", "\r\n", "\r"):
        f = write(tmp_path / "t.pts", text, nl)
        np.testing.assert_array_equal(read_pts(f), [[0, 1], [2, 3], [4, 5]])
    f = write(tmp_path / "u.pts", "version: 1\nn_points: 1\n{\n2 2\n}")  # no final newline
    np.testing.assert_array_equal(read_pts(f), [[1, 1]])


def test_pts_real_lfpw_file_reads_0_based():
    folder = shared_folder("lfpw", "testset")
    pts = read_pts(folder / "image_0001.pts")
    assert pts.shape == (68, 2)
    first = (folder / "image_0001.pts").read_text().splitlines()[3].split()
    assert pts[0].tolist() == [float(first[0]) - 1, float(first[1]) - 1]


PTS_ERRORS = [
    # (name, file text, line expected in the message, a word of the message)
    ("empty", "", 1, "empty"),
    ("no_brace", "version: 1\nn_points: 2\n", 2, "'{'"),
    ("truncated", "version: 1\nn_points: 3\n{\n1 2\n3 4\n", 5, "truncated"),
    ("few_points", pts_text(["1 2", "3 4"], n_points=3), 6, "n_points is 3"),
    ("many_points", pts_text(["1 2", "3 4", "5 6"], n_points=2), 6, "more point lines"),
    ("text_for_number", pts_text(["1 2", "abc 4"]), 5, "not a number"),
    ("three_values", pts_text(["1 2", "3 4 5"]), 5, "2 values"),
    ("one_value", pts_text(["1 2", "3"]), 5, "2 values"),
    ("nan", pts_text(["1 2", "nan 4"]), 5, "not finite"),
    ("inf", pts_text(["-inf 2", "3 4"]), 4, "not finite"),
    ("overflow", pts_text(["1e400 2"]), 4, "range"),
    ("no_n_points", "version: 1\n{\n1 2\n}\n", 2, "n_points"),
    ("bad_n_points", "version: 1\nn_points: many\n{\n1 2\n}\n", 2, "n_points"),
    ("negative_n_points", "version: 1\nn_points: -1\n{\n}\n", 2, "n_points"),
    ("malformed_header", "version: 1\nthis is not a header\nn_points: 1\n{\n1 2\n}\n", 2, "header"),
    ("no_header", "1 2\n3 4\n", 1, "header"),
    ("bad_version", "version: 2\nn_points: 1\n{\n1 2\n}\n", 1, "version"),
    ("duplicate_key", "version: 1\nn_points: 1\nn_points: 1\n{\n1 2\n}\n", 3, "twice"),
    ("after_brace", pts_text(["1 2"]) + "junk\n", 6, "after"),
]


@pytest.mark.parametrize("name,text,line,word", PTS_ERRORS, ids=[e[0] for e in PTS_ERRORS])
def test_pts_errors_name_file_and_line(tmp_path, name, text, line, word):
    f = write(tmp_path / f"{name}.pts", text)
    with pytest.raises(LandmarkFileError) as info:
        read_pts(f)
    msg = str(info.value)
    assert f"{name}.pts" in msg and f"line {line}:" in msg and word in msg, msg
    assert info.value.line == line and info.value.path == str(f)
    assert isinstance(info.value, ValueError)


def test_pts_missing_and_binary_files(tmp_path):
    with pytest.raises(LandmarkFileError, match="nothere.pts: no such file"):
        read_pts(tmp_path / "nothere.pts")
    f = tmp_path / "garbage.pts"
    f.write_bytes(b"version: 1\n\xff\xd8\xff\xe0 binary")
    with pytest.raises(LandmarkFileError, match=r"garbage.pts, line 2: not a text file"):
        read_pts(f)
    f.write_bytes(b"version: 1\nn_points: 1\n{\n1\x00 2\n}\n")
    with pytest.raises(LandmarkFileError, match=r"garbage.pts, line 4"):
        read_pts(f)
    with pytest.raises(LandmarkFileError, match="folder"):
        read_pts(tmp_path)


def test_write_pts_is_atomic_and_validates(tmp_path):
    f = tmp_path / "a.pts"
    write_pts(f, [[1.0, 2.0]])
    write_pts(f, [[3.0, 4.0], [5.0, 6.0]])          # replaces the old file
    np.testing.assert_array_equal(read_pts(f), [[3, 4], [5, 6]])
    before = f.read_bytes()
    for bad in ([[np.nan, 1.0]], [[1.0, 2.0, 3.0]], "xy"):
        with pytest.raises(ShapeError):
            write_pts(f, bad)
    assert f.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.pts"]   # no temp file left
    with pytest.raises(OSError):
        write_pts(tmp_path / "no" / "such" / "dir.pts", [[1.0, 2.0]])


# ---------------------------------------------------------------------------
# .asf

ASF_HEAD = """######################################################################
#
#    AAM Shape File  -  written: by hand
#
######################################################################

#
# number of model points
#
{n}

#
# model points
#
# format: <path#> <type> <x rel.> <y rel.> <point#> <connects from> <connects to>
#
"""

# two paths: an open one (0, 1, 2) and a closed one (3, 4, 5, 6)
ASF_ROWS = [
    "0 \t4 \t0.10000000 \t0.20000000 \t0 \t0 \t1",
    "0 \t4 \t0.30000000 \t0.40000000 \t1 \t0 \t2",
    "0 \t4 \t0.50000000 \t0.60000000 \t2 \t1 \t2",
    "1 \t0 \t0.25000000 \t0.75000000 \t3 \t6 \t4",
    "1 \t0 \t0.50000000 \t0.50000000 \t4 \t3 \t5",
    "1 \t0 \t0.75000000 \t0.75000000 \t5 \t4 \t6",
    "1 \t0 \t0.50000000 \t1.00000000 \t6 \t5 \t3",
]


def asf_text(rows=ASF_ROWS, n=None, host="face.png"):
    text = ASF_HEAD.format(n=len(rows) if n is None else n) + "".join(r + "\n" for r in rows)
    if host is not None:
        text += f"\n#\n# host image\n#\n{host}\n"
    return text


def test_asf_file_keeps_all_columns(tmp_path):
    f = write(tmp_path / "face.asf", asf_text(), "\r\n")
    asf = read_asf_file(f)
    assert isinstance(asf, AsfFile) and asf.n_points == 7
    np.testing.assert_array_equal(asf.path_ids, [0, 0, 0, 1, 1, 1, 1])
    np.testing.assert_array_equal(asf.types, [4, 4, 4, 0, 0, 0, 0])
    np.testing.assert_array_equal(asf.connects_from, [0, 0, 1, 6, 3, 4, 5])
    np.testing.assert_array_equal(asf.connects_to, [1, 2, 2, 4, 5, 6, 3])
    assert asf.host_image == "face.png" and asf.user is None
    assert asf.contours == [((0, 1, 2), False), ((3, 4, 5, 6), True)]
    np.testing.assert_allclose(asf.points_rel[3], [0.25, 0.75])
    np.testing.assert_allclose(read_asf(f, image_size=(200, 100))[:2], [[20, 20], [60, 40]])


def test_asf_user_columns(tmp_path):
    rows = [r + "\t0.00\t1.50\t0.00" for r in ASF_ROWS]
    asf = read_asf_file(write(tmp_path / "u.asf", asf_text(rows)))
    assert asf.user.shape == (7, 3) and asf.user[0, 1] == 1.5
    write_asf(tmp_path / "v.asf", asf.points((10, 10)), (10, 10), asf=asf)
    again = read_asf_file(tmp_path / "v.asf")
    np.testing.assert_array_equal(again.user, asf.user)


def test_read_asf_uses_host_image_size(tmp_path):
    tiny_image(tmp_path / "face.png", width=64, height=48)
    f = write(tmp_path / "face.asf", asf_text())
    pts = read_asf(f)
    np.testing.assert_allclose(pts[0], [0.1 * 64, 0.2 * 48])
    np.testing.assert_allclose(read_landmarks(f), pts)


def test_read_asf_missing_host_image_names_the_asf(tmp_path):
    f = write(tmp_path / "lonely.asf", asf_text(host="gone.jpg"))
    with pytest.raises(LandmarkFileError, match=r"lonely\.asf: host image 'gone.jpg'"):
        read_asf(f)
    f = write(tmp_path / "nohost.asf", asf_text(host=None))
    with pytest.raises(LandmarkFileError, match=r"nohost\.asf: names no host image"):
        read_asf(f)
    assert read_asf(f, image_size=(10, 20)).shape == (7, 2)
    with pytest.raises(ImageError):
        read_asf(f, image_size=(0, 20))


FIRST_ROW_LINE = ASF_HEAD.count("\n") + 1   # the line of point 0 in asf_text()
HOST_LINE = FIRST_ROW_LINE + len(ASF_ROWS) + 4


def _row(k, **cols):
    parts = ASF_ROWS[k].split()
    names = ["path", "type", "x", "y", "num", "cf", "ct"]
    for key, value in cols.items():
        parts[names.index(key)] = value
    return " \t".join(parts)


def _rows(k, **cols):
    rows = list(ASF_ROWS)
    rows[k] = _row(k, **cols)
    return rows


ASF_ERRORS = [
    ("empty", "", 1, "point count"),
    ("bad_count", asf_text().replace("\n7\n", "\nseven\n"), 10, "number of model points"),
    ("few_rows", asf_text(n=8), HOST_LINE, "point count on line 10 is 8"),
    ("many_rows", asf_text(n=6), FIRST_ROW_LINE + 6, "more point rows"),
    ("truncated", asf_text(host=None)[:-40], FIRST_ROW_LINE + 5, "truncated"),
    ("nan", asf_text(_rows(2, x="nan")), FIRST_ROW_LINE + 2, "not finite"),
    ("inf", asf_text(_rows(3, y="inf")), FIRST_ROW_LINE + 3, "not finite"),
    ("text", asf_text(_rows(1, x="0.1a")), FIRST_ROW_LINE + 1, "not a number"),
    ("int", asf_text(_rows(1, path="0.5")), FIRST_ROW_LINE + 1, "not an integer"),
    ("columns", asf_text(ASF_ROWS[:4] + ["1 0 0.5 0.5 4"] + ASF_ROWS[5:]), FIRST_ROW_LINE + 4,
     "columns"),
    ("order", asf_text(_rows(4, num="9")), FIRST_ROW_LINE + 4, "out of order"),
    ("connect", asf_text(_rows(5, ct="70")), FIRST_ROW_LINE + 5, "connects to"),
    ("pixels", asf_text(_rows(0, x="123.5")), FIRST_ROW_LINE, "far outside"),
    ("after_host", asf_text() + "extra.jpg\n", HOST_LINE + 1, "after the host image"),
]


@pytest.mark.parametrize("name,text,line,word", ASF_ERRORS, ids=[e[0] for e in ASF_ERRORS])
def test_asf_errors_name_file_and_line(tmp_path, name, text, line, word):
    f = write(tmp_path / f"{name}.asf", text)
    with pytest.raises(LandmarkFileError) as info:
        read_asf(f, image_size=(100, 100))
    msg = str(info.value)
    assert f"{name}.asf" in msg and f"line {line}:" in msg and word in msg, msg


def test_asf_slightly_outside_the_image_is_fine(tmp_path):
    f = write(tmp_path / "off.asf", asf_text(_rows(0, x="-0.05", y="1.02")))
    np.testing.assert_allclose(read_asf(f, (100, 200))[0], [-5.0, 204.0])


def test_asf_write_read_round_trip(tmp_path):
    rng = np.random.default_rng(7)
    size = (640, 480)
    pts = rng.uniform(-20, 660, (68, 2))
    write_asf(tmp_path / "a.asf", pts, size, host_image="a.jpg")
    asf = read_asf_file(tmp_path / "a.asf")
    np.testing.assert_allclose(asf.points(size), pts, rtol=1e-12, atol=0)
    np.testing.assert_allclose(read_asf(tmp_path / "a.asf", size), pts, rtol=1e-12, atol=0)
    assert asf.host_image == "a.jpg"
    assert asf.contours == IBUG68_CONTOURS             # default contours for 68 points

    contours = [((0, 1, 2), True), ((4, 5), False)]
    write_asf(tmp_path / "b.asf", pts[:7], size, contours=contours)
    b = read_asf_file(tmp_path / "b.asf")
    assert b.host_image is None
    assert b.contours == [((0, 1, 2), True), ((3,), False), ((4, 5), False), ((6,), False)]
    np.testing.assert_array_equal(b.types[:3], 0)
    np.testing.assert_array_equal(b.types[3:], 4)

    with pytest.raises(ShapeError, match="increase"):
        write_asf(tmp_path / "c.asf", pts[:3], size, contours=[((2, 1, 0), False)])
    with pytest.raises(ShapeError, match="shares a point"):
        write_asf(tmp_path / "c.asf", pts[:3], size, contours=[((0, 1), False), ((1, 2), False)])
    with pytest.raises(ShapeError):
        write_asf(tmp_path / "c.asf", pts[:3], size, asf=asf)
    assert not (tmp_path / "c.asf").exists()


def test_asf_write_keeps_a_template(tmp_path):
    template = read_asf_file(write(tmp_path / "t.asf", asf_text()))
    pts = template.points((300, 200)) + 1.0
    write_asf(tmp_path / "k.asf", pts, (300, 200), asf=template)
    k = read_asf_file(tmp_path / "k.asf")
    for name in ("path_ids", "types", "connects_from", "connects_to"):
        np.testing.assert_array_equal(getattr(k, name), getattr(template, name))
    assert k.host_image == "face.png" and k.contours == template.contours
    np.testing.assert_allclose(k.points((300, 200)), pts, rtol=1e-12)


# ---------------------------------------------------------------------------
# .ljson

def test_ljson_round_trip_exact_and_stored_as_y_x(tmp_path):
    rng = np.random.default_rng(3)
    pts = random_values(rng, 50)[:100].reshape(-1, 2)
    f = tmp_path / "a.ljson"
    write_ljson(f, pts, connectivity=[(tuple(range(len(pts))), True)])
    np.testing.assert_array_equal(bits(read_ljson(f)), bits(pts))
    doc = json.loads(f.read_text())
    assert doc["version"] == 2
    assert doc["landmarks"]["points"][0] == [pts[0, 1], pts[0, 0]]   # menpo order (y, x)
    back, edges = read_ljson(f, return_connectivity=True)
    assert edges.shape == (len(pts), 2) and edges[-1].tolist() == [len(pts) - 1, 0]

    write_ljson(f, [[1.0, 2.0], [3.0, 4.0]], connectivity=np.array([[0, 1]]))
    assert read_ljson(f, return_connectivity=True)[1].tolist() == [[0, 1]]
    write_ljson(f, [[1.0, 2.0]])
    assert "connectivity" not in json.loads(f.read_text())["landmarks"]
    with pytest.raises(ShapeError):
        write_ljson(f, [[1.0, 2.0]], connectivity=[[0, 5]])


def test_ljson_menpo_files_read_as_x_y(tmp_path):
    # a point at row (y) 10, column (x) 20, as menpo writes it
    v2 = {"version": 2, "labels": [{"label": "all", "mask": [0, 1]}],
          "landmarks": {"points": [[10.0, 20.0], [30, 40.5]], "connectivity": [[0, 1]]}}
    f = write(tmp_path / "v2.ljson", json.dumps(v2))
    np.testing.assert_array_equal(read_ljson(f), [[20.0, 10.0], [40.5, 30.0]])
    v1 = {"version": 1, "groups": [
        {"label": "a", "connectivity": [[0, 1]],
         "landmarks": [{"point": [10.0, 20.0]}, {"point": [11.0, 21.0]}]},
        {"label": "b", "connectivity": [[0, 1]],
         "landmarks": [{"point": [1.0, 2.0]}, {"point": [3.0, 4.0]}]}]}
    f = write(tmp_path / "v1.json", json.dumps(v1))
    pts, edges = read_ljson(f, return_connectivity=True)
    np.testing.assert_array_equal(pts, [[20, 10], [21, 11], [2, 1], [4, 3]])
    assert edges.tolist() == [[0, 1], [2, 3]]
    np.testing.assert_array_equal(read_landmarks(f), pts)
    v3 = {"version": 3, "groups": {"PTS": {"labels": [], "landmarks": {"points": [[5.0, 6.0]]}},
                                   "other": {"labels": [], "landmarks": {"points": [[7.0, 8.0]]}}}}
    f = write(tmp_path / "v3.ljson", json.dumps(v3))
    np.testing.assert_array_equal(read_ljson(f), [[6.0, 5.0]])
    np.testing.assert_array_equal(read_ljson(f, group="other"), [[8.0, 7.0]])


LJSON_ERRORS = [
    ("null", '{"version": 2, "labels": [], "landmarks": {"points": [[1, 2], [null, null]]}}',
     None, "point 1 is null"),
    ("nan", '{"version": 2, "labels": [], "landmarks": {"points": [[NaN, 2]]}}', None, "not finite"),
    ("syntax", '{"version": 2,\n "landmarks": {"points": [[1, 2]\n}', 3, "not valid JSON"),
    ("version", '{"version": 7, "landmarks": {"points": []}}', None, "version"),
    ("nokey", '{"version": 2, "labels": []}', None, "landmarks"),
    ("dim", '{"version": 2, "landmarks": {"points": [[1, 2, 3]]}}', None, "2-D"),
    ("text", '{"version": 2, "landmarks": {"points": [["a", 2]]}}', None, "non-number"),
    ("edges", '{"version": 2, "landmarks": {"points": [[1, 2]], "connectivity": [[0, 3]]}}',
     None, "connectivity"),
    ("v1null", '{"version": 1, "groups": [{"label": "x", "landmarks": [{"point": [null, 1]}]}]}',
     None, "null"),
    ("list", "[1, 2]", None, "ljson object"),
]


@pytest.mark.parametrize("name,text,line,word", LJSON_ERRORS, ids=[e[0] for e in LJSON_ERRORS])
def test_ljson_errors(tmp_path, name, text, line, word):
    f = write(tmp_path / f"{name}.ljson", text)
    with pytest.raises(LandmarkFileError) as info:
        read_ljson(f)
    msg = str(info.value)
    assert f"{name}.ljson" in msg and word in msg, msg
    if line is not None:
        assert f"line {line}:" in msg


def test_read_landmarks_dispatch(tmp_path):
    write_pts(tmp_path / "a.PTS", [[1.0, 2.0]])
    write_ljson(tmp_path / "a.ljson", [[1.0, 2.0]])
    write_asf(tmp_path / "a.asf", [[1.0, 2.0]], (10, 10))
    for name in ("a.PTS", "a.ljson", "a.asf"):
        kw = {"image_size": (10, 10)} if name.endswith("asf") else {}
        np.testing.assert_allclose(read_landmarks(tmp_path / name, **kw), [[1.0, 2.0]])
    write(tmp_path / "a.txt", "1 2\n")
    with pytest.raises(LandmarkFileError, match=r"a\.txt: unknown landmark file extension '\.txt'"):
        read_landmarks(tmp_path / "a.txt")


# ---------------------------------------------------------------------------
# contours

def test_ibug68_contours():
    flat = [i for idx, _ in IBUG68_CONTOURS for i in idx]
    assert sorted(flat) == list(range(68))
    closed = {idx[0]: c for idx, c in IBUG68_CONTOURS}
    assert closed == {0: False, 17: False, 22: False, 27: False, 31: False,
                      36: True, 42: True, 48: True, 60: True}
    assert default_contours(68) == IBUG68_CONTOURS
    assert default_contours(68) is not IBUG68_CONTOURS
    assert default_contours(5) == [((0, 1, 2, 3, 4), False)]
    assert validate_contours(IBUG68_CONTOURS, 68) == IBUG68_CONTOURS


def test_validate_contours_and_edges():
    assert validate_contours([(np.array([2, 0]), np.True_)], 3) == [((2, 0), True)]
    for bad in ([((0, 3), False)], [((-1, 0), False)], [((), True)], [((0, 0), False)],
                [(0, 1)], [((0.5, 1), False)], [5]):
        with pytest.raises(ShapeError):
            validate_contours(bad, 3)
    assert contours_to_edges([((0, 1, 2), True), ((3, 4), False)]).tolist() == \
        [[0, 1], [1, 2], [2, 0], [3, 4]]
    assert contours_to_edges([]).shape == (0, 2)


# ---------------------------------------------------------------------------
# datasets

def make_good_folder(folder, n=5, n_points=4):
    folder.mkdir(exist_ok=True)
    rng = np.random.default_rng(1)
    for k in range(n):
        tiny_image(folder / f"s{k}.png", seed=k)
        write_pts(folder / f"s{k}.pts", rng.uniform(0, 40, (n_points, 2)))
    return folder


def test_load_dataset_good_folder(tmp_path):
    folder = make_good_folder(tmp_path / "good")
    (folder / "README.txt").write_text("not data")
    ds = load_dataset(folder)
    assert isinstance(ds, Dataset) and len(ds) == 5 and ds.n_points == 4
    assert ds.names == [f"s{k}" for k in range(5)]
    assert ds.image_paths[2].endswith("s2.png") and ds.landmark_paths[2].endswith("s2.pts")
    assert ds.contours == default_contours(4)
    image, points = ds[1]
    assert image.dtype == np.uint8 and image.shape == (48, 64, 3)
    np.testing.assert_array_equal(points, read_pts(folder / "s1.pts"))
    assert len(ds.images) == 5 and ds[-1][1] is ds.shapes[4]
    assert ds.shapes_array().shape == (5, 4, 2)
    with pytest.raises(IndexError):
        ds[5]

    lazy = load_dataset(folder, read_images=False)
    np.testing.assert_array_equal(lazy.image(3), ds.images[3])
    np.testing.assert_array_equal(lazy[3][0], ds[3][0])
    assert len(lazy.images) == 5


def test_dataset_subset(tmp_path):
    ds = load_dataset(make_good_folder(tmp_path / "good"))
    by_name = ds.subset(lambda name: name in ("s1", "s3"))
    assert by_name.names == ["s1", "s3"] and len(by_name.images) == 2
    assert ds.subset([4, 0]).names == ["s4", "s0"]
    assert ds.subset(np.array([True, False, True, False, False])).names == ["s0", "s2"]
    assert ds[1:3].names == ["s1", "s2"]
    assert len(ds.subset([])) == 0
    assert ds.subset([2]).contours == ds.contours
    np.testing.assert_array_equal(ds.subset([2])[0][1], ds.shapes[2])
    with pytest.raises(IndexError):
        ds.subset([7])
    with pytest.raises(IndexError):
        ds.subset(np.array([True, False]))


def test_load_dataset_reports_every_problem_at_once(tmp_path):
    folder = make_good_folder(tmp_path / "mixed", n=3, n_points=4)
    good = [[1, 1], [2, 2], [3, 3], [4, 4]]
    write_pts(folder / "orphan_points.pts", good)                        # no image
    tiny_image(folder / "orphan_image.jpg")                              # no landmarks
    tiny_image(folder / "truncated.png")
    write(folder / "truncated.pts", "version: 1\nn_points: 4\n{\n1 1\n2 2\n")
    tiny_image(folder / "garbage.png")
    (folder / "garbage.pts").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00 not landmarks")
    tiny_image(folder / "nan.bmp")
    write(folder / "nan.pts", pts_text(["1 1", "2 nan", "3 3", "4 4"]))
    (folder / "corrupt.jpg").write_bytes(b"\xff\xd8\xff\xe0 this is no jpeg")
    write_pts(folder / "corrupt.pts", good)
    tiny_image(folder / "three.png")
    write_pts(folder / "three.pts", good[:3])                            # 3 points, not 4
    tiny_image(folder / "UPPER.JPG")
    write_ljson(folder / "UPPER.ljson", good)                            # fine: upper-case ext
    (folder / "meta.json").write_text("{}")                              # ignored: no image

    with pytest.raises(DatasetError) as info:
        load_dataset(folder)
    err = info.value
    problems = err.problems
    assert err.folder == str(folder)
    expected = {
        "orphan_points.pts": "no image",
        "orphan_image.jpg": "no landmark file",
        "truncated.pts": "line 5",
        "garbage.pts": "line",
        "nan.pts": "line 5",
        "corrupt.jpg": "not a readable image",
        "three.pts": "3 points, but 4 of 5",
    }
    assert len(problems) == len(expected), "\n".join(problems)
    for name, word in expected.items():
        hits = [p for p in problems if name in p]
        assert len(hits) == 1 and word in hits[0], (name, problems)
    for p in problems:
        assert str(folder) in p
    assert "7 problem(s)" in str(err)

    # without reading images, the corrupt image goes unnoticed; everything else stays
    with pytest.raises(DatasetError) as info:
        load_dataset(folder, read_images=False)
    assert len(info.value.problems) == 6
    assert not any("corrupt" in p for p in info.value.problems)


def test_load_dataset_asf_and_preference(tmp_path):
    folder = tmp_path / "asf"
    folder.mkdir()
    tiny_image(folder / "face.png", width=64, height=48)
    write(folder / "face.asf", asf_text())
    ds = load_dataset(folder, read_images=False)
    assert ds.contours == [((0, 1, 2), False), ((3, 4, 5, 6), True)]
    np.testing.assert_allclose(ds.shapes[0][0], [0.1 * 64, 0.2 * 48])
    write_pts(folder / "face.pts", np.zeros((7, 2)))                     # .pts wins over .asf
    ds = load_dataset(folder)
    assert ds.landmark_paths[0].endswith("face.pts") and ds.contours == default_contours(7)


def test_load_dataset_bad_folders(tmp_path):
    with pytest.raises(DatasetError, match="does not exist"):
        load_dataset(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetError, match="no image with a landmark file"):
        load_dataset(tmp_path / "empty")
    write(tmp_path / "file.txt", "x")
    with pytest.raises(DatasetError, match="not a folder"):
        load_dataset(tmp_path / "file.txt")
    folder = tmp_path / "twins"
    folder.mkdir()
    tiny_image(folder / "a.png")
    tiny_image(folder / "a.jpg")
    write_pts(folder / "a.pts", [[1.0, 1.0]])
    with pytest.raises(DatasetError, match="several images"):
        load_dataset(folder)


# ---------------------------------------------------------------------------
# real data

def test_imm_every_asf_file():
    folder = shared_folder("imm_face_db")
    files = sorted(folder.glob("*.asf"))
    assert len(files) == 240
    for f in files:
        asf = read_asf_file(f)
        assert asf.n_points == 58, f
        assert asf.contours == IMM_CONTOURS, f
        assert asf.host_image == f.stem + ".jpg"
    for f in files:                             # size from the host image the file names
        pts = read_asf(f)
        assert pts.shape == (58, 2)
        assert np.all((pts >= 0) & (pts <= [639, 479])), f


def test_imm_load_dataset_and_person_split():
    folder = shared_folder("imm_face_db")
    ds = load_dataset(folder)
    assert len(ds) == 240 and ds.n_points == 58
    assert ds.contours == IMM_CONTOURS
    shapes = ds.shapes_array()
    assert np.all((shapes >= 0) & (shapes <= [639, 479]))
    assert all(img.shape == (480, 640, 3) and img.dtype == np.uint8 for img in ds.images)
    np.testing.assert_allclose(ds.shapes[0], read_asf(folder / "01-1m.asf"))
    train = ds.subset(lambda name: int(name.split("-")[0]) <= 30)
    test = ds.subset(lambda name: int(name.split("-")[0]) > 30)
    assert len(train) == 180 and len(test) == 60
    assert not set(train.names) & set(test.names)


def test_lfpw_testset():
    folder = shared_folder("lfpw", "testset")
    ds = load_dataset(folder, read_images=False)
    assert len(ds) == 224 and ds.n_points == 68
    assert all(s.shape == (68, 2) for s in ds.shapes)
    assert ds.contours == IBUG68_CONTOURS
    image, points = ds[0]
    assert image.shape[:2] == (320, 320) and points.shape == (68, 2)
