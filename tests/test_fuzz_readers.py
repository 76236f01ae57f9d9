"""Property-based tests of every reader: valid-looking files with adversarial numbers, sizes and
nesting give a result or one of the library's own errors (`aam.AAMError`), never another
exception.

Readers: ``.pts`` (`aam.read_pts`), ``.asf`` (`aam.read_asf`), ``.ljson`` (`aam.read_ljson`),
boxes files (`aam.evaluation.read_boxes`), model files (`aam.model_file.read_model_file` and
`aam.load_model`, on an AAM and an ASM with their metadata or arrays changed, and on archives
made from scratch). Each test runs `EXAMPLES` examples (``AAM_FUZZ_EXAMPLES`` in the
environment, default 40) with a deadline, from a fixed seed, so the whole file takes well under
a minute on two cores; no example database is written.
"""

import io
import json
import os
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

import aam
from aam.evaluation import read_boxes
from aam.model_file import read_model_file
from conftest import SYNTHETIC

EXAMPLES = int(os.environ.get("AAM_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, deadline=3000, database=None, derandomize=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# -- adversarial numbers ---------------------------------------------------------------------------

NON_FINITE = ["nan", "NaN", "-nan", "+nan", "NAN", "inf", "-inf", "+inf", "Inf", "Infinity", "-Infinity",
              "infinity", "nan(123)", "snan", "1e400", "-1e400", "1e309", "4.9e-325", "1e-400"]
DIGITS = st.text("0123456789", min_size=1, max_size=25)
LONG_DIGITS = st.integers(290, 1300).flatmap(lambda n: st.text("0123456789", min_size=n, max_size=n))
UNICODE_DIGITS = st.text(st.characters(categories=["Nd"]), min_size=1, max_size=6)
EXPONENT = st.one_of(st.integers(-420, 420), st.integers(-10 ** 30, 10 ** 30), st.just(10 ** 18)).map(str)
SIGN = st.sampled_from(["", "", "+", "-", "+-", "--", "\u2212"])


@st.composite
def number_texts(draw):
    """Text that looks like a number: signs, digits (ASCII, long, unicode), dots, exponents."""
    mantissa = draw(st.one_of(DIGITS, LONG_DIGITS, UNICODE_DIGITS,
                              st.tuples(DIGITS, DIGITS).map(".".join), DIGITS.map(lambda d: "." + d),
                              DIGITS.map(lambda d: d + "."), st.sampled_from(["0", "00", "-0", ".", ""])))
    exponent = draw(st.one_of(st.none(), st.tuples(st.sampled_from(["e", "E", "e+", "E-", "e--"]), EXPONENT)
                              .map("".join)))
    return draw(SIGN) + mantissa + (exponent or "")


# numbers the formats write (most tokens), then the adversarial ones
PLAIN = st.one_of(st.floats(-1e4, 1e4).map(repr), st.integers(-1000, 1000).map(str))
ODD_TEXT = st.text(st.characters(exclude_categories=["Cs", "Cc"]), max_size=6)
TOKENS = st.one_of(PLAIN, PLAIN, PLAIN, number_texts(), st.sampled_from(NON_FINITE), st.floats().map(repr),
                   st.integers(-(10 ** 400), 10 ** 400).map(str), st.text("0123456789+-.eE_xX,", max_size=12), ODD_TEXT)
# JSON numbers (as Python's json reads them): long, far exponents, NaN / Infinity; now and then not a number
JSON_EXPONENT = st.one_of(st.integers(-420, 420), st.integers(-10 ** 30, 10 ** 30)).map(str)
JSON_NUMBERS = st.one_of(
    st.floats(-1e4, 1e4).map(json.dumps), st.integers(-1000, 1000).map(str),
    st.integers(-(10 ** 450), 10 ** 450).map(str), LONG_DIGITS, st.floats().map(json.dumps),
    st.tuples(DIGITS.map(lambda d: d.lstrip("0") or "0"), st.sampled_from(["e", "E", ".5e"]), JSON_EXPONENT)
    .map("".join),
    st.sampled_from(["NaN", "Infinity", "-Infinity", "-0", "0e1000000000000000000", "1e-1000000000000000000",
                     "1e999999999999999999", "true", "null", '"1"', "[]", "{}"]))


def nested(inner, depth):
    return "[" * depth + inner + "]" * depth


NESTING = st.one_of(st.just(0), st.just(0), st.integers(0, 3), st.integers(60, 70), st.integers(200, 5000))


# Hypothesis draws the first choice of a list, and 0 of a range, most often: the rare case goes last.
RARELY = st.sampled_from([False] * 7 + [True])


@st.composite
def encoded(draw, text):
    """`text` as bytes: line ends, a BOM, an odd byte or a NUL now and then, truncation."""
    eol = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    data = text.replace("\n", eol).encode("utf-8", "surrogatepass")
    if draw(RARELY):
        data = b"\xef\xbb\xbf" + data
    if draw(RARELY):
        at = draw(st.integers(0, len(data)))
        data = data[:at] + draw(st.sampled_from([b"\0", b"\xff", b"\xed\xa0\x80", b"\r", b"{", b"}"])) + data[at:]
    if draw(RARELY):
        data = data[:len(data) - draw(st.integers(0, len(data)))]
    return data


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def only_our_errors(read, *args, **kwargs):
    """Run a reader; return its value, or None for an AAMError (anything else fails the test)."""
    try:
        return read(*args, **kwargs)
    except aam.AAMError:
        return None


def check_points(points):
    if points is not None:
        assert points.dtype == np.float64 and points.ndim == 2 and points.shape[1] == 2
        assert np.isfinite(points).all()


# -- landmark files --------------------------------------------------------------------------------

def often(strategy, hostile):
    """A strategy drawing from `strategy`, or now and then from `hostile`."""
    return st.builds(lambda good, odd, use: odd if use else good, strategy, hostile, RARELY)


def mostly(draw, value, hostile):
    """`value` (or a draw from it, when it is a strategy), or now and then a draw from `hostile`."""
    if draw(RARELY):
        return draw(hostile)
    return draw(value) if isinstance(value, st.SearchStrategy) else value


@st.composite
def pts_texts(draw):
    rows = draw(st.lists(st.tuples(TOKENS, TOKENS), max_size=6))
    n = mostly(draw, str(len(rows)), st.one_of(TOKENS, st.integers(0, 200_000).map(str)))
    version = mostly(draw, "1", TOKENS)
    head = mostly(draw, "version: {v}\nn_points: {n}\n", st.sampled_from(["n_points: {n}\n", "version: {v}\n",
                                                                           "n_points: {n}\nn_points: {n}\n"]))
    body = "".join(f"{x} {y}\n" for x, y in rows)
    return head.format(v=version, n=n) + "{\n" + body + "}\n" + mostly(draw, "", st.sampled_from(["\n\n", "junk\n"]))


@FUZZ
@given(data=pts_texts().flatmap(encoded))
def test_pts(folder, data):
    path = folder / "a.pts"
    path.write_bytes(data)
    check_points(only_our_errors(aam.read_pts, path))


@st.composite
def asf_texts(draw):
    n = draw(st.integers(0, 5))
    index = st.integers(0, max(n - 1, 0)).map(str)
    rel = st.floats(0, 1).map(repr)
    rows = []
    for k in range(n):
        cols = [mostly(draw, "0", TOKENS), mostly(draw, st.sampled_from(["0", "4"]), TOKENS),
                mostly(draw, rel, TOKENS), mostly(draw, rel, TOKENS), mostly(draw, str(k), TOKENS),
                mostly(draw, index, TOKENS), mostly(draw, index, TOKENS)]
        cols += mostly(draw, [], st.lists(TOKENS, max_size=4))
        rows.append(" \t".join(cols))
    count = mostly(draw, str(n), TOKENS)
    host = mostly(draw, "", st.text(st.characters(exclude_categories=["Cs", "Cc"]), max_size=10).map(lambda h: h + "\n"))
    return f"# hostile\n{count}\n" + "".join(r + "\n" for r in rows) + host


@FUZZ
@given(data=asf_texts().flatmap(encoded))
def test_asf(folder, data):
    path = folder / "a.asf"
    path.write_bytes(data)
    check_points(only_our_errors(aam.read_asf, path, (640, 480)))
    check_points(only_our_errors(aam.read_asf, path))             # the host image: named or missing


@st.composite
def ljson_texts(draw):
    number = st.floats(-1e4, 1e4).map(json.dumps)
    point = st.tuples(st.one_of(number, JSON_NUMBERS), st.one_of(number, JSON_NUMBERS)).map(lambda p: f"[{p[0]}, {p[1]}]")
    odd_point = st.one_of(st.lists(JSON_NUMBERS, max_size=4).map(lambda v: "[" + ", ".join(v) + "]"), st.just("null"))
    points = draw(st.lists(often(point, odd_point), max_size=5))
    points_text = nested("[" + ", ".join(points) + "]", mostly(draw, 0, NESTING))
    edge = mostly(draw, st.integers(0, 5).map(str), JSON_NUMBERS)
    edges = mostly(draw, [], st.lists(st.tuples(st.just(edge), JSON_NUMBERS).map(lambda e: f"[{e[0]}, {e[1]}]"),
                                      max_size=3))
    body = '{"points": ' + points_text + (', "connectivity": [' + ", ".join(edges) + "]" if edges else "") + "}"
    shape = draw(st.sampled_from(["2", "3", "1"]))
    version = mostly(draw, shape, st.one_of(st.sampled_from(["1", "2", "3", "2.0", '"2"', "true"]), JSON_NUMBERS))
    if shape == "2":
        text = '{"version": ' + version + ', "labels": [], "landmarks": ' + body + "}"
    elif shape == "3":
        text = '{"version": ' + version + ', "groups": {"g": {"landmarks": ' + body + "}}}"
    else:
        marks = ", ".join('{"point": ' + p + "}" for p in points)
        text = '{"version": ' + version + ', "groups": [{"label": "a", "landmarks": [' + marks + "]}]}"
    return nested(text, draw(NESTING)) if draw(RARELY) else text


@FUZZ
@given(data=ljson_texts().flatmap(encoded))
def test_ljson(folder, data):
    path = folder / "a.ljson"
    path.write_bytes(data)
    result = only_our_errors(aam.read_ljson, path, return_connectivity=True)
    if result is not None:
        points, edges = result
        check_points(points)
        assert edges.dtype == np.int64 and (edges.size == 0 or (0 <= edges.min() and edges.max() < len(points)))


@st.composite
def boxes_texts(draw):
    names = st.text(st.characters(exclude_categories=["Cs"]), max_size=8).map(json.dumps)
    value = st.floats(1, 500).map(json.dumps)
    one = often(value, JSON_NUMBERS)
    count = often(st.just(4), st.sampled_from([3, 5, 0, 1]))
    box = st.builds(lambda vs, depth, use: nested("[" + ", ".join(vs) + "]", depth if use else 0),
                    count.flatmap(lambda k: st.lists(one, min_size=k, max_size=k)), NESTING, RARELY)
    boxes = draw(st.lists(st.tuples(names, box), max_size=4))
    table = "{" + ", ".join(f"{n}: {b}" for n, b in boxes) + "}"
    return table if draw(st.booleans()) else '{"boxes": ' + table + "}"


@FUZZ
@given(data=boxes_texts().flatmap(encoded))
def test_boxes(folder, data):
    path = folder / "boxes.json"
    path.write_bytes(data)
    boxes = only_our_errors(read_boxes, path)
    if boxes is not None:
        for b in boxes.values():
            assert b.shape == (4,) and np.isfinite(b).all() and b[2] > 0 and b[3] > 0


# -- model files -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """An AAM and an ASM file, and their (meta, arrays)."""
    folder = tmp_path_factory.mktemp("models")
    data = aam.load_dataset(SYNTHETIC / "train")
    out = {}
    for kind, train in (("AAM", lambda: aam.AAM.train(data.images[:6], data.shapes[:6], detector=False,
                                                      start_regression={"n_samples": 2})),
                        ("ASM", lambda: aam.ASM.train(data.images[:6], data.shapes[:6]))):
        path = folder / f"{kind}.npz"
        train().save(path)
        out[kind] = read_model_file(path)
    return out


def npz_bytes(meta, arrays):
    buf = io.BytesIO()
    np.savez(buf, __meta__=np.array(json.dumps(meta, allow_nan=True)), **arrays)
    return buf.getvalue()


JSON_VALUES = st.recursive(
    st.one_of(st.none(), st.booleans(), st.integers(-(10 ** 400), 10 ** 400), st.integers(-3, 3),
              st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6)),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=8)


def leaves(value, path=()):
    """Every path into a JSON value (its containers too)."""
    yield path
    if isinstance(value, dict):
        for k, v in value.items():
            yield from leaves(v, path + (k,))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from leaves(v, path + (i,))


def replaced(value, path, new):
    if not path:
        return new
    out = dict(value) if isinstance(value, dict) else list(value)
    out[path[0]] = replaced(value[path[0]], path[1:], new)
    return out


ARRAY_DTYPES = st.sampled_from(["<f8", "<f4", "<f2", "<i4", "<i8", "|u1", "|b1", "<c16", "<U3", "|S2"])
ARRAYS = st.tuples(st.lists(st.integers(0, 6), max_size=3), ARRAY_DTYPES, st.sampled_from([0.0, np.nan, np.inf, 1e300, -1])
                   ).map(lambda a: np.full(tuple(a[0]), a[2] if a[1][1] in "fc" else 1).astype(a[1]))


@FUZZ
@given(kind=st.sampled_from(["AAM", "ASM"]), data=st.data())
def test_model_metadata_changed(models, folder, kind, data):
    meta, arrays = models[kind]
    path = data.draw(st.sampled_from(list(leaves(meta))))
    new = data.draw(st.one_of(JSON_VALUES, st.sampled_from([10 ** 400, -1, 0, 1e308, float("nan"), "", [], {}])))
    file = folder / "meta.npz"
    file.write_bytes(npz_bytes(replaced(meta, path, new), arrays))
    only_our_errors(read_model_file, file)
    only_our_errors(aam.load_model, file)


@pytest.mark.filterwarnings("ignore:invalid value", "ignore:Casting complex values")   # NaN and complex arrays
@FUZZ
@given(kind=st.sampled_from(["AAM", "ASM"]), data=st.data())
def test_model_arrays_changed(models, folder, kind, data):
    meta, arrays = models[kind]
    arrays = dict(arrays)
    key = data.draw(st.sampled_from(sorted(arrays)))
    action = data.draw(st.sampled_from(["drop", "replace", "reshape", "scale"]))
    if action == "drop":
        del arrays[key]
    elif action == "replace":
        arrays[key] = data.draw(ARRAYS)
    elif action == "reshape":
        arrays[key] = arrays[key].reshape(-1)[:data.draw(st.integers(0, max(arrays[key].size, 1)))]
    else:
        arrays[key] = arrays[key] * data.draw(st.sampled_from([np.nan, np.inf, 0.0, -1.0, 1e300]))
    file = folder / "arrays.npz"
    file.write_bytes(npz_bytes(meta, arrays))
    only_our_errors(read_model_file, file)
    only_our_errors(aam.load_model, file)


@FUZZ
@given(kind=st.sampled_from(["AAM", "ASM"]), data=st.data())
def test_model_bytes_damaged(models, folder, kind, data):
    meta, arrays = models[kind]
    raw = bytearray(npz_bytes(meta, arrays))
    for _ in range(data.draw(st.integers(0, 3))):
        raw[data.draw(st.integers(0, len(raw) - 1))] = data.draw(st.integers(0, 255))
    raw = raw[:data.draw(st.one_of(st.just(len(raw)), st.integers(0, len(raw))))]
    file = folder / "bytes.npz"
    file.write_bytes(bytes(raw))
    only_our_errors(read_model_file, file)
    only_our_errors(aam.load_model, file)


NPY_DESCR = st.one_of(ARRAY_DTYPES, st.sampled_from(["|O", "<M8[s]", "|V4", "<q9", "", "[('a', '<f8')]",
                                                     "[('a', '|O')]", "('<f8', (2,))", ">f8", "<U0"]))


@st.composite
def npy_members(draw):
    """A .npy member: mostly a plain header and the data it declares, now and then anything."""
    shape = draw(st.lists(often(st.integers(0, 4), st.one_of(st.integers(-2, 2 ** 62), st.just(2 ** 40))), max_size=3))
    descr = mostly(draw, st.sampled_from(["<f8", "<f4", "<i4", "|u1", "<U3"]), NPY_DESCR)
    fortran = mostly(draw, st.sampled_from(["False", "True"]), st.sampled_from(["'yes'", "0", "None"]))
    header = "{'descr': " + (descr if descr.startswith(("[", "(")) else repr(descr)) + ", 'fortran_order': " \
        + fortran + ", 'shape': (" + "".join(f"{n}, " for n in shape) + "), }"
    version = mostly(draw, st.sampled_from([(1, 0), (2, 0)]), st.sampled_from([(3, 0), (9, 9), (0, 0)]))
    size = 2 if version == (1, 0) else 4
    header += " " * ((-(len(header) + 7 + size)) % 64) + "\n"
    try:
        expected = int(np.prod(shape, dtype=object)) * np.dtype(descr).itemsize if all(n >= 0 for n in shape) else 0
    except (TypeError, ValueError):
        expected = 0
    body = mostly(draw, bytes(min(expected, 4096)), st.binary(max_size=64))
    return b"\x93NUMPY" + bytes(version) + len(header).to_bytes(size, "little") + header.encode() + body


@pytest.mark.filterwarnings("ignore:Duplicate name")          # a second __meta__.npy, on purpose
@FUZZ
@given(members=st.lists(st.tuples(often(st.sampled_from(["a.npy", "b.npy", "c.npy", "d.npy"]),
                                        st.sampled_from(["__meta__.npy", "../e.npy", "f", "/g.npy", "h\\i.npy"])),
                                  npy_members()), max_size=4, unique_by=lambda m: m[0]),
       meta=st.one_of(JSON_VALUES, st.fixed_dictionaries({"format": st.just("aam-model"), "version": st.just(1),
                                                          "kind": st.sampled_from(["AAM", "ASM", "X"])})),
       compression=st.sampled_from([zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED]))
def test_model_archives_from_scratch(folder, members, meta, compression):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression) as z:
        z.writestr("__meta__.npy", _meta_member(meta))
        for name, data in members:
            z.writestr(name, data)
    file = folder / "scratch.npz"
    file.write_bytes(buf.getvalue())
    only_our_errors(read_model_file, file)
    only_our_errors(aam.load_model, file)


