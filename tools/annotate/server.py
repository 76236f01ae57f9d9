"""Server of the landmark annotation tool: a folder of images, a page, ``.pts`` files.

Standard library only (``http.server``), bound to 127.0.0.1.  The page
(``static/``) asks for:

==========================  ==================================================
``GET /``                   the page; ``GET /static/NAME`` its scripts and style
``GET /api/state``          template, model, the image list with each status
``GET /api/image/NAME``     the bytes of one image of the folder
``GET /api/landmarks/NAME`` its landmarks: ``.pts`` and sidecar, or an error
``POST /api/landmarks/NAME`` save points (``null`` = not placed) and flags
``POST /api/propose/NAME``  fit the model in a box (or a detector box)
==========================  ==================================================

Files next to ``NAME.jpg``: ``NAME.pts`` (1-based, written by
`aam.write_pts`, atomically) once every point is placed, and the sidecar
``NAME.annotate.json`` (atomically too) holding the per-point occlusion flags
and any unfinished work, tied to the ``.pts`` it goes with by its SHA-256 so
that an edit of the ``.pts`` by another program wins over a stale draft.

Refused: a ``Host`` or ``Origin`` other than this server's loopback address,
cross-site fetches, paths with ``..``/``/``/NUL in a name, hidden files,
files that are not images, links leading out of the folder, bodies over
`MAX_BODY` bytes, POST bodies that are not JSON (`parse_json`: bounded
nesting and numbers, no ``NaN``) or not of the expected fields, a GET or
HEAD with a body, ``Transfer-Encoding``, repeated or malformed framing
headers.  Every refusal or error closes the connection (what the client
still sends is drained, never parsed as a request), so nothing can be
smuggled behind a refused request.

On start, temporary files of saves killed mid-write (``.NAME.pts.HEX.tmp``,
``.NAME.annotate.json.HEX.tmp`` for the folder's images) older than
`STALE_TEMP_SECONDS` are removed.
"""

import hashlib
import http.server
import json
import math
import os
import re
import shutil
import socket
import stat
import sys
import threading
import time
import urllib.parse
import webbrowser
from collections import Counter

import cv2
import numpy as np

from aam.boxes import detected_faces
from aam.errors import AAMError, FitError, LandmarkFileError
from aam.landmarks import IMAGE_EXTENSIONS, IBUG68_CONTOURS, default_contours, read_pts, write_pts
from aam.landmarks.text import write_text_atomic
from aam.files import read_file
from aam.jsonfile import parse_json as json_value
from aam.limits import MAX_TEXT_BYTES
from aam.loading import bundled_models, load_model
from aam.synthetic import face_shape
from aam.validation import read_image

__all__ = ["Template", "Workspace", "Refused", "make_server", "serve", "point_names", "parse_json", "MAX_BODY"]

STATIC_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "static")
MAX_BODY = 1 << 20                 # bytes of a POST body: 68 points are ~3 KB
SIDECAR_SUFFIX = ".annotate.json"
SIDECAR_FORMAT = "aam-annotate"
SIDECAR_VERSION = 1
MAX_COORD = 1e6                    # |x|, |y| accepted from the page
REQUEST_TIMEOUT = 30.0             # seconds a connection may stay silent (mid-request or idle) before it is closed
LINGER_SECONDS = 2.0               # after a refusal: how long what the client still sends is drained
STALE_TEMP_SECONDS = 60.0          # a save's temporary file this old was left by a killed server
SAVE_FIELDS = ("points", "occluded", "replace_malformed")
PROPOSE_FIELDS = ("box",)
BROWSER_IMAGES = {".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".png": "image/png", ".bmp": "image/bmp"}
STATIC_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
                ".css": "text/css; charset=utf-8", ".png": "image/png", ".svg": "image/svg+xml"}
CSP = ("default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; "
       "connect-src 'self'; frame-ancestors 'none'; base-uri 'none'; form-action 'none'")


class Refused(AAMError):
    """A request the server will not serve; `status` is its HTTP status."""

    def __init__(self, status, message):
        self.status = status
        super().__init__(message)


# ---------------------------------------------------------------------------
# JSON, bounded

