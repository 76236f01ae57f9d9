"""Hostile requests to the annotation server (``tools/annotate/server.py``).

Each case starts a server on a free port of 127.0.0.1, in a thread, over a
folder of two small images, sends raw bytes over a socket and checks what
came back: which responses, whether the connection was closed, whether any
file of the folder changed, whether the server still serves. A case returns
normally when the server behaved and raises ``AssertionError`` saying what
went wrong otherwise (counted as a traceback). ``tests/test_annotate.py``
uses the helpers and the catalogues of hostile bodies defined here.
"""

import contextlib
import json
import os
import socket
import threading
import time
from pathlib import Path

import cv2
import numpy as np

from aam.annotate_cli import server_module
from aam.limits import MAX_JSON_DEPTH, MAX_NUMBER_DIGITS
from hostile_cases import Case

__all__ = ["cases", "running", "raw_request", "exchange", "snapshot", "save_body", "HOSTILE_BODIES",
           "SMUGGLING", "write_images"]

server = server_module()

IMAGES = ("a.png", "b.jpg")
N_POINTS = 68                      # the built-in template of a folder without .pts files
OLD = 3600.0                       # seconds: a temporary file this old is stale


# ---------------------------------------------------------------------------
# helpers (also used by tests/test_annotate.py)

def write_images(folder):
    """Two small images in `folder` (created): ``a.png``, ``b.jpg``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    ramp = np.add.outer(np.arange(48), np.arange(64)).astype(np.uint8) * 2
    for name in IMAGES:
        cv2.imwrite(str(folder / name), ramp)
    return folder


@contextlib.contextmanager
def running(folder, template=None, request_timeout=None):
    """An annotation server for `folder` on a free port, serving in a thread."""
    srv = server.make_server(folder, template, port=0)
    if request_timeout is not None:
        srv.request_timeout = request_timeout
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        yield srv
    finally:
        srv.shutdown()
        srv.server_close()
        thread.join(5)


def raw_request(method, path, port, body=b"", *, headers=(), host=None, length="auto"):
    """The bytes of one HTTP/1.1 request, exactly as given.

    `headers` is a sequence of ``(name, value)`` (repeats allowed); `length`
    is the ``Content-Length`` value: ``"auto"`` (the body's length, for a
    POST or a non-empty body), ``None`` (no such header) or a string.
    """
    lines = [f"{method} {path} HTTP/1.1", f"Host: {host if host is not None else f'127.0.0.1:{port}'}"]
    lines += [f"{k}: {v}" for k, v in headers]
    if length == "auto":
        length = str(len(body)) if body or method == "POST" else None
    if length is not None:
        lines.append(f"Content-Length: {length}")
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1") + body


def save_body(points=None, **extra):
    """A save request's JSON body: every point placed unless `points` is given."""
    if points is None:
        points = [[10.0 + i, 20.0 + i / 2] for i in range(N_POINTS)]
    return json.dumps({"points": points, **extra}).encode()


def save_request(port, name=IMAGES[0], headers=(("Content-Type", "application/json"),)):
    """A complete, same-origin request saving every point of image `name`."""
    return raw_request("POST", f"/api/landmarks/{name}", port, save_body(), headers=headers)


def _responses(data, head=False):
    """``[(status, headers, body)]`` parsed from the bytes a server sent (HEAD: no bodies)."""
    out = []
    while data:
        end = data.find(b"\r\n\r\n")
        if end < 0 or not data.startswith(b"HTTP/1."):
            out.append((None, {}, data))               # bytes that are not a response
            break
        lines = data[:end].decode("latin-1").split("\r\n")
        headers = {}
        for line in lines[1:]:
            k, _, v = line.partition(":")
            headers[k.strip().lower()] = v.strip()
        n = 0 if head else int(headers.get("content-length", "0"))
        out.append((int(lines[0].split()[1]), headers, data[end + 4:end + 4 + n]))
        data = data[end + 4 + n:]
    return out