def _meta_member(meta):
    buf = io.BytesIO()
    np.save(buf, np.array(json.dumps(meta)))
    return buf.getvalue()


def test_the_examples_are_bounded():
    assert 1 <= EXAMPLES <= 10_000 and FUZZ.deadline is not None


@seed(18)
@FUZZ
@given(st.text(max_size=200))
def test_any_text_is_a_pts_or_a_named_error(folder, text):
    path = folder / "t.pts"
    path.write_bytes(text.encode("utf-8", "surrogatepass"))
    check_points(only_our_errors(aam.read_pts, path))
    only_our_errors(aam.read_ljson, path)
    only_our_errors(read_boxes, path)


# Metadata that read_model_file accepts as JSON but the model classes must refuse: values that
# once escaped from AAM / ASM as builtin exceptions or allocated what they declared.
MODEL_CLASS_ESCAPES = [
    ("AAM", ("training",), [0, 0]),                          # dict(meta) of a list
    ("AAM", ("n_points",), float("inf")),                    # int(inf)
    ("AAM", ("levels", 0, "frame_size", 0), float("inf")),   # the warp: int(inf)
    ("AAM", ("levels", 1, "frame_size", 1), 10 ** 9),        # past MAX_FRAME_PIXELS: MemoryError
    ("AAM", ("start_regression", "n_stages"), float("inf")),
    ("ASM", ("training", "noise"), [[1, 2]]),                # float(list)
]


@pytest.mark.parametrize("kind,path,value", MODEL_CLASS_ESCAPES)
def test_model_metadata_the_model_classes_refuse(models, folder, kind, path, value):
    meta, arrays = models[kind]
    file = folder / "escape.npz"
    file.write_bytes(npz_bytes(replaced(meta, path, value), arrays))
    with pytest.raises(aam.ModelFileError, match="escape.npz"):
        aam.load_model(file)