def parse_json(data: bytes, what: str = "body") -> object:
    """The JSON value of UTF-8 `data`, or `Refused` (400) saying what is wrong with it.

    Parsed by :func:`aam.jsonfile.parse_json` (bounded nesting, `MAX_JSON_DEPTH`, and number
    length, `MAX_NUMBER_DIGITS`); the server also refuses bytes that are not UTF-8, ``NaN`` /
    ``Infinity`` (which Python's `json` accepts) and numbers beyond the float64 range, so every
    number of the result is an ``int`` or ``float`` with a finite float64 value.

    Parameters
    ----------
    data : bytes
        The text.
    what : str
        What it is, for the messages (``"body"``, a file name).

    Examples
    --------
    >>> parse_json(b'{"points": [[1, 2.5], null], "name": "]]\\\\\\\\"}')
    {'points': [[1, 2.5], None], 'name': ']]\\\\'}
    >>> try:
    ...     parse_json(b"[NaN]")
    ... except Refused as exc:
    ...     print(exc.status, exc)
    400 body: NaN is not a number (JSON has no NaN or Infinity)
    """
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise Refused(400, f"{what} is not UTF-8 text (byte {exc.start})") from None
    value = json_value(text, lambda message, line=None: Refused(400, f"{what}: {message}"))
    stack = [value]
    while stack:                                    # every number finite (nesting is bounded, no recursion)
        item = stack.pop()
        if isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)
        elif isinstance(item, float) and not math.isfinite(item):
            word = "NaN" if math.isnan(item) else "Infinity"
            raise Refused(400, f"{what}: {word} is not a number (JSON has no NaN or Infinity)")
        elif isinstance(item, int) and not isinstance(item, bool) and abs(item) > _LARGEST:
            raise Refused(400, f"{what}: the number {str(item)[:24]}... is beyond the float64 range")
    return value


_LARGEST = int(np.finfo(np.float64).max)


def _is_regular(entry):
    """Whether `os.DirEntry` `entry` is a regular file (links followed), never raising."""
    try:
        return entry.is_file()
    except OSError:
        return False


def _is_coordinate(value):
    """Whether `value` is a number (not a bool) of magnitude at most `MAX_COORD` (so finite)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) <= MAX_COORD


def _is_point(value):
    """Whether `value` is ``[x, y]`` of two coordinates."""
    return isinstance(value, list) and len(value) == 2 and all(_is_coordinate(v) for v in value)


def _is_list_of(value, n, check):
    """Whether `value` is a list of `n` items, each passing `check`."""
    return isinstance(value, list) and len(value) == n and all(check(v) for v in value)


# ---------------------------------------------------------------------------
# templates

_IBUG68_REGIONS = ["jaw", "right brow", "left brow", "nose bridge", "nostrils", "right eye", "left eye",
                   "outer lip", "inner lip"]


def point_names(n_points):
    """Names of the points: by region for the 68-point iBUG markup, else ``point K``.

    Regions are the subject's (``right eye`` is on the image's left), each
    numbered from 1: ``jaw 1`` .. ``jaw 17``, ``right brow 1`` .. .

    Examples
    --------
    >>> point_names(68)[36], point_names(3)
    ('right eye 1', ['point 0', 'point 1', 'point 2'])
    """
    if n_points != 68:
        return [f"point {i}" for i in range(n_points)]
    names = [""] * 68
    for region, (indices, _) in zip(_IBUG68_REGIONS, IBUG68_CONTOURS):
        for k, i in enumerate(indices):
            names[i] = f"{region} {k + 1}"
    return names


class Template:
    """What is annotated: point count, a layout of the points, contours and names.

    Parameters
    ----------
    points : (N, 2) array_like
        A layout in any frame (only its shape matters: the page scales it).
    contours : list of (indices, closed), optional
        Default `aam.landmarks.default_contours`.
    names : list of str, optional
        Default `point_names`.
    source : str
        Where it came from, shown on the page.
    """

    def __init__(self, points, contours=None, names=None, source="built-in"):
        self.points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        self.n_points = len(self.points)
        if self.n_points == 0:
            raise AAMError("template: no points")
        self.contours = [(tuple(int(i) for i in idx), bool(c))
                         for idx, c in (contours if contours is not None else default_contours(self.n_points))]
        self.names = list(names) if names is not None else point_names(self.n_points)
        if len(self.names) != self.n_points:
            raise AAMError(f"template: {len(self.names)} names for {self.n_points} points")
        self.source = source

    @classmethod
    def builtin(cls):
        """The 68-point iBUG markup, laid out as the synthetic mean face."""

        return cls(face_shape(), IBUG68_CONTOURS, source="built-in 68-point iBUG markup")

    @classmethod
    def from_pts(cls, path):
        """The points of a ``.pts`` file; names from ``FILE.names`` (one a line) if present."""
        points = read_pts(path)
        names = None
        names_path = os.path.splitext(os.fspath(path))[0] + ".names"
        if os.path.isfile(names_path):
            with open(names_path, encoding="utf-8") as f:
                lines = [s.strip() for s in f.read().splitlines() if s.strip()]
            if len(lines) == len(points):
                names = lines
        return cls(points, names=names, source=os.path.basename(os.fspath(path)))

    @classmethod
    def from_model(cls, model, source="model"):
        """The mean shape and contours of an `aam.AAM` / `aam.ASM`."""
        return cls(model.shape_model.mean, model.contours, source=source)

    @classmethod
    def for_folder(cls, folder, limit=500):
        """The count (and layout) of the folder's ``.pts`` files, else `builtin`."""
        found = []
        with os.scandir(folder) as it:
            files = sorted(e.name for e in it
                           if not e.name.startswith(".") and e.name.lower().endswith(".pts") and _is_regular(e))
        for name in files:                      # regular files only: a named pipe would block the start
            try:
                found.append((name, read_pts(os.path.join(folder, name))))
            except (LandmarkFileError, OSError):
                continue
            if len(found) >= limit:
                break
        if not found:
            return cls.builtin()
        n, _ = Counter(len(p) for _, p in found).most_common(1)[0]
        if n == 68:
            return cls.builtin()
        name, points = next((nm, p) for nm, p in found if len(p) == n)
        return cls(points, source=f"{n} points, laid out as {name}")

    def to_json(self):
        return {"n_points": self.n_points, "points": self.points.tolist(),
                "contours": [[list(idx), closed] for idx, closed in self.contours],
                "names": self.names, "source": self.source}