def exchange(port, raw, *, wait=5.0, head=False, pause=None):
    """Send `raw` on one connection; ``(responses, closed)``.

    `responses` as ``[(status, headers, body)]``; `closed` is whether the
    server closed the connection within `wait` seconds of its last byte.
    `pause`, if given, is ``(k, seconds)``: send ``raw[:k]``, wait, then the rest.
    """
    data, closed = b"", False
    with socket.create_connection(("127.0.0.1", port), timeout=wait) as sock:
        try:
            if pause is not None:
                sock.sendall(raw[:pause[0]])
                time.sleep(pause[1])
                raw = raw[pause[0]:]
            sock.sendall(raw)
        except (BrokenPipeError, ConnectionResetError):
            pass
        try:
            while True:
                chunk = sock.recv(1 << 16)
                if not chunk:
                    closed = True
                    break
                data += chunk
        except socket.timeout:
            pass
        except ConnectionResetError:
            closed = True
    return _responses(data, head), closed


def snapshot(folder):
    """``{name: bytes}`` of every file of `folder` (hidden ones included)."""
    return {p.name: p.read_bytes() for p in Path(folder).iterdir() if p.is_file()}


def still_serving(port):
    """Assert that a fresh connection gets the state (200)."""
    responses, _ = exchange(port, raw_request("GET", "/api/state", port, headers=[("Connection", "close")]))
    assert [r[0] for r in responses] == [200], f"the server no longer serves: {responses!r:.300}"


# ---------------------------------------------------------------------------
# catalogues

def _points(value):
    """68 points, the first one's x being `value` (JSON text)."""
    rest = ", ".join("[10, 20]" for _ in range(N_POINTS - 1))
    return b'{"points": [[' + value + b', 20], ' + rest.encode() + b"]}"


_OK_POINTS = [[10.0, 20.0]] * N_POINTS

#: Save bodies the server must answer with 400, changing nothing, by class.
HOSTILE_BODIES = {
    "numbers": [
        _points(b"1" * 400),                                   # OverflowError in float()
        _points(b"-" + b"9" * (MAX_NUMBER_DIGITS + 1)),
        _points(b"7" * 100_000),                               # past Python's int_max_str_digits
        _points(b"1e400"), _points(b"-1e400"), _points(b"1e999999999"),
        _points(b"0." + b"0" * 2000 + b"1"), _points(b"1" * 2000 + b".5"),
        _points(b"NaN"), _points(b"Infinity"), _points(b"-Infinity"),
        _points(b"1000001"),                                   # beyond MAX_COORD
        json.dumps({"points": _OK_POINTS, "occluded": [False] * 67}).encode()[:-2] + b', NaN]}',
    ],
    "nesting": [
        b"[" * 100_000,
        b'{"points": ' * 50_000,
        b"[" * 100_000 + b"]" * 100_000,
        b'{"points": ' + b"[" * (MAX_JSON_DEPTH + 1) + b"]" * (MAX_JSON_DEPTH + 1) + b"}",
        b'{"points": "\\' + b"[" * 100_000,                    # an unterminated string, then brackets
        b'{"points": "' + b"[" * 100_000 + b'"}',              # brackets in a string: a shape error
    ],
    "shapes": [
        b"[]", b'"points"', b"1", b"null", b"true", b'{"points": {}}', b'{}',
        json.dumps({"points": [[1, 2, 3]] * N_POINTS}).encode(),
        json.dumps({"points": [["1", "2"]] * N_POINTS}).encode(),
        json.dumps({"points": [{"x": 1, "y": 2}] * N_POINTS}).encode(),
        json.dumps({"points": [[[1, 2]]] * N_POINTS}).encode(),
        json.dumps({"points": _OK_POINTS[:-1]}).encode(),
        json.dumps({"points": _OK_POINTS + [[1, 2]]}).encode(),
        json.dumps({"points": _OK_POINTS, "occluded": [True] * (N_POINTS - 1)}).encode(),
        json.dumps({"points": _OK_POINTS, "occluded": [1] * N_POINTS}).encode(),
        json.dumps({"points": _OK_POINTS, "replace_malformed": "no"}).encode(),
        json.dumps({"points": _OK_POINTS, "extra": 1}).encode(),
        json.dumps({"\ud800": _OK_POINTS}).encode(),
    ],
    "booleans": [
        json.dumps({"points": [[True, False]] * N_POINTS}).encode(),
        json.dumps({"points": [[1, True]] + _OK_POINTS[1:]}).encode(),
        json.dumps({"points": True}).encode(),
        json.dumps({"points": _OK_POINTS, "occluded": True}).encode(),
        json.dumps({"points": _OK_POINTS, "replace_malformed": 1}).encode(),
    ],
    "encoding": [
        b'{"points": "\xff\xfe"}', '{"points": "\xe9"}'.encode("latin-1"), "{}".encode("utf-16"),
        "{}".encode("utf-32"),
        b"\xef\xbb\xbf" + json.dumps({"points": _OK_POINTS}).encode(),  # a BOM
        b'{"points": "\xc0\xaf"}', b'{"points": "\xed\xa0\x80"}',     # overlong, encoded surrogate
        json.dumps({"points": _OK_POINTS}).encode() + b"\x00", b"{not json", b"",
    ],
}


