"""The landmark annotation tool (tools/annotate): safety rules and saving over plain HTTP,
the CLI route, and browser tests in real headless Chromium (Debian's ``chromium``
driven by Playwright; skipped with a message when either is missing)."""

import http.client
import http.server
import io
import json
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.parse

import numpy as np
import pytest

import aam
from aam import annotate_cli
from aam.limits import MAX_JSON_DEPTH, MAX_NUMBER_DIGITS
from conftest import ROOT, SYNTHETIC

sys.path.insert(0, str(ROOT / "benchmarks"))
from hostile_cases import server as hostile  # noqa: E402  (raw requests and hostile inputs, shared)

server = annotate_cli.server_module()

NAMES = ["face_0000.jpg", "face_0001.jpg", "face_0002.jpg"]
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def truth(name):
    return aam.read_pts(SYNTHETIC / "test" / (os.path.splitext(name)[0] + ".pts"))


@pytest.fixture
def folder(tmp_path):
    images = tmp_path / "images"
    images.mkdir()
    for name in NAMES:
        shutil.copy(SYNTHETIC / "test" / name, images / name)
    (tmp_path / "secret.png").write_bytes(b"SECRET-OUTSIDE")
    (tmp_path / "secret.pts").write_text("SECRET-OUTSIDE\n")
    return images