def load_template(spec):
    """A `Template` and an optional model from ``--template``: a ``.pts`` or a model ``.npz``."""
    if spec is None:
        return None, None
    spec = os.fspath(spec)
    ext = os.path.splitext(spec)[1].lower()
    if ext == ".pts":
        return Template.from_pts(spec), None
    if ext == ".npz" or spec in bundled_models():
        model = load_model(spec)
        return Template.from_model(model, source=f"{model.kind} {os.path.basename(spec)}"), model
    raise AAMError(f"--template {spec}: expected a .pts landmark file, a model .npz or a bundled model's name "
                   f"({', '.join(bundled_models()) or 'none'})")


# ---------------------------------------------------------------------------
# the folder

def _sha256(path):
    return hashlib.sha256(_read_limited(path)).hexdigest()


def _write_json_atomic(path, obj):
    """Write `obj` as JSON next to the image: temporary file, fsync, rename."""
    write_text_atomic(path, json.dumps(obj, indent=1) + "\n")


_TEMP_NAME = re.compile(r"\.(.+)\.[0-9a-f]{12}\.tmp", re.S)    # write_text_atomic's: ".NAME.<12 hex>.tmp"


def _read_limited(path):
    """The bytes of regular file `path` (:func:`aam.files.read_file`, at most `MAX_TEXT_BYTES`), or `Refused` (413).

    Opened without blocking, so a named pipe under a landmark file's name cannot hang the server.
    """
    return read_file(path, max_bytes=MAX_TEXT_BYTES, limit="MAX_TEXT_BYTES", kind="a landmark file",
                     error=lambda message, line=None: Refused(413, f"{os.path.basename(path)} {message}"))


def _stat_key(path):
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