#: ``(name, raw request bytes for a port, head)``: each smuggles a same-origin save of ``a.png`` behind
#: a request the server must refuse; exactly one response, then the connection closed, nothing written.
def SMUGGLING(port):
    inner = save_request(port)
    n = str(len(inner))
    post = "/api/landmarks/a.png"
    text = [("Content-Type", "text/plain")]
    js = [("Content-Type", "application/json")]
    cases = [
        ("cross-site text/plain POST", raw_request(
            "POST", post, port, inner, headers=text + [("Origin", "http://evil.example")]), False),
        ("cross-site Sec-Fetch-Site POST", raw_request(
            "POST", post, port, inner, headers=text + [("Sec-Fetch-Site", "cross-site")]), False),
        ("foreign Host POST", raw_request("POST", post, port, inner, headers=text, host="evil.example"), False),
        ("same-origin text/plain POST (415)", raw_request("POST", post, port, inner, headers=text), False),
        ("POST to an unknown path (404), then a save", raw_request("POST", "/api/nothing", port, b"{}", headers=js) + inner, False),
        ("POST of an image that is not there (404), then a save", raw_request(
            "POST", "/api/landmarks/zz.png", port, b"{}", headers=js) + inner, False),
        ("GET with a Content-Length", raw_request("GET", "/api/state", port, inner), False),
        ("HEAD with a Content-Length", raw_request("HEAD", "/api/state", port, inner), True),
        ("GET with Transfer-Encoding", raw_request(
            "GET", "/api/state", port, b"0\r\n\r\n" + inner, headers=[("Transfer-Encoding", "chunked")],
            length=None), False),
        ("POST with Transfer-Encoding and Content-Length", raw_request(
            "POST", post, port, b"0\r\n\r\n" + inner, headers=js + [("Transfer-Encoding", "chunked")],
            length="5"), False),
        ("POST with two Content-Lengths", raw_request(
            "POST", post, port, inner, headers=js + [("Content-Length", "0")],
            length=n), False),
        ("GET with a header line hiding its Content-Length", raw_request(
            "GET", "/api/state", port, inner, headers=[("X-Bad ", "1")]), False),
        ("POST without Content-Length (411)", raw_request("POST", post, port, inner, headers=js, length=None),
         False),
        ("POST of bad JSON, then a save", raw_request(
            "POST", post, port, b"{not json", headers=js) + inner, False),
        ("PUT with a body (405)", raw_request("PUT", post, port, inner), False),
    ]
    for value in ("+2", "0x2", "2 2", "0_2", "-0", "1e1", "9" * 30):       # int() takes "+2" and "0_2"
        cases.append((f"POST with Content-Length {value!r}", raw_request(
            "POST", post, port, b"{}" + inner, headers=js, length=value),
            False))
    return cases


# ---------------------------------------------------------------------------
# the cases