class Running:
    """A server for `folder` on a free port of 127.0.0.1, in a thread."""

    def __init__(self, folder, template=None):
        self.server = server.make_server(folder, template, port=0)
        self.port = self.server.server_address[1]
        self.url = self.server.url
        self.thread = threading.Thread(target=self.server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.server.shutdown()
        self.server.server_close()
        self.thread.join(5)

    def request(self, method, path, body=None, headers=None, host=None):
        """Send `path` exactly as given; ``(status, body bytes)``."""
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        try:
            conn.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
            conn.putheader("Host", host if host is not None else f"127.0.0.1:{self.port}")
            data = None
            if body is not None:
                data = body if isinstance(body, bytes) else json.dumps(body).encode()
                conn.putheader("Content-Length", str(len(data)))
            if headers is None:
                headers = {"Content-Type": "application/json"} if body is not None else {}
            for k, v in headers.items():
                conn.putheader(k, v)
            conn.endheaders(data)
            r = conn.getresponse()
            return r.status, r.read()
        finally:
            conn.close()

    def json(self, method, path, body=None, **kw):
        status, data = self.request(method, path, body, **kw)
        return status, json.loads(data)


def q(name):
    return urllib.parse.quote(name, safe="")


def full(points):
    return [[float(x), float(y)] for x, y in points]


# ---------------------------------------------------------------------------
# HTTP: what is served, what is refused

def test_state_lists_images_and_serves_them(folder):
    (folder / "notes.txt").write_text("not an image")
    (folder / ".hidden.png").write_bytes(b"x")
    with Running(folder) as s:
        status, st = s.json("GET", "/api/state")
        assert status == 200
        assert [i["name"] for i in st["images"]] == NAMES
        assert st["counts"] == {"done": 0, "total": 3}
        assert st["template"]["n_points"] == 68 and st["model"] is None
        assert st["template"]["names"][36] == "right eye 1" and st["template"]["names"][0] == "jaw 1"
        assert st["template"]["contours"][0] == [list(range(17)), False]
        status, data = s.request("GET", "/api/image/face_0001.jpg")
        assert status == 200 and data == (folder / "face_0001.jpg").read_bytes()
        status, page = s.request("GET", "/")
        assert status == 200 and b"<canvas" in page
        assert s.request("GET", "/static/app.js")[0] == 200


@pytest.mark.parametrize("path", [
    "/api/image/../secret.png", "/api/image/..%2fsecret.png", "/api/image/%2e%2e%2fsecret.png",
    "/api/image/%2e%2e/secret.png", "/api/image/..%5csecret.png", "/static/../server.py",
    "/static/%2e%2e%2fserver.py", "/../secret.png", "/api/landmarks/..%2Fsecret.png",
    "/api/image/%2Fetc%2Fpasswd", "/api/image//etc/passwd", "/api/image/%00.png",
])
def test_paths_outside_the_folder_are_refused(folder, path):
    with Running(folder) as s:
        status, data = s.request("GET", path)
        assert status in (400, 403, 404), path
        assert b"SECRET" not in data and b"root:" not in data


def test_absolute_path_and_symlink_out_are_refused(folder):
    secret = folder.parent / "secret.png"
    (folder / "link.png").symlink_to(secret)
    (folder / "inside.png").symlink_to(folder / "face_0000.jpg")   # a link within the folder is fine
    with Running(folder) as s:
        status, data = s.request("GET", "/api/image/" + q(str(secret)))
        assert status == 403 and b"SECRET" not in data
        names = [i["name"] for i in s.json("GET", "/api/state")[1]["images"]]
        assert "link.png" not in names and "inside.png" in names
        status, data = s.request("GET", "/api/image/link.png")
        assert status == 403 and b"SECRET" not in data
        assert s.request("GET", "/api/image/inside.png")[0] == 200


def test_landmark_link_out_of_the_folder_is_not_read_nor_written(folder):
    (folder / "face_0001.pts").symlink_to(folder.parent / "secret.pts")
    with Running(folder) as s:
        status, rec = s.json("GET", "/api/landmarks/face_0001.jpg")
        assert status == 200 and "link out of the folder" in rec["error"] and "SECRET" not in json.dumps(rec)
        status, _ = s.json("POST", "/api/landmarks/face_0001.jpg",
                           {"points": full(truth("face_0001.jpg")), "replace_malformed": True})
        assert status == 403
    assert (folder.parent / "secret.pts").read_text() == "SECRET-OUTSIDE\n"


def test_non_image_and_hidden_files_are_refused(folder):
    (folder / "notes.txt").write_text("private notes")
    aam.write_pts(folder / "face_0000.pts", truth("face_0000.jpg"))
    (folder / ".hidden.png").write_bytes(b"hidden")
    with Running(folder) as s:
        for name in ("notes.txt", "face_0000.pts", ".hidden.png", "face_0000.annotate.json"):
            status, data = s.request("GET", "/api/image/" + q(name))
            assert status == 403, name
            assert b"private" not in data and b"hidden" != data
        assert s.request("GET", "/api/image/missing.png")[0] == 404
        assert s.request("GET", "/static/missing.js")[0] == 404


def test_foreign_host_and_origin_are_refused(folder):
    body = {"points": full(truth("face_0000.jpg"))}
    with Running(folder) as s:
        for host in ("evil.example", f"evil.example:{s.port}", f"127.0.0.1:{s.port + 1}", ""):
            assert s.request("GET", "/api/state", host=host)[0] == 403, host
        assert s.request("GET", "/api/state", host=f"localhost:{s.port}")[0] == 200
        for origin in ("http://evil.example", f"http://127.0.0.1:{s.port + 1}", "null",
                       f"https://127.0.0.1:{s.port}"):
            status, _ = s.request("POST", "/api/landmarks/face_0000.jpg", body,
                                  headers={"Content-Type": "application/json", "Origin": origin})
            assert status == 403, origin
        status, _ = s.request("POST", "/api/landmarks/face_0000.jpg", body,
                              headers={"Content-Type": "application/json", "Sec-Fetch-Site": "cross-site"})
        assert status == 403
        assert not (folder / "face_0000.pts").exists()
        status, _ = s.request("POST", "/api/landmarks/face_0000.jpg", body,
                              headers={"Content-Type": "application/json", "Origin": f"http://127.0.0.1:{s.port}"})
        assert status == 200 and (folder / "face_0000.pts").exists()
        assert s.request("OPTIONS", "/api/landmarks/face_0000.jpg")[0] == 405


def test_oversized_and_non_json_bodies_are_refused(folder):
    with Running(folder) as s:
        conn = http.client.HTTPConnection("127.0.0.1", s.port, timeout=10)
        conn.putrequest("POST", "/api/landmarks/face_0000.jpg", skip_host=True)
        conn.putheader("Host", f"127.0.0.1:{s.port}")
        conn.putheader("Content-Type", "application/json")
        conn.putheader("Content-Length", str(50 << 20))
        conn.endheaders()
        assert conn.getresponse().status == 413
        conn.close()
        try:   # a real body over the limit: refused before it is read
            status = s.request("POST", "/api/landmarks/face_0000.jpg", b"[" + b"0," * (server.MAX_BODY // 2) + b"0]")[0]
        except (ConnectionResetError, BrokenPipeError):
            status = 413
        assert status == 413
        assert s.request("POST", "/api/landmarks/face_0000.jpg", b"points=1",
                         headers={"Content-Type": "application/x-www-form-urlencoded"})[0] == 415
        assert s.request("POST", "/api/landmarks/face_0000.jpg", b"{not json")[0] == 400
        assert s.request("POST", "/api/landmarks/face_0000.jpg", {"points": [[1, 2]]})[0] == 400
    assert not (folder / "face_0000.pts").exists()


# ---------------------------------------------------------------------------
# HTTP: smuggling, framing, hostile bodies (raw sockets; helpers and catalogues from
# benchmarks/hostile_cases/server.py, which the hostile-input harness runs too)

def test_save_smuggled_in_a_cross_site_text_plain_post_is_not_served(folder):
    """A browser sends a cross-site text/plain POST without a preflight: its body, a whole
    same-origin save, must not be parsed as a second request."""
    with Running(folder) as s:
        inner = hostile.save_request(s.port, "face_0000.jpg")
        raw = hostile.raw_request("POST", "/api/landmarks/face_0000.jpg", s.port, inner,
                                  headers=[("Content-Type", "text/plain"), ("Origin", "http://evil.example")])
        responses, closed = hostile.exchange(s.port, raw)
        assert [r[0] for r in responses] == [403] and closed
        assert responses[0][1]["connection"] == "close"
        assert s.server.refusals[-1][0] == 403 and "Origin" in s.server.refusals[-1][3]
        assert s.request("GET", "/api/state")[0] == 200
    assert not (folder / "face_0000.pts").exists() and not (folder / "face_0000.annotate.json").exists()


SMUGGLING_NAMES = [name for name, _, _ in hostile.SMUGGLING(0)]


@pytest.mark.parametrize("index", range(len(SMUGGLING_NAMES)), ids=SMUGGLING_NAMES)
def test_every_refusal_answers_once_and_closes_the_connection(tmp_path, index):
    folder = hostile.write_images(tmp_path / "images")
    with Running(folder) as s:
        before = hostile.snapshot(folder)
        name, raw, head = hostile.SMUGGLING(s.port)[index]
        responses, closed = hostile.exchange(s.port, raw, head=head)
        assert len(responses) == 1 and 400 <= responses[0][0] < 500, (name, responses)
        assert closed and responses[0][1]["connection"] == "close", name
        if not head:
            assert json.loads(responses[0][2])["error"]
        assert hostile.snapshot(folder) == before
        assert s.request("GET", "/api/state")[0] == 200


def test_pipelined_requests_are_served_until_a_refusal(folder):
    with Running(folder) as s:
        ok = hostile.raw_request("GET", "/api/state", s.port)
        last = hostile.raw_request("GET", "/api/image/face_0001.jpg", s.port, headers=[("Connection", "close")])
        responses, closed = hostile.exchange(s.port, ok + last)
        assert [r[0] for r in responses] == [200, 200] and closed
        assert responses[1][2] == (folder / "face_0001.jpg").read_bytes()
        head = hostile.raw_request("HEAD", "/api/image/face_0001.jpg", s.port, headers=[("Connection", "close")])
        responses, closed = hostile.exchange(s.port, head, head=True)
        assert [r[0] for r in responses] == [200] and closed and responses[0][2] == b""
        assert int(responses[0][1]["content-length"]) == (folder / "face_0001.jpg").stat().st_size
        # a GET with an empty body is fine and keeps the connection
        responses, closed = hostile.exchange(s.port, hostile.raw_request("GET", "/api/state", s.port, length="0")
                                             + last)
        assert [r[0] for r in responses] == [200, 200]
        # after a refusal nothing more of the connection is read
        refused = hostile.raw_request("GET", "/api/image/..%2fsecret.png", s.port)
        responses, closed = hostile.exchange(s.port, refused + hostile.save_request(s.port, "face_0000.jpg"))
        assert [r[0] for r in responses] == [403] and closed
    assert not (folder / "face_0000.pts").exists()


def test_errors_close_the_connection_too(folder):
    (folder / "broken.tif").write_bytes(b"II*\x00 not a tiff")
    with Running(folder) as s:
        save = hostile.save_request(s.port, "face_0000.jpg")
        responses, closed = hostile.exchange(s.port, hostile.raw_request("GET", "/api/image/broken.tif", s.port)
                                             + save)
        assert [r[0] for r in responses] == [422] and closed               # an AAMError of the library
        s.server.workspace.state = lambda: 1 / 0                            # an internal error
        responses, closed = hostile.exchange(s.port, hostile.raw_request("GET", "/api/state", s.port) + save)
        assert [r[0] for r in responses] == [500] and closed
        assert "ZeroDivisionError" in json.loads(responses[0][2])["error"]
    assert not (folder / "face_0000.pts").exists()

def test_a_stalled_request_is_dropped_and_does_not_block_others(folder):
    with Running(folder) as s:
        s.server.request_timeout = 1.0
        raw = hostile.save_request(s.port, "face_0000.jpg")
        t0 = time.monotonic()
        responses, closed = hostile.exchange(s.port, raw, pause=(len(raw) - 10, 3.0))
        assert [r[0] for r in responses] == [408] and closed and time.monotonic() - t0 < 8
        with socket.create_connection(("127.0.0.1", s.port), timeout=10) as idle:
            idle.sendall(b"GET /api/state HTTP/1.1\r\n")          # headers never finished
            assert s.request("GET", "/api/state")[0] == 200       # others are served meanwhile
            assert idle.recv(1 << 16) == b""                       # closed after the timeout
    assert not (folder / "face_0000.pts").exists()


@pytest.mark.parametrize("kind", list(hostile.HOSTILE_BODIES))
def test_hostile_bodies_are_400_and_change_nothing(folder, kind):
    gt = truth("face_0000.jpg")
    aam.write_pts(folder / "face_0000.pts", gt)
    before = hostile.snapshot(folder)
    with Running(folder) as s:
        for body in hostile.HOSTILE_BODIES[kind]:
            for name in ("face_0000.jpg", "face_0001.jpg"):
                status, data = s.request("POST", f"/api/landmarks/{name}", body)
                assert status == 400, (body[:60], data[:200])
                message = json.loads(data)["error"]
                assert message and "internal" not in message
            assert s.request("GET", "/api/state")[0] == 200
        assert all(r[0] == 400 for r in s.server.refusals)
        assert hostile.snapshot(folder) == before
        status, r = s.json("POST", "/api/landmarks/face_0001.jpg", {"points": full(truth("face_0001.jpg"))})
        assert status == 200 and r["pts_written"]                  # and it still saves


def test_hostile_body_messages_name_the_limit(folder):
    with Running(folder) as s:
        def error(body):
            status, r = s.json("POST", "/api/landmarks/face_0000.jpg", body)
            assert status == 400
            return r["error"]

        assert f"deeper than {MAX_JSON_DEPTH} levels" in error(b"[" * 100_000)
        assert f"more than {MAX_NUMBER_DIGITS} digits" in error(b"[" + b"1" * 5000 + b"]")
        assert "float64 range" in error(b'{"points": [[' + b"1" * 400 + b", 2]]}")
        assert "NaN" in error(b'{"points": [[NaN, 2]]}')
        assert "not UTF-8" in error(b'{"points": "\xff"}')
        assert "points[0]" in error({"points": [[True, 1]] + [None] * 67})
        assert "points[3]" in error({"points": [None] * 3 + [[1e7, 1]] + [None] * 64})
        assert "unknown field 'pts'" in error({"pts": []})
        assert "replace_malformed" in error({"points": [None] * 68, "replace_malformed": "yes"})


def test_parse_json_bounds_depth_and_numbers():
    deep = b"[" * (MAX_JSON_DEPTH - 4) + b'{"a": "[[[[", "b": ["\\"[", [{}]]}' + b"]" * (MAX_JSON_DEPTH - 4)
    assert server.parse_json(deep) is not None                   # 64 deep: brackets in strings do not count
    with pytest.raises(server.Refused, match=f"deeper than {MAX_JSON_DEPTH} levels"):
        server.parse_json(b"[" + deep + b"]")
    with pytest.raises(server.Refused, match="deep"):             # an escaped backslash ends no string
        server.parse_json(b'["\\\\", ' + b"[" * 64 + b"]" * 64 + b"]")
    assert server.parse_json(b"[" * 64 + b"]" * 64) is not None
    assert server.parse_json(b'{"n": 12, "x": -1.5e3, "s": "[\\u005b"}') == {"n": 12, "x": -1500.0, "s": "[["}
    for bad in (b"[" * 65 + b"]" * 65, b"[" * 100_000, b"[1e309]", b"[-" + b"9" * 400 + b"]", b"[NaN]",
                b"[Infinity]", b"[0." + b"0" * 1000 + b"1]", b'"\\', b"\xc3(", b"[1,]"):
        with pytest.raises(server.Refused) as info:
            server.parse_json(bad, "x.json")
        assert info.value.status == 400 and str(info.value).startswith("x.json")


# ---------------------------------------------------------------------------
# saving

def test_saving_partial_then_complete_and_occlusion_sidecar(folder):
    gt = truth("face_0000.jpg")
    with Running(folder) as s:
        partial = full(gt[:10]) + [None] * 58
        status, r = s.json("POST", "/api/landmarks/face_0000.jpg", {"points": partial})
        assert status == 200 and r["status"] == "partial" and not r["pts_written"]
        assert not (folder / "face_0000.pts").exists()          # no .pts before every point is placed
        rec = s.json("GET", "/api/landmarks/face_0000.jpg")[1]
        assert rec["points"][:10] == partial[:10] and rec["points"][10] is None
        occluded = [False] * 68
        occluded[5] = True
        status, r = s.json("POST", "/api/landmarks/face_0000.jpg", {"points": full(gt), "occluded": occluded})
        assert status == 200 and r["pts_written"] and r["status"] == "done" and r["counts"]["done"] == 1
        np.testing.assert_allclose(aam.read_pts(folder / "face_0000.pts"), gt, atol=1e-9)
        side = json.loads((folder / "face_0000.annotate.json").read_text())
        assert side["occluded"][5] is True and side["complete"] is True
        # an unplaced point afterwards keeps the last complete .pts, the draft holds the change
        undone = full(gt)
        undone[67] = None
        s.json("POST", "/api/landmarks/face_0000.jpg", {"points": undone, "occluded": occluded})
        np.testing.assert_allclose(aam.read_pts(folder / "face_0000.pts"), gt, atol=1e-9)
        assert s.json("GET", "/api/landmarks/face_0000.jpg")[1]["points"][67] is None
        # an edit of the .pts by another program wins over the stale draft
        aam.write_pts(folder / "face_0000.pts", gt + 1.0)
        rec = s.json("GET", "/api/landmarks/face_0000.jpg")[1]
        assert rec["source"] == "pts" and rec["occluded"][5] is True
        np.testing.assert_allclose(rec["points"], gt + 1.0)
    assert not [p for p in os.listdir(folder) if p.endswith(".tmp")]


def test_existing_file_loaded_and_malformed_not_replaced(folder):
    gt = truth("face_0001.jpg")
    aam.write_pts(folder / "face_0001.pts", gt)
    bad = "version: 1\nn_points: 68\n{\n1 2\n"
    (folder / "face_0002.pts").write_text(bad)
    with Running(folder) as s:
        st = s.json("GET", "/api/state")[1]
        assert [i["status"] for i in st["images"]] == ["todo", "done", "malformed"]
        rec = s.json("GET", "/api/landmarks/face_0001.jpg")[1]
        assert rec["source"] == "pts" and rec["error"] is None
        np.testing.assert_allclose(rec["points"], gt)
        # an empty state never overwrites the existing file
        s.json("POST", "/api/landmarks/face_0001.jpg", {"points": [None] * 68})
        np.testing.assert_allclose(aam.read_pts(folder / "face_0001.pts"), gt)
        rec = s.json("GET", "/api/landmarks/face_0002.jpg")[1]
        assert rec["status"] == "malformed" and "face_0002.pts" in rec["error"] and "truncated" in rec["error"]
        status, r = s.json("POST", "/api/landmarks/face_0002.jpg", {"points": full(truth("face_0002.jpg"))})
        assert status == 200 and not r["pts_written"] and r["error"]
        assert (folder / "face_0002.pts").read_text() == bad
        status, r = s.json("POST", "/api/landmarks/face_0002.jpg",
                           {"points": full(truth("face_0002.jpg")), "replace_malformed": True})
        assert r["pts_written"] and r["error"] is None
        np.testing.assert_allclose(aam.read_pts(folder / "face_0002.pts"), truth("face_0002.jpg"), atol=1e-9)
    (folder / "face_0000.jpg").unlink()
    ds = aam.load_dataset(folder, read_images=False)      # sidecars do not disturb the library's loader
    assert ds.names == ["face_0001", "face_0002"]


def test_stale_temporary_files_removed_on_start_fresh_and_others_kept(folder):
    now = time.time()
    stale = [".face_0000.pts.0123456789ab.tmp", ".face_0000.annotate.json.0123456789ab.tmp",
             ".face_0002.pts.fedcba987654.tmp"]
    kept = [".face_0001.pts.ba9876543210.tmp",           # fresh: a save of another server going on
            ".face_0001.annotate.json.aaaaaaaaaaaa.tmp",  # fresh
            ".other.pts.0123456789ab.tmp",                # no such image
            ".face_0000.pts.0123456789.tmp", ".face_0000.pts.XYZXYZXYZXYZ.tmp",   # not the pattern
            "face_0000.pts.0123456789ab.tmp", ".face_0000.jpg.0123456789ab.tmp",
            ".face_0000.pts.0123456789ab.tmp~", "notes.tmp"]
    for name in stale + kept:
        (folder / name).write_text("half a file")
        age = 0 if name in kept[:2] else 3600
        os.utime(folder / name, (now - age, now - age))
    (folder / ".face_0002.annotate.json.0123456789ab.tmp").mkdir()      # a folder is left alone
    (folder / ".face_0001.pts.0123456789ab.tmp").symlink_to(folder.parent / "secret.pts")   # a link too
    for name in (".face_0002.annotate.json.0123456789ab.tmp", ".face_0001.pts.0123456789ab.tmp"):
        os.utime(folder / name, (now - 3600, now - 3600), follow_symlinks=False)
    srv = server.make_server(folder)
    try:
        assert srv.workspace.removed_temporaries == sorted(stale)
        left = set(os.listdir(folder))
        assert not left & set(stale) and set(kept) <= left
        assert {".face_0002.annotate.json.0123456789ab.tmp", ".face_0001.pts.0123456789ab.tmp"} <= left
        assert (folder.parent / "secret.pts").read_text() == "SECRET-OUTSIDE\n"
        assert srv.workspace.remove_stale_temporaries() == []
        assert srv.workspace.remove_stale_temporaries(age=-1) == sorted(kept[:2])   # fresh ones, when asked
        srv.workspace.removed_temporaries = stale
        threading.Timer(0.5, srv.shutdown).start()
        out = io.StringIO()
        server.serve(srv, out=out)
        assert "removed 3 temporary file(s) of interrupted saves" in out.getvalue()
    finally:
        srv.server_close()


def test_hostile_sidecars_and_special_files_are_reported_not_served(folder):
    sidecar = {"format": "aam-annotate", "version": 1, "image": "face_0000.jpg", "n_points": 68, "complete": False,
               "pts_sha256": None, "occluded": [False] * 68, "points": [[1.0, 2.0]] * 68}
    good = json.dumps(sidecar).encode()
    texts = [b"[" * 100_000, good.replace(b"[1.0, 2.0]", b"[1e999, 2.0]", 1),
             good.replace(b"[1.0, 2.0]", b"[NaN, 2.0]", 1), good.replace(b"[1.0, 2.0]", b"[" + b"1" * 400 + b", 2]", 1),
             good.replace(b"[1.0, 2.0]", b"[true, 2.0]", 1), good.replace(b"[1.0, 2.0]", b'["1", 2.0]', 1),
             good.replace(b"[1.0, 2.0]", b"[1.0, 2.0, 3.0]", 1), good.replace(b"[false", b"[0", 1), b"\xff\xfe",
             json.dumps(dict(sidecar, pts_sha256=5)).encode()]
    with Running(folder) as s:
        for text in texts:
            (folder / "face_0000.annotate.json").write_bytes(text)
            status, rec = s.json("GET", "/api/landmarks/face_0000.jpg")
            assert status == 200 and rec["warning"] and rec["source"] == "none", text[:60]
            assert rec["points"] == [None] * 68
        (folder / "face_0000.annotate.json").write_bytes(good)
        assert s.json("GET", "/api/landmarks/face_0000.jpg")[1]["source"] == "sidecar"
        # named pipes under the names of landmark files neither block nor are read
        (folder / "face_0000.annotate.json").unlink()
        os.mkfifo(folder / "face_0000.annotate.json")
        os.mkfifo(folder / "face_0000.pts")
        status, rec = s.json("GET", "/api/landmarks/face_0000.jpg")
        assert status == 200 and "FIFO" in rec["error"] and "FIFO" in rec["warning"]
        assert s.json("GET", "/api/state")[1]["images"][0]["status"] == "malformed"
    os.mkfifo(folder / "zz.pts")
    with Running(folder) as s:                        # the start reads the folder's .pts files: not the pipes
        assert s.request("GET", "/api/state")[0] == 200


def test_templates_from_pts_from_folder_and_names(tmp_path, folder):
    five = np.array([[10, 10], [50, 12], [30, 40], [15, 60], [45, 60]], float)
    aam.write_pts(tmp_path / "five.pts", five)
    (tmp_path / "five.names").write_text("left eye\nright eye\nnose\nleft mouth\nright mouth\n")
    with Running(folder, tmp_path / "five.pts") as s:
        t = s.json("GET", "/api/state")[1]["template"]
        assert t["n_points"] == 5 and t["names"][2] == "nose" and t["contours"] == [[[0, 1, 2, 3, 4], False]]
        np.testing.assert_allclose(t["points"], five)
    aam.write_pts(folder / "face_0000.pts", five)       # the folder's own point count
    with Running(folder) as s:
        t = s.json("GET", "/api/state")[1]["template"]
        assert t["n_points"] == 5 and t["names"][0] == "point 0"
    with pytest.raises(aam.AAMError, match="expected a .pts"):
        server.make_server(folder, tmp_path / "five.txt")


# ---------------------------------------------------------------------------
# the CLI route

def test_cli_parser_and_server_module_found():
    import argparse

    parser = argparse.ArgumentParser(prog="aam")
    annotate_cli.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["annotate", "imgs", "--port", "0", "--template", "m.npz"])
    assert args.func is annotate_cli.run and args.port == 0 and args.template == "m.npz"
    assert os.path.isfile(os.path.join(server.STATIC_DIR, "index.html"))
    for name in ("index.html", "app.js", "style.css"):     # the installed page is the source tree's
        with open(os.path.join(server.STATIC_DIR, name), "rb") as f:
            assert f.read() == (ROOT / "tools" / "annotate" / "static" / name).read_bytes()


def test_cli_serves_and_prints_the_address(folder):
    proc = subprocess.Popen([sys.executable, "-m", "aam.annotate_cli", str(folder), "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=str(folder))
    try:
        lines = [proc.stdout.readline(), proc.stdout.readline()]
        url = next(w for w in lines[1].split() if w.startswith("http://127.0.0.1:"))
        assert "3 images" in lines[0]
        port = int(url.rstrip("/").rsplit(":", 1)[1])
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
        conn.request("GET", "/api/state")
        assert conn.getresponse().status == 200
        conn.close()
    finally:
        proc.terminate()
        proc.wait(10)
    bad = subprocess.run([sys.executable, "-m", "aam.annotate_cli", str(folder / "nope"), "--port", "0"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "no such folder" in bad.stderr


# ---------------------------------------------------------------------------
# the model

@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    data = aam.load_dataset(SYNTHETIC / "train")
    model = aam.AAM.train(data.images[:24], data.shapes[:24], contours=data.contours, detector=False,
                          scales=(0.5, 1.0), frame_pixels=3000)
    path = tmp_path_factory.mktemp("annotate-model") / "model.npz"
    model.save(path)
    return path


def test_propose_over_http(folder, model_path):
    gt = truth("face_0001.jpg")
    (x0, y0), (x1, y1) = gt.min(axis=0), gt.max(axis=0)
    with Running(folder, model_path) as s:
        st = s.json("GET", "/api/state")[1]
        assert st["model"] == {"kind": "AAM", "n_points": 68} and "AAM" in st["template"]["source"]
        status, r = s.json("POST", "/api/propose/face_0001.jpg", {"box": [x0, y0, x1 - x0, y1 - y0]})
        assert status == 200 and r["how"] == "drawn box"
        assert np.linalg.norm(np.array(r["points"]) - gt, axis=1).mean() < 4.0
        status, r = s.json("POST", "/api/propose/face_0001.jpg", {})     # detector box, or a clear refusal
        assert (status == 200 and len(r["points"]) == 68) or (status == 422 and "draw a box" in r["error"])
        assert s.json("POST", "/api/propose/face_0001.jpg", {"box": [1, 2, 0, 5]})[0] == 400
        for box in (b"[" + b"9" * 400 + b", 2, 30, 30]", b"[1, 2, 1e308, 30]", b"[true, 2, 30, 30]", b"[1, 2, 30]",
                    b"[NaN, 2, 30, 30]", b'"box"'):
            status, r = s.json("POST", "/api/propose/face_0001.jpg", b'{"box": ' + box + b"}")
            assert status == 400 and "internal" not in r["error"], box
        assert s.json("POST", "/api/propose/face_0001.jpg", {"box": None, "extra": 1})[0] == 400
    with Running(folder) as s:
        assert s.json("POST", "/api/propose/face_0001.jpg", {"box": [x0, y0, x1 - x0, y1 - y0]})[0] == 409


# ---------------------------------------------------------------------------
# the page, in headless Chromium

@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("browser tests need Playwright: pip install playwright (no browser download: "
                    "Debian's chromium is used)")
    exe = os.environ.get("AAM_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
    if not os.path.exists(exe):
        pytest.skip("browser tests need Debian's chromium: apt-get install chromium")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=CHROMIUM_ARGS)
        yield b
        b.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1200, "height": 720})
    pg = context.new_page()
    pg.errors = []
    pg.on("pageerror", lambda exc: pg.errors.append(str(exc)))
    yield pg
    context.close()


def open_page(page, url):
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=15000)
    wait_idle(page)


def wait_idle(page):
    page.wait_for_function("() => document.getElementById('canvas').dataset.loading === ''")
    page.evaluate("() => window.annotate.flush()")


def view(page):
    return page.evaluate("""() => { const r = document.getElementById('canvas').getBoundingClientRect();
        const v = window.annotate.state.view; return [r.left, r.top, v.scale, v.ox, v.oy]; }""")


def client_of(page, p):
    """Client coordinates of image point p (0-based), from the page's view."""
    left, top, scale, ox, oy = view(page)
    return left + ox + (p[0] + 0.5) * scale, top + oy + (p[1] + 0.5) * scale


def image_of(page, c):
    """The image point (0-based) under client coordinates c."""
    left, top, scale, ox, oy = view(page)
    return np.array([(c[0] - left - ox) / scale - 0.5, (c[1] - top - oy) / scale - 0.5])


def placed(page):
    return page.evaluate("() => window.annotate.state.points")


def pts_file(path):
    """The coordinates of a .pts file as written (1-based), parsed by hand."""
    lines = path.read_text().split("\n")
    assert lines[0] == "version: 1" and lines[1].startswith("n_points:") and lines[2] == "{"
    body = lines[3:lines.index("}")]
    return np.array([[float(v) for v in line.split()] for line in body])


def test_browser_place_drag_undo_navigate_save(page, folder):
    bad = "version: 1\nn_points: 68\n{\n1 2\n"
    (folder / "face_0002.pts").write_text(bad)
    gt = truth("face_0000.jpg")
    with Running(folder) as s:
        open_page(page, s.url)
        assert page.inner_text("#progress-text") == "0 / 3 annotated"
        assert page.inner_text("#next-index") == "0" and "jaw 1" in page.inner_text("#next-name")
        clicked = []
        for i, p in enumerate(gt):
            c = client_of(page, p)
            page.mouse.click(*c)
            clicked.append(image_of(page, c))
            if i == 0:
                assert page.inner_text("#next-index") == "1"      # the next point advances
        clicked = np.array(clicked)
        assert page.inner_text("#next-index") == "✓"
        np.testing.assert_allclose(np.array(placed(page)), clicked, atol=0.5)
        assert np.abs(clicked - gt).max() < 1.0

        # drag point 30 (nose tip), then undo the drag
        start = client_of(page, clicked[30])
        page.mouse.move(*start)
        page.mouse.down()
        page.mouse.move(start[0] + 10, start[1] + 6, steps=4)
        page.mouse.move(start[0] + 20, start[1] + 12, steps=4)
        page.mouse.up()
        moved = image_of(page, (start[0] + 20, start[1] + 12))
        np.testing.assert_allclose(placed(page)[30], moved, atol=0.5)
        wait_idle(page)
        np.testing.assert_allclose(pts_file(folder / "face_0000.pts")[30], moved + 1, atol=1.0)
        page.keyboard.press("Control+z")
        np.testing.assert_allclose(placed(page)[30], clicked[30], atol=1e-6)
        page.keyboard.press("Control+Shift+z")
        np.testing.assert_allclose(placed(page)[30], moved, atol=0.5)
        page.keyboard.press("Control+z")

        # drag point 8 (chin) for good, mark point 5 occluded
        start = client_of(page, clicked[8])
        page.mouse.move(*start)
        page.mouse.down()
        page.mouse.move(start[0] - 8, start[1] + 15, steps=5)
        page.mouse.up()
        clicked[8] = image_of(page, (start[0] - 8, start[1] + 15))
        page.mouse.click(*client_of(page, clicked[5]))        # select (no move)
        page.keyboard.press("o")
        wait_idle(page)

        # zoom and pan do not move the points
        page.mouse.move(600, 360)
        page.mouse.wheel(0, -300)
        page.mouse.move(600, 360)
        page.mouse.down(button="right")
        page.mouse.move(650, 380, steps=3)
        page.mouse.up(button="right")
        assert view(page)[2] > 2.5
        np.testing.assert_allclose(placed(page), clicked, atol=0.5)
        page.keyboard.press("f")

        # next image and back; the help overlay
        page.keyboard.press("ArrowRight")
        page.wait_for_function("() => document.getElementById('canvas').dataset.image === 'face_0001.jpg'")
        assert all(p is None for p in placed(page))
        page.keyboard.press("?")
        assert page.is_visible("#help") and "undo" in page.inner_text("#help")
        page.keyboard.press("Escape")
        assert not page.is_visible("#help")
        page.keyboard.press("ArrowLeft")
        page.wait_for_function("() => document.getElementById('canvas').dataset.image === 'face_0000.jpg'")
        np.testing.assert_allclose(placed(page), clicked, atol=1e-6)
        assert page.inner_text("#progress-text") == "1 / 3 annotated"

        # the .pts on disk: the clicked coordinates, 1-based, within a pixel
        written = pts_file(folder / "face_0000.pts")
        assert written.shape == (68, 2)
        np.testing.assert_allclose(written, clicked + 1, atol=1.0)
        np.testing.assert_allclose(aam.read_pts(folder / "face_0000.pts"), clicked, atol=1e-6)
        side = json.loads((folder / "face_0000.annotate.json").read_text())
        assert side["occluded"] == [i == 5 for i in range(68)]

        # copy from the previous image
        page.keyboard.press("n")
        page.wait_for_function("() => document.getElementById('canvas').dataset.image === 'face_0001.jpg'")
        page.keyboard.press("c")
        page.wait_for_function("() => document.getElementById('canvas').dataset.placed === '68'")
        wait_idle(page)
        np.testing.assert_allclose(aam.read_pts(folder / "face_0001.pts"), clicked, atol=1e-6)

        # a malformed file is reported in the page, and kept
        page.keyboard.press("n")
        page.wait_for_function("() => document.getElementById('canvas').dataset.image === 'face_0002.jpg'")
        assert page.is_visible("#banner") and "face_0002.pts" in page.inner_text("#banner")
        page.mouse.click(*client_of(page, gt[0]))
        wait_idle(page)
        assert (folder / "face_0002.pts").read_text() == bad
        assert "malformed" in page.get_attribute("#image-list li:nth-child(3)", "class")

        # from the page itself: a path-traversal request is refused
        status = page.evaluate("() => fetch('/api/image/..%2fsecret.png').then(r => r.status)")
        assert status == 403
        assert not page.errors


class _OtherSite(http.server.BaseHTTPRequestHandler):
    def do_GET(self):
        body = b"<!doctype html><title>another site</title><p>another site"
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args):
        pass


def test_browser_foreign_origin_refused(page, folder):
    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _OtherSite)
    threading.Thread(target=evil.serve_forever, daemon=True).start()
    with Running(folder) as s:
        page.goto(f"http://localhost:{evil.server_address[1]}/")    # a page of another origin
        target = f"{s.url}api/landmarks/face_0000.jpg"
        body = json.dumps({"points": full(truth("face_0000.jpg"))})
        page.evaluate("""async ([url, body]) => {
            for (const ct of ['text/plain', 'application/json']) {
              try { await fetch(url, {method: 'POST', mode: 'no-cors', headers: {'Content-Type': ct}, body}); }
              catch (e) {}
              try { await fetch(url, {method: 'POST', headers: {'Content-Type': ct}, body}); } catch (e) {}
            } }""", [target, body])
        deadline = time.time() + 5
        while not s.server.refusals and time.time() < deadline:
            time.sleep(0.05)
        assert any(r[0] == 403 and "Origin" in r[3] for r in s.server.refusals)
        assert not (folder / "face_0000.pts").exists() and not (folder / "face_0000.annotate.json").exists()
    evil.shutdown()
    evil.server_close()


def test_browser_propose_with_a_model(page, folder, model_path):
    gt = truth("face_0001.jpg")
    (x0, y0), (x1, y1) = gt.min(axis=0), gt.max(axis=0)
    with Running(folder, model_path) as s:
        open_page(page, s.url + "#face_0001.jpg")
        assert page.get_attribute("#canvas", "data-image") == "face_0001.jpg"
        page.keyboard.press("b")
        a, b = client_of(page, (x0, y0)), client_of(page, (x1, y1))
        page.mouse.move(*a)
        page.mouse.down()
        page.mouse.move(b[0], b[1], steps=5)
        page.mouse.up()
        box = page.evaluate("() => window.annotate.state.box")
        np.testing.assert_allclose(box, [x0, y0, x1 - x0, y1 - y0], atol=1.0)
        page.click("#btn-propose")
        page.wait_for_function("() => document.getElementById('canvas').dataset.placed === '68'", timeout=30000)
        wait_idle(page)
        proposed = np.array(placed(page))
        assert np.linalg.norm(proposed - gt, axis=1).mean() < 4.0
        np.testing.assert_allclose(aam.read_pts(folder / "face_0001.pts"), proposed, atol=1e-6)
        # correct one point by dragging it, as a user would
        c = client_of(page, proposed[33])
        page.mouse.move(*c)
        page.mouse.down()
        page.mouse.move(c[0] + 6, c[1] - 6, steps=3)
        page.mouse.up()
        wait_idle(page)
        np.testing.assert_allclose(aam.read_pts(folder / "face_0001.pts")[33], image_of(page, (c[0] + 6, c[1] - 6)),
                                   atol=0.5)
        assert not page.errors