class Workspace:
    """A folder of images being annotated with one `Template` (and maybe a model).

    Every file name the page sends goes through `image_path`; landmark
    files are the ``.pts`` and sidecar of the image's stem in the same folder.
    """

    def __init__(self, folder, template=None, model=None):
        folder = os.fspath(folder)
        if not os.path.isdir(folder):
            raise AAMError(f"{folder}: not a folder")
        self.folder = os.path.realpath(folder)
        self.template = template if template is not None else Template.for_folder(self.folder)
        self.model = model
        if model is not None and model.n_points != self.template.n_points:
            raise AAMError(f"model has {model.n_points} points, the template {self.template.n_points}")
        self._save_lock = threading.Lock()
        self._fit_lock = threading.Lock()
        self._status_cache = {}
        self.removed_temporaries = self.remove_stale_temporaries()

    # -- names -------------------------------------------------------------
    def _inside(self, path):
        real = os.path.realpath(path)
        return os.path.dirname(real) == self.folder

    def images(self):
        """Sorted names of the images directly in the folder (links out of it left out)."""
        out = []
        with os.scandir(self.folder) as it:
            for entry in it:
                name = entry.name
                if name.startswith(".") or os.path.splitext(name)[1].lower() not in IMAGE_EXTENSIONS:
                    continue
                try:
                    if not entry.is_file() or (entry.is_symlink() and not self._inside(entry.path)):
                        continue
                except OSError:
                    continue
                out.append(name)
        return sorted(out)

    def remove_stale_temporaries(self, age: float = STALE_TEMP_SECONDS) -> list[str]:
        """Remove the temporary files that saves killed mid-write left; the names removed.

        Only regular files named exactly as `aam.landmarks.text.write_text_atomic`
        names them for a ``.pts`` or sidecar of an image of the folder
        (``.NAME.pts.HEX.tmp``, ``.NAME.annotate.json.HEX.tmp``), last written
        more than `age` seconds ago: a save in progress (of this server or another
        one on the folder) is left alone.
        """
        targets = set()
        for name in self.images():
            stem = os.path.splitext(name)[0]
            targets |= {stem + ".pts", stem + SIDECAR_SUFFIX}
        removed, now = [], time.time()
        for name in os.listdir(self.folder):
            m = _TEMP_NAME.fullmatch(name)
            if m is None or m.group(1) not in targets:
                continue
            path = os.path.join(self.folder, name)
            try:
                st = os.lstat(path)
                if stat.S_ISREG(st.st_mode) and now - st.st_mtime > age:
                    os.unlink(path)
                    removed.append(name)
            except OSError:
                continue
        return sorted(removed)

    def image_path(self, name):
        """The path of image `name` of the folder, or `Refused`."""
        if not isinstance(name, str) or not name or name in (".", ".."):
            raise Refused(403, "not a file name of the folder")
        if any(c in name for c in ("/", "\\", "\x00")) or os.path.isabs(name):
            raise Refused(403, f"{name!r}: paths outside the folder are refused")
        if name.startswith("."):
            raise Refused(403, f"{name!r}: hidden files are not served")
        if os.path.splitext(name)[1].lower() not in IMAGE_EXTENSIONS:
            raise Refused(403, f"{name!r}: not an image ({' '.join(IMAGE_EXTENSIONS)})")
        path = os.path.join(self.folder, name)
        if not os.path.lexists(path):
            raise Refused(404, f"{name!r}: no such image in the folder")
        if not self._inside(path):
            raise Refused(403, f"{name!r}: links out of the folder are refused")
        if not os.path.isfile(path):
            raise Refused(404, f"{name!r}: not a file")
        return path

    def _paths(self, name):
        stem = os.path.splitext(self.image_path(name))[0]
        return stem + ".pts", stem + SIDECAR_SUFFIX

    # -- reading -----------------------------------------------------------
    def _read_pts(self, path):
        """``(points or None, error or None, sha256 or None)`` of a ``.pts`` file."""
        if not os.path.lexists(path):
            return None, None, None
        base = os.path.basename(path)
        if not self._inside(path):
            return None, f"{base} is a link out of the folder; it is left alone", "link"
        try:
            sha = _sha256(path)
        except OSError as exc:
            return None, f"{base} cannot be read ({exc.strerror or exc})", None
        except Refused as exc:
            return None, f"{exc}; it is left alone", None
        try:
            points = read_pts(path)
        except LandmarkFileError as exc:
            where = f", line {exc.line}" if exc.line is not None else ""
            return None, f"{base}{where}: {exc.reason}", sha
        if len(points) != self.template.n_points:
            return None, f"{base} has {len(points)} points, the template {self.template.n_points}", sha
        return points, None, sha

    def _read_sidecar(self, path):
        """``(dict or None, warning or None)`` of a sidecar, checked."""
        if not os.path.lexists(path):
            return None, None
        base = os.path.basename(path)
        if not self._inside(path):
            return None, f"{base} is a link out of the folder; it is ignored"
        try:
            data = parse_json(_read_limited(path), base)
        except OSError as exc:
            return None, f"{base} cannot be read ({exc.strerror or exc}); it will be rewritten on the next change"
        except Refused as exc:
            return None, f"{exc}; it will be rewritten on the next change"
        n = self.template.n_points
        if not (isinstance(data, dict) and data.get("format") == SIDECAR_FORMAT and data.get("n_points") == n
                and _is_list_of(data.get("points"), n, lambda p: p is None or _is_point(p))
                and _is_list_of(data.get("occluded"), n, lambda v: isinstance(v, bool))
                and isinstance(data.get("pts_sha256"), (str, type(None)))):
            return None, f"{base} is not a {n}-point annotation sidecar; it is ignored"
        points = [None if p is None else [float(p[0]), float(p[1])] for p in data["points"]]
        return {"points": points, "occluded": data["occluded"], "pts_sha256": data["pts_sha256"]}, None

    def load(self, name):
        """The landmarks of image `name` as the page wants them (0-based, ``None`` = not placed)."""
        pts_path, side_path = self._paths(name)
        n = self.template.n_points
        points, error, sha = self._read_pts(pts_path)
        side, warning = self._read_sidecar(side_path)
        out = {"name": name, "n_points": n, "points": [None] * n, "occluded": [False] * n,
               "source": "none", "error": error, "warning": warning,
               "pts_exists": os.path.lexists(pts_path)}
        if side is not None and side["pts_sha256"] == sha:
            out.update(points=side["points"], occluded=side["occluded"], source="sidecar")
        elif points is not None:
            out.update(points=points.tolist(), source="pts")
            if side is not None:
                out["occluded"] = side["occluded"]
        out["status"] = self._status_of(out)
        return out

    @staticmethod
    def _status_of(record):
        if record["error"]:
            return "malformed"
        placed = sum(p is not None for p in record["points"])
        if placed == record["n_points"] and record["pts_exists"]:
            return "done"
        return "partial" if placed else "todo"

    def status(self, name):
        """``done``, ``partial``, ``todo`` or ``malformed``; cached on the files' stat."""
        pts_path, side_path = self._paths(name)
        key = (_stat_key(pts_path), _stat_key(side_path))
        hit = self._status_cache.get(name)
        if hit is not None and hit[0] == key:
            return hit[1]
        status = self.load(name)["status"]
        self._status_cache[name] = (key, status)
        return status

    # -- writing -----------------------------------------------------------
    def _check_points(self, points, occluded):
        n = self.template.n_points
        if not isinstance(points, list) or len(points) != n:
            raise Refused(400, f"points: expected a list of {n} entries ([x, y] or null)")
        for i, p in enumerate(points):
            if p is not None and not _is_point(p):
                raise Refused(400, f"points[{i}]: expected [x, y] (numbers, |x|, |y| <= {MAX_COORD:g}) or null")
        if occluded is None:
            occluded = [False] * n
        if not _is_list_of(occluded, n, lambda v: isinstance(v, bool)):
            raise Refused(400, f"occluded: expected a list of {n} booleans")
        return [None if p is None else [float(p[0]), float(p[1])] for p in points], occluded

    def save(self, name, points, occluded=None, replace_malformed=False):
        """Save the page's state of image `name`.

        The sidecar always gets the state; the ``.pts`` is written when every
        point is placed, unless the existing ``.pts`` is malformed and
        `replace_malformed` is false (then it is kept, and reported).
        """
        pts_path, side_path = self._paths(name)
        points, occluded = self._check_points(points, occluded)
        if not isinstance(replace_malformed, bool):
            raise Refused(400, "replace_malformed: expected true or false")
        complete = all(p is not None for p in points)
        with self._save_lock:
            _, error, sha = self._read_pts(pts_path)
            written = False
            if complete and (error is None or (replace_malformed and sha != "link")):
                write_pts(pts_path, points)
                sha, error, written = _sha256(pts_path), None, True
            if sha == "link":
                raise Refused(403, f"{os.path.basename(pts_path)} is a link out of the folder")
            _write_json_atomic(side_path, {
                "format": SIDECAR_FORMAT, "version": SIDECAR_VERSION, "image": name,
                "n_points": self.template.n_points, "complete": complete, "pts_sha256": sha,
                "occluded": occluded, "points": points})
        record = self.load(name)
        return {"saved": True, "pts_written": written, "status": record["status"], "error": record["error"],
                "counts": self.counts()}

    def counts(self):
        statuses = [self.status(n) for n in self.images()]
        return {"done": statuses.count("done"), "total": len(statuses)}

    # -- the model -----------------------------------------------------------
    def propose(self, name, box=None):
        """Fit the model to image `name` from `box` (x, y, w, h), else from a detected face."""

        if self.model is None:
            raise Refused(409, "no model: start with --template MODEL.npz to use propose")
        path = self.image_path(name)
        if box is not None and not (_is_list_of(box, 4, _is_coordinate) and box[2] >= 2 and box[3] >= 2):
            raise Refused(400, f"box: expected [x, y, w, h] with w, h >= 2 (numbers, at most {MAX_COORD:g})")
        with self._fit_lock:
            image = read_image(path)
            if box is None:
                try:                      # the detector the model's box relation was learnt for
                    faces, kind = detected_faces(self.model, image)
                except FitError:
                    raise Refused(422, "no face found by the detector: draw a box around the face (B) first") from None
                box = [float(v) for v in faces[0]]
                start, how = self.model.shape_from_box(box, kind=kind), "detector box"
            else:
                start, how = self.model.shape_from_box([float(v) for v in box]), "drawn box"
            result = self.model.fit(image, initial_shape=start, keep_history=False)
        points = np.asarray(result.points, dtype=np.float64)
        if not np.all(np.isfinite(points)):
            raise Refused(422, "the fit diverged; draw a tighter box and try again")
        return {"points": points.tolist(), "box": list(box), "how": how}

    def state(self):
        names = self.images()
        images = [{"name": n, "status": self.status(n)} for n in names]
        model = None
        if self.model is not None:
            model = {"kind": self.model.kind, "n_points": self.model.n_points}
        return {"folder": self.folder, "template": self.template.to_json(), "model": model,
                "images": images, "max_body": MAX_BODY,
                "counts": {"done": sum(i["status"] == "done" for i in images), "total": len(images)}}