def _check_smuggling(folder, raw_of, head):
    def run():
        with running(folder) as srv:
            port = srv.server_address[1]
            before = snapshot(folder)
            responses, closed = exchange(port, raw_of(port), head=head)
            statuses = [r[0] for r in responses]
            assert len(responses) == 1 and statuses[0] >= 400, f"answers {statuses}, expected one refusal"
            assert closed, "the connection was left open after a refusal"
            assert snapshot(folder) == before, "a file of the folder changed"
            still_serving(port)
    return run


def _check_body(folder, body):
    def run():
        with running(folder) as srv:
            port = srv.server_address[1]
            before = snapshot(folder)
            responses, closed = exchange(port, raw_request(
                "POST", "/api/landmarks/a.png", port, body, headers=[("Content-Type", "application/json")]))
            assert [r[0] for r in responses] == [400], f"answers {[r[0] for r in responses]}, expected [400]"
            message = json.loads(responses[0][2])["error"]
            assert message and "internal" not in message, f"unclear message {message!r}"
            assert closed, "the connection was left open after a refusal"
            assert snapshot(folder) == before, "a file of the folder changed"
            still_serving(port)
    return run


def _check_pipelined_gets(folder):
    def run():
        with running(folder) as srv:
            port = srv.server_address[1]
            raw = raw_request("GET", "/api/state", port) + raw_request(
                "GET", "/api/image/a.png", port, headers=[("Connection", "close")])
            responses, closed = exchange(port, raw)
            assert [r[0] for r in responses] == [200, 200] and closed, f"answers {[r[0] for r in responses]}"
    return run


def _check_refused_then_pipelined(folder):
    def run():
        with running(folder) as srv:
            port = srv.server_address[1]
            before = snapshot(folder)
            raw = raw_request("GET", "/api/state", port, host="evil.example") + save_request(port)
            responses, closed = exchange(port, raw)
            assert [r[0] for r in responses] == [403] and closed, f"answers {[r[0] for r in responses]}"
            assert snapshot(folder) == before, "the pipelined save was served"
    return run


def _check_stalled_body(folder):
    def run():
        with running(folder, request_timeout=1.0) as srv:
            port = srv.server_address[1]
            raw = save_request(port)
            with socket.create_connection(("127.0.0.1", port), timeout=10) as stalled:
                stalled.sendall(raw[:len(raw) - 100])                # the body never ends
                still_serving(port)                                  # others are served meanwhile
                t0 = time.monotonic()
                stalled.settimeout(10)
                data = b""
                while chunk := stalled.recv(1 << 16):
                    data += chunk
                assert time.monotonic() - t0 < 8, "a stalled body held its connection"
            assert not os.path.exists(os.path.join(folder, "a.pts")), "a stalled save was written"
    return run


def _check_temp_cleanup(folder):
    def run():
        names = {".a.pts.0123456789ab.tmp": OLD, ".a.annotate.json.0123456789ab.tmp": OLD,
                 ".b.pts.fedcba987654.tmp": OLD,
                 ".a.pts.ba9876543210.tmp": 0, ".b.annotate.json.aaaaaaaaaaaa.tmp": 0,   # fresh: a save going on
                 ".c.pts.0123456789ab.tmp": OLD, ".a.pts.XYZ.tmp": OLD, "a.pts.0123456789ab.tmp": OLD,
                 ".a.png.0123456789ab.tmp": OLD, ".a.pts.0123456789ab.tmp.bak": OLD}
        now = time.time()
        for name, age in names.items():
            path = os.path.join(folder, name)
            with open(path, "w") as f:
                f.write("half a file")
            os.utime(path, (now - age, now - age))
        os.mkdir(os.path.join(folder, ".b.annotate.json.0123456789ab.tmp"))
        os.utime(os.path.join(folder, ".b.annotate.json.0123456789ab.tmp"), (now - OLD, now - OLD))
        with running(folder):
            pass
        left = set(os.listdir(folder))
        removed = {n for n in names if n not in left}
        assert removed == {".a.pts.0123456789ab.tmp", ".a.annotate.json.0123456789ab.tmp",
                           ".b.pts.fedcba987654.tmp"}, f"removed {sorted(removed)}"
        assert ".b.annotate.json.0123456789ab.tmp" in left, "a folder was removed"
    return run