# ---------------------------------------------------------------------------
# HTTP

class Handler(http.server.BaseHTTPRequestHandler):
    """One connection: requests are answered one after the other; any refusal or error ends it."""

    server_version = "aam-annotate"
    sys_version = ""
    protocol_version = "HTTP/1.1"

    def setup(self):
        self.timeout = self.server.request_timeout       # socket timeout of every read and write
        super().setup()

    # -- responses ---------------------------------------------------------
    def _send_head(self, status, length, ctype, extra=None):
        if status >= 400:
            self.close_connection = True                  # no keep-alive after an error
        self._responded = True
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(length))
        self.send_header("X-Content-Type-Options", "nosniff")
        self.send_header("Referrer-Policy", "no-referrer")
        self.send_header("X-Frame-Options", "DENY")
        self.send_header("Cross-Origin-Resource-Policy", "same-origin")
        self.send_header("Cache-Control", "no-store")
        for k, v in (extra or {}).items():
            self.send_header(k, v)
        if self.close_connection:
            self.send_header("Connection", "close")
        self.end_headers()
        return self.command != "HEAD"

    def _send(self, status, body, ctype, extra=None):
        if self._send_head(status, len(body), ctype, extra):
            self.wfile.write(body)

    def _json(self, status, obj):
        self._send(status, json.dumps(obj, allow_nan=False).encode("utf-8"), "application/json; charset=utf-8")

    def _error(self, status, message):
        self._json(status, {"error": message})

    def log_message(self, fmt, *args):
        if self.server.verbose:
            sys.stderr.write("aam annotate: %s - %s\n" % (self.address_string(), fmt % args))

    # -- checks ------------------------------------------------------------
    def _framing(self):
        """The declared body length (None: no Content-Length), or `Refused` for any other framing."""
        headers = self.headers
        if headers.defects:          # a line that is not a header ends the headers: those after it are lost
            raise Refused(400, "malformed request headers")
        for name in ("Host", "Origin", "Sec-Fetch-Site", "Content-Type", "Content-Length", "Transfer-Encoding"):
            if len(headers.get_all(name, ())) > 1:
                raise Refused(400, f"{name} given more than once")
        length = headers.get("Content-Length")
        if headers.get("Transfer-Encoding") is not None:
            if length is not None:
                raise Refused(400, "both Transfer-Encoding and Content-Length given")
            raise Refused(411 if self.command == "POST" else 400, "chunked bodies are refused: send Content-Length")
        if length is None:
            return None
        value = length.strip(" \t")
        if re.fullmatch(r"[0-9]+", value) is None:
            raise Refused(400, f"bad Content-Length {length[:40]!r}")
        if value.strip("0") and self.command != "POST":
            raise Refused(400, f"{self.command} requests carry no body")
        if len(value) > 20:
            raise Refused(413, f"body of a {len(value)}-digit length refused (at most {MAX_BODY} bytes)")
        return int(value)

    def _check_origin(self):
        port = self.server.server_address[1]
        hosts = {f"127.0.0.1:{port}", f"localhost:{port}"}
        if port == 80:
            hosts |= {"127.0.0.1", "localhost"}
        host = (self.headers.get("Host") or "").strip().lower()
        if host not in hosts:
            raise Refused(403, f"Host {host!r} refused: this server answers to http://127.0.0.1:{port}/ only")
        origin = self.headers.get("Origin")
        if origin is not None and origin.strip().lower() not in {f"http://{h}" for h in hosts}:
            raise Refused(403, f"Origin {origin!r} refused: requests from other sites are not served")
        site = self.headers.get("Sec-Fetch-Site")
        if site is not None and site.strip().lower() not in ("same-origin", "none"):
            raise Refused(403, f"cross-site request ({site}) refused")

    def _segments(self):
        raw = self.path
        if not raw.startswith("/"):
            raise Refused(400, "absolute-form request targets are refused")
        path = raw.split("?", 1)[0].split("#", 1)[0]
        try:
            parts = [urllib.parse.unquote(s, errors="strict") for s in path.split("/")[1:]]
        except UnicodeDecodeError:
            raise Refused(400, "the path is not valid UTF-8") from None
        for s in parts:
            if s in (".", "..") or any(c in s for c in ("/", "\\", "\x00")):
                raise Refused(403, "paths outside the folder are refused")
        return parts

    def _body(self, length):
        """The JSON object of a POST body of `length` bytes (checked by `_framing`)."""
        if length is None:
            raise Refused(411, "Content-Length required")
        if length > MAX_BODY:
            raise Refused(413, f"body of {length} bytes refused (at most {MAX_BODY})")
        ctype = (self.headers.get("Content-Type") or "").split(";")[0].strip().lower()
        if ctype != "application/json":
            raise Refused(415, "POST bodies must be application/json")
        data = self.rfile.read(length)
        if len(data) < length:
            raise Refused(400, f"the body ended after {len(data)} of its {length} bytes")
        body = parse_json(data) if data else {}
        if not isinstance(body, dict):
            raise Refused(400, "body must be a JSON object")
        return body

    @staticmethod
    def _fields(body, allowed):
        unknown = sorted(set(body) - set(allowed))
        if unknown:
            raise Refused(400, f"unknown field {unknown[0]!r} (expected {', '.join(allowed)})")
        return body

    # -- routing -----------------------------------------------------------
    def _handle(self, method):
        self._responded = False
        try:
            length = self._framing()
            self._check_origin()
            parts = self._segments()
            ws = self.server.workspace
            if method == "GET":
                self._get(ws, parts)
            else:
                self._post(ws, parts, self._body(length))
        except Refused as exc:
            self.server.refusals.append((exc.status, self.command, self.path, str(exc)))
            del self.server.refusals[:-100]
            if self.server.verbose:
                self.log_message("refused %d: %s", exc.status, exc)
            self._fail(exc.status, str(exc))
        except AAMError as exc:
            self._fail(422, str(exc))
        except (BrokenPipeError, ConnectionResetError):
            self.close_connection = True
        except TimeoutError:
            self._fail(408, f"the request did not arrive within {self.server.request_timeout:g} s")
        except Exception as exc:  # keep serving; tell the page
            self.log_error("internal error: %r", exc)
            self._fail(500, f"internal error: {type(exc).__name__}: {exc}")

    def _fail(self, status, message):
        """Answer an error, unless a response was begun; either way the connection ends."""
        self.close_connection = True
        if self._responded:
            return
        try:
            self._error(status, message)
        except OSError:
            pass

    def _get(self, ws, parts):
        if parts == [""] or parts == ["index.html"]:
            return self._static("index.html")
        if len(parts) == 2 and parts[0] == "static":
            return self._static(parts[1])
        if parts == ["api", "state"]:
            return self._json(200, ws.state())
        if len(parts) == 3 and parts[:2] == ["api", "image"]:
            return self._image(ws, parts[2])
        if len(parts) == 3 and parts[:2] == ["api", "landmarks"]:
            return self._json(200, ws.load(parts[2]))
        raise Refused(404, "not found")

    def _post(self, ws, parts, body):
        if len(parts) == 3 and parts[:2] == ["api", "landmarks"]:
            body = self._fields(body, SAVE_FIELDS)
            return self._json(200, ws.save(parts[2], body.get("points"), body.get("occluded"),
                                           body.get("replace_malformed", False)))
        if len(parts) == 3 and parts[:2] == ["api", "propose"]:
            return self._json(200, ws.propose(parts[2], self._fields(body, PROPOSE_FIELDS).get("box")))
        raise Refused(404, "not found")

    def _static(self, name):
        ext = os.path.splitext(name)[1].lower()
        if name.startswith(".") or ext not in STATIC_TYPES or name not in self.server.static_files:
            raise Refused(404, "not found")
        with open(os.path.join(STATIC_DIR, name), "rb") as f:
            body = f.read()
        extra = {"Content-Security-Policy": CSP} if ext == ".html" else None
        self._send(200, body, STATIC_TYPES[ext], extra)

    def _image(self, ws, name):
        path = ws.image_path(name)
        ext = os.path.splitext(name)[1].lower()
        if ext in BROWSER_IMAGES:
            with open(path, "rb") as f:                           # streamed: an image is never held whole
                if self._send_head(200, os.fstat(f.fileno()).st_size, BROWSER_IMAGES[ext]):
                    shutil.copyfileobj(f, self.wfile)
            return None
        ok, buf = cv2.imencode(".png", read_image(path))          # TIFF: browsers do not show it, send PNG
        if not ok:
            raise Refused(422, f"{name}: cannot be converted for the browser")
        return self._send(200, buf.tobytes(), "image/png")

    def do_GET(self):
        self._handle("GET")

    def do_HEAD(self):
        self._handle("GET")

    def do_POST(self):
        self._handle("POST")

    def _refuse_method(self):
        self._responded = False
        self._fail(405, f"method {self.command} not allowed")

    do_PUT = do_DELETE = do_PATCH = do_OPTIONS = do_TRACE = do_CONNECT = _refuse_method


class AnnotateServer(http.server.ThreadingHTTPServer):
    """The HTTP server of a `Workspace` on 127.0.0.1, a thread a connection.

    `request_timeout` (seconds, default `REQUEST_TIMEOUT`) bounds how long a
    connection may stay silent, mid-request or idle.
    """

    daemon_threads = True
    allow_reuse_address = True

    def __init__(self, workspace, port=0, verbose=False):
        self.workspace = workspace
        self.verbose = verbose
        self.request_timeout = REQUEST_TIMEOUT
        self.refusals = []        # the last (status, method, path, reason) refused, for tests and logs
        self.static_files = frozenset(n for n in os.listdir(STATIC_DIR) if not n.startswith("."))
        super().__init__(("127.0.0.1", port), Handler)

    def shutdown_request(self, request):
        """End a connection without a reset: stop sending, drain what the client still sends, close.

        Closing a socket with unread bytes (the body of a refused request)
        resets the connection, and the client may lose the response; what is
        drained is at most ``2 * MAX_BODY`` bytes in `LINGER_SECONDS`, never parsed.
        """
        try:
            request.shutdown(socket.SHUT_WR)
            deadline, drained = time.monotonic() + LINGER_SECONDS, 0
            while drained <= 2 * MAX_BODY:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                request.settimeout(left)
                chunk = request.recv(1 << 16)
                if not chunk:
                    break
                drained += len(chunk)
        except OSError:
            pass
        self.close_request(request)

    @property
    def url(self):
        return f"http://127.0.0.1:{self.server_address[1]}/"