def _check_sidecar(folder, text):
    def run():
        with open(os.path.join(folder, "a.annotate.json"), "wb") as f:
            f.write(text)
        with running(folder) as srv:
            port = srv.server_address[1]
            responses, _ = exchange(port, raw_request("GET", "/api/landmarks/a.png", port,
                                                      headers=[("Connection", "close")]))
            assert [r[0] for r in responses] == [200], f"answers {[r[0] for r in responses]}"
            record = json.loads(responses[0][2], parse_constant=lambda c: c)   # NaN would be text here
            assert record["warning"] and record["source"] == "none", f"record {record!r:.300}"
            still_serving(port)
    return run


_SIDECARS = [
    b"[" * 100_000,
    json.dumps({"format": "aam-annotate", "n_points": N_POINTS, "occluded": [False] * N_POINTS,
                "pts_sha256": None, "points": [[1, 2]] * N_POINTS}).encode().replace(b"[1, 2]", b"[1e999, 2]", 1),
    json.dumps({"format": "aam-annotate", "n_points": N_POINTS, "occluded": [False] * N_POINTS,
                "pts_sha256": None, "points": [[1, 2]] * N_POINTS}).encode().replace(b"[1, 2]", b"[NaN, 2]", 1),
    json.dumps({"format": "aam-annotate", "n_points": N_POINTS, "occluded": [False] * N_POINTS,
                "pts_sha256": None, "points": [[1, 2]] * N_POINTS}).encode().replace(b"[1, 2]",
                                                                                    b"[" + b"1" * 400 + b", 2]", 1),
    b"\xff\xfe not text",
]


def _check_pipes(folder):
    def run():
        for name in ("a.pts", "a.annotate.json", "zz.pts"):
            os.mkfifo(os.path.join(folder, name))
        with running(folder) as srv:                           # the start reads the folder's .pts files
            port = srv.server_address[1]
            responses, _ = exchange(port, raw_request("GET", "/api/landmarks/a.png", port,
                                                      headers=[("Connection", "close")]))
            assert [r[0] for r in responses] == [200], f"answers {[r[0] for r in responses]}"
            record = json.loads(responses[0][2])
            assert record["error"] and record["warning"], f"record {record!r:.300}"
            still_serving(port)
    return run


def cases(folder):
    folder = Path(folder)
    out = []
    for name, _, head in SMUGGLING(0):
        sub = write_images(folder / f"smuggle{len(out)}")
        out.append(Case(f"smuggling: {name}", _check_smuggling(
            sub, lambda port, name=name: next(r for n, r, _ in SMUGGLING(port) if n == name), head), "ok"))
    for kind, bodies in HOSTILE_BODIES.items():
        for i, body in enumerate(bodies):
            sub = write_images(folder / f"{kind}{i}")
            out.append(Case(f"body: {kind} {i}: {body[:40]!r}", _check_body(sub, body), "ok"))
    for i, text in enumerate(_SIDECARS):
        sub = write_images(folder / f"sidecar{i}")
        out.append(Case(f"sidecar {i}: {text[:40]!r}", _check_sidecar(sub, text), "ok"))
    out += [
        Case("pipelined GETs are both served", _check_pipelined_gets(write_images(folder / "pipe")), "ok"),
        Case("a refused request, then a pipelined save", _check_refused_then_pipelined(
            write_images(folder / "pipe2")), "ok"),
        Case("named pipes as landmark files", _check_pipes(write_images(folder / "pipes")), "ok"),
        Case("a body that never ends", _check_stalled_body(write_images(folder / "stall")), "ok"),
        Case("stale temporary files removed on start, others kept", _check_temp_cleanup(
            write_images(folder / "temp")), "ok"),
    ]
    return out