def make_server(images_dir, template=None, port=0, verbose=False):
    """An `AnnotateServer` on 127.0.0.1:`port` (0: any free port) for `images_dir`.

    `template` is ``None`` (the folder's ``.pts`` count, else 68 points), a
    ``.pts`` file or a model ``.npz`` (which also enables "propose").
    """
    tmpl, model = load_template(template)
    ws = Workspace(images_dir, tmpl, model)
    try:
        return AnnotateServer(ws, port=port, verbose=verbose)
    except OSError as exc:
        raise AAMError(f"cannot listen on 127.0.0.1:{port} ({exc.strerror or exc}); "
                       f"choose another with --port (0 picks a free one)") from None


def serve(server, open_browser=False, out=sys.stdout):
    """Print the address and serve until Ctrl+C."""
    ws = server.workspace
    counts = ws.counts()
    print(f"aam annotate: {ws.folder}: {counts['total']} images ({counts['done']} annotated), "
          f"{ws.template.n_points}-point template ({ws.template.source})"
          + (f", model {ws.model.kind} for propose" if ws.model is not None else ""), file=out)
    if ws.removed_temporaries:
        print(f"aam annotate: removed {len(ws.removed_temporaries)} temporary file(s) of interrupted saves "
              f"({', '.join(ws.removed_temporaries[:3])}{', ...' if len(ws.removed_temporaries) > 3 else ''})",
              file=out)
    print(f"aam annotate: open {server.url} in a browser (Ctrl+C stops)", file=out, flush=True)
    if open_browser:

        try:
            webbrowser.open(server.url)
        except Exception:  # no browser here: the address is printed
            pass
    try:
        server.serve_forever(poll_interval=0.2)
    except KeyboardInterrupt:
        pass
    finally:
        server.server_close()
    return 0


def run(args, out=sys.stdout):
    """Serve parsed ``aam annotate`` arguments (see ``aam/annotate_cli.py``)."""
    server = make_server(args.images_dir, args.template, args.port, args.verbose)
    return serve(server, open_browser=args.open, out=out)
