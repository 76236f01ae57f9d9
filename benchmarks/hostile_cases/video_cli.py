"""Hostile video files, output paths and command lines: damaged and lying videos, bad ``--out``, bad options.

Video cases check more than "no traceback": a damaged or truncated file must
give rows at the real frame positions (each decoded frame compared with the
frame written there), dropped frames marked missing, and a stream that ends
early reported. Output-path cases check that the command refused before its
work started (nothing on stdout). A read-only folder is tested as the user
``nobody`` when the harness runs as root (root writes anywhere).
"""

import contextlib
import csv
import io
import json
import os
import shutil
import socket
import sys
import traceback
import zlib
from pathlib import Path

import cv2
import numpy as np

import aam
from aam.cli import main
from aam.evaluation import bounding_box
from aam.synthetic import make_dataset, make_video, write_video
from aam.synthetic.video import damage_video
from aam.tracking import track_video
from aam.video import VideoWriter, open_video

from . import Case

ROOT = Path(__file__).resolve().parents[2]
TRAIN, TEST = ROOT / "data" / "synthetic" / "train", ROOT / "data" / "synthetic" / "test"
SIZE = (160, 120)
N_FRAMES = 60
NOBODY = 65534


def _cli(*argv):
    """`aam.cli.main` on `argv`; argparse's own errors (SystemExit 2 with usage) give their status."""
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:
        return exc.code


def _before_work(*argv):
    """The CLI's status, checking it refused before doing its work (nothing printed on stdout)."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = _cli(*argv)
    if out.getvalue().strip():
        raise AssertionError(f"refused only after the work started: {out.getvalue().strip()[:150]!r}")
    return status


def _as_nobody(fn):
    """Run `fn` as the user nobody in a forked child when we are root; its return value, its stderr passed on."""
    if os.geteuid() != 0:
        return fn()
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:                                  # the child: drop root, run, report, leave at once
        try:
            os.close(read)
            os.setgid(NOBODY)
            os.setuid(NOBODY)
            err = io.StringIO()
            with contextlib.redirect_stderr(err):
                value = fn()
            report = [value, err.getvalue()]
        except BaseException:                     # noqa: BLE001 -- reported to the parent
            report = [None, traceback.format_exc()]
        with os.fdopen(write, "w") as f:
            json.dump(report, f)
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as f:
        text = f.read()
    os.waitpid(pid, 0)
    value, err = json.loads(text)
    sys.stderr.write(err)
    if value is None:
        raise AssertionError(f"the child failed: {err[-300:]}")
    return value


def _nearest(frame, originals):
    """Index of the original frame `frame` (a decoded one) is closest to, by their top quarters (the part
    a frame cut short still has)."""
    rows = frame.shape[0] // 4
    f = frame[:rows].astype(np.int16)
    return int(np.argmin([np.abs(f - o[:rows]).mean() for o in originals]))


def _positions(path, originals, *, missing=(), frames=None, ended_early=None, until=None):
    """Read `path`; check each decoded frame (before `until`) is the original at its position, the missing
    ones, the count and the early end."""
    with open_video(path) as reader:
        got = list(reader)
    wrong = [(i, _nearest(f, originals)) for i, f in enumerate(got[:until])
             if f is not None and _nearest(f, originals) != i]
    if wrong:
        raise AssertionError(f"rows do not follow the frames (position, frame there): {wrong[:4]}")
    gone = [i for i, f in enumerate(got) if f is None]
    if list(missing) != gone:
        raise AssertionError(f"missing frames {gone}, expected {list(missing)}")
    if frames is not None and len(got) != frames:
        raise AssertionError(f"{len(got)} frames, expected {frames}")
    if ended_early is not None and reader.ended_early != ended_early:
        raise AssertionError(f"ended_early is {reader.ended_early}, expected {ended_early}")
    return len(got)


def _track_rows(model, path, out, box, *, missing=(), ended_early=False):
    """track_video over `path`: rows 0.. in order, `missing` rows marked so, the early end reported."""
    summary = track_video(model, path, out_csv=out, box=box, progress=False)
    rows = list(csv.reader(open(out)))[1:]
    if [int(r[0]) for r in rows] != list(range(len(rows))):
        raise AssertionError("frame numbers are not 0, 1, 2, ...")
    gone = [int(r[0]) for r in rows if r[1] == "missing"]
    if gone != list(missing):
        raise AssertionError(f"missing rows {gone}, expected {list(missing)}")
    if summary["ended_early"] != ended_early or summary["missing"] != len(missing):
        raise AssertionError(f"summary says ended_early={summary['ended_early']}, missing={summary['missing']}")
    return summary


def _track_cli(model_path, video, out, *, status, missing=(), warn=None):
    """``aam track`` over `video`: the exit status, rows, and the warning on stderr."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        got = _cli("track", model_path, video, "--out", out, "--box", "40,30,80,80", "--quiet")
    sys.stderr.write(err.getvalue())
    if got != status:
        raise AssertionError(f"status {got}, expected {status}: {err.getvalue()[-200:]!r}")
    rows = list(csv.reader(open(out)))[1:]
    gone = [int(r[0]) for r in rows if r[1] == "missing"]
    if gone != list(missing):
        raise AssertionError(f"missing rows {gone}, expected {list(missing)}")
    if warn is not None and warn not in err.getvalue():
        raise AssertionError(f"no {warn!r} on stderr: {err.getvalue()!r}")
    return got


def _huge_png(path, width, height):
    """A PNG whose header declares `width` x `height` but holds one row of data."""
    small = cv2.imencode(".png", np.zeros((1, 1, 3), np.uint8))[1].tobytes()
    ihdr = small.find(b"IHDR")
    data = bytearray(small)
    data[ihdr + 4:ihdr + 12] = width.to_bytes(4, "big") + height.to_bytes(4, "big")
    data[ihdr + 17:ihdr + 21] = zlib.crc32(bytes(data[ihdr:ihdr + 17])).to_bytes(4, "big")
    path.write_bytes(bytes(data))


def _port_in_use(images):
    """``aam annotate`` on a port another socket holds."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        return _cli("annotate", images, "--port", s.getsockname()[1])


def _raises(fn, *args, **kwargs):
    return lambda: fn(*args, **kwargs)


def cases(folder):
    folder = Path(folder)
    os.chmod(folder, 0o755)                                  # readable by nobody (the read-only cases)

    # --- a small model, a clip with known frames, damaged copies ----------------------------------
    images, shapes = make_dataset(15, seed=1, image_size=SIZE)
    model = aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})
    model_path = folder / "m.npz"
    model.save(model_path)
    os.chmod(model_path, 0o644)
    video = make_video(N_FRAMES, seed=0, image_size=SIZE, jump_at=(), no_face=())
    originals = [np.asarray(f, np.int16) for f in video.frames]
    box = bounding_box(video.points[0])
    clip, _ = write_video(folder / "clip.avi", video)
    damaged = damage_video(clip, folder / "corrupt.avi", corrupt=[20, 21])
    dropped = damage_video(clip, folder / "dropped.avi", drop=[20, 21])
    half = damage_video(clip, folder / "half.avi", truncate=0.5)
    lying_high = damage_video(clip, folder / "claims200.avi", declare_frames=200)
    lying_low = damage_video(clip, folder / "claims10.avi", declare_frames=10)
    first_bad = damage_video(clip, folder / "first_bad.avi", corrupt=[0, 1])
    last_bad = damage_video(clip, folder / "last_bad.avi", corrupt=[N_FRAMES - 1])
    all_bad = damage_video(clip, folder / "all_bad.avi", corrupt=range(N_FRAMES))
    huge = damage_video(clip, folder / "huge.avi")
    data = bytearray(Path(huge).read_bytes())
    for fourcc in (b"avih", b"strf"):                       # declared width and height 60000 x 60000
        at = data.find(fourcc) + 8 + (32 if fourcc == b"avih" else 4)
        data[at:at + 8] = (60000).to_bytes(4, "little") * 2
    Path(huge).write_bytes(bytes(data))
    huge_frames = damage_video(clip, folder / "huge_frames.avi")
    data = bytearray(Path(huge_frames).read_bytes())
    at = data.find(b"\xff\xc0")
    while at >= 0:                                          # every frame's SOF0: 60000 x 60000
        data[at + 5:at + 9] = (60000).to_bytes(2, "big") * 2
        at = data.find(b"\xff\xc0", at + 2)
    Path(huge_frames).write_bytes(bytes(data))
    mkv, _ = write_video(folder / "clip.mkv", video)
    data = bytearray(Path(mkv).read_bytes())
    soi = [i for i in range(len(data) - 2) if data[i:i + 3] == b"\xff\xd8\xff"]
    data[soi[30]:soi[32] - 20] = bytes(soi[32] - 20 - soi[30])     # blocks 30-31 (and their headers) gone
    Path(folder / "lost_blocks.mkv").write_bytes(bytes(data))
    Path(folder / "clip_half.mkv").write_bytes(Path(mkv).read_bytes()[:Path(mkv).stat().st_size // 2])

    text = folder / "notes.avi"
    text.write_text("this is not a video\n" * 50)
    empty = folder / "empty.mp4"
    empty.write_bytes(b"")
    garbage = folder / "garbage.avi"
    garbage.write_bytes(b"RIFF\x00\x00\x00\x00AVI LIST" + bytes(range(256)) * 8)
    no_images = folder / "no_images"
    no_images.mkdir()
    (no_images / "readme.txt").write_text("x")
    frames = folder / "frames"
    frames.mkdir()
    for i in range(12):
        cv2.imwrite(str(frames / f"f{i}.png"), video.frames[i])
    (frames / "f4.png").write_bytes(b"\x89PNG\r\n\x1a\n not an image")
    (frames / "f7.png").write_bytes(b"")
    _huge_png(frames / "f9.png", 60000, 60000)

    # --- output targets -------------------------------------------------------------------------
    a_file = folder / "a_file"
    a_file.write_text("x")
    a_folder = folder / "a_folder.npz"
    a_folder.mkdir()
    read_only = folder / "read_only"
    read_only.mkdir()
    os.chmod(read_only, 0o555)
    writable = folder / "writable"                            # for the outputs beside a read-only one
    writable.mkdir()
    few = folder / "few_points"                               # a test folder of 5-point landmarks
    few.mkdir()
    for name in ("face_0000", "face_0001", "face_0002"):
        shutil.copy(TEST / f"{name}.jpg", few)
        aam.write_pts(few / f"{name}.pts", aam.read_pts(TEST / f"{name}.pts")[:5])
    small_train = folder / "small_train"                      # 15 faces: quick CLI training
    small_train.mkdir()
    for name in sorted(p.stem for p in TRAIN.glob("*.pts"))[:15]:
        shutil.copy(TRAIN / f"{name}.jpg", small_train)
        shutil.copy(TRAIN / f"{name}.pts", small_train)
    mixed = folder / "mixed_points"
    shutil.copytree(small_train, mixed)
    aam.write_pts(mixed / "face_0003.pts", aam.read_pts(mixed / "face_0003.pts")[:30])
    annotate_images = folder / "to_annotate"
    annotate_images.mkdir()
    shutil.copy(TEST / "face_0000.jpg", annotate_images)
    not_json = folder / "boxes.json"
    not_json.write_text("{'face_0000.jpg': [1, 2, 3, 4]")
    list_json = folder / "list.json"
    list_json.write_text("[1, 2, 3]")
    not_model = folder / "arrays.npz"
    np.savez(not_model, a=np.zeros(3))
    png_model = folder / "picture.npz"
    shutil.copy(TEST / "face_0000.jpg", png_model)
    one_image = TEST / "face_0000.jpg"
    bad_images = folder / "some_bad"
    bad_images.mkdir()
    shutil.copy(TEST / "face_0000.jpg", bad_images)
    shutil.copy(TEST / "face_0001.jpg", bad_images)
    (bad_images / "face_0002.jpg").write_bytes(b"not a jpeg")
    empty_images = folder / "empty_images"
    empty_images.mkdir()
    for p in folder.rglob("*"):
        if p not in (read_only, writable):
            os.chmod(p, 0o755 if p.is_dir() else 0o644)
    os.chmod(writable, 0o777)
    box_arg = "--box=60,60,120,120"
    m = model_path

    def check_csv_after(fn):
        def run():
            status = fn()
            if status != 0:
                raise AssertionError(f"status {status}")
            return None
        return run

    def eval_json_creates_folder():
        target = folder / "new" / "deeper" / "e.json"
        status = _cli("eval", m, TEST, "--json", target, "--ced", folder / "new" / "c.png", "--quiet")
        if status != 0 or not json.loads(target.read_text())["per_image"]:
            raise AssertionError(f"status {status}")

    def fit_goes_on():
        out = folder / "fit_some_bad"
        status = _cli("fit", m, bad_images, box_arg, "--out", out, "--quiet")
        written = sorted(p.name for p in out.glob("*.pts"))
        if written != ["face_0000.pts", "face_0001.pts"]:
            raise AssertionError(f"wrote {written}")
        return status

    c = [
        # --- reading video: files that are not videos, or lie about their length (item 7) -------
        Case("open_video: a text file named .avi", _raises(open_video, text)),
        Case("open_video: an empty file", _raises(open_video, empty)),
        Case("open_video: RIFF garbage", _raises(open_video, garbage)),
        Case("open_video: a folder without images", _raises(open_video, no_images)),
        Case("open_video: no such file", _raises(open_video, folder / "absent.avi")),
        Case("open_video: None", _raises(open_video, None)),
        Case("open_video: True", _raises(open_video, True)),
        Case("open_video: a float", _raises(open_video, 3.5)),
        Case("open_video: camera -1", _raises(open_video, -1)),
        Case("open_video: camera 99 (absent)", _raises(open_video, "99")),
        Case("open_video: every frame corrupt", _raises(open_video, all_bad)),
        Case("open_video: frames whose JPEG declares 60000x60000", _raises(open_video, huge_frames)),
        Case("an AVI header declaring 60000x60000: the frames decode as they are",
             lambda: _positions(huge, originals, frames=N_FRAMES), "ok"),
        Case("healthy AVI: every frame at its position", lambda: _positions(clip, originals, frames=N_FRAMES,
                                                                            ended_early=False), "ok"),
        Case("corrupt frames 20, 21: missing, later frames in place",
             lambda: _positions(damaged, originals, missing=[20, 21], frames=N_FRAMES), "ok"),
        Case("frames 20, 21 cut out: the end is reported early",
             lambda: _positions(dropped, originals, frames=N_FRAMES - 2, ended_early=True, until=20), "ok"),
        Case("truncated at half: reported as ended early",
             lambda: _positions(half, originals, ended_early=True), "ok"),
        Case("header declares 200 of 60: ended early",
             lambda: _positions(lying_high, originals, frames=N_FRAMES, ended_early=True), "ok"),
        Case("header declares 10 of 60: all 60 read",
             lambda: _positions(lying_low, originals, frames=N_FRAMES, ended_early=False), "ok"),
        Case("first two frames corrupt: missing, not an unopenable video",
             lambda: _positions(first_bad, originals, missing=[0, 1], frames=N_FRAMES), "ok"),
        Case("last frame corrupt: the end is reported",
             lambda: _positions(last_bad, originals, frames=N_FRAMES - 1, ended_early=True), "ok"),
        Case("MKV with lost blocks: rows follow the timestamps",
             lambda: _mkv_lost_blocks(folder / "lost_blocks.mkv", originals), "ok"),
        Case("MKV cut at half: ended early",
             lambda: _positions(folder / "clip_half.mkv", originals, ended_early=True), "ok"),
        Case("folder with unreadable frames (bad PNG, empty, huge header): missing",
             lambda: _positions(frames, originals[:12], missing=[4, 7, 9], frames=12), "ok"),
        Case("track_video: corrupt frames are missing rows",
             lambda: _track_rows(model, damaged, folder / "t1.csv", box, missing=[20, 21]), "ok"),
        Case("track_video: truncated file reported in the summary",
             lambda: _track_rows(model, half, folder / "t2.csv", box, ended_early=True), "ok"),
        Case("track_video: a frame folder with unreadable frames",
             lambda: _track_rows(model, frames, folder / "t3.csv", box, missing=[4, 7, 9]), "ok"),
        Case("track_video: max_frames=-1", _raises(track_video, model, clip, max_frames=-1, progress=False)),
        Case("track_video: max_frames='x'", _raises(track_video, model, clip, max_frames="x", progress=False)),
        Case("track_video: out_csv is a folder", _raises(track_video, model, clip, out_csv=a_folder, box=box,
                                                         progress=False)),
        Case("track_video: out_csv under a file", _raises(track_video, model, clip, out_csv=a_file / "t.csv",
                                                          box=box, progress=False)),
        Case("track_video: pts_dir is a file", _raises(track_video, model, clip, pts_dir=a_file, box=box,
                                                       progress=False)),
        Case("track_video: overlay .xyz", _raises(track_video, model, clip, overlay=folder / "o.xyz", box=box,
                                                  progress=False)),
        Case("track_video: source None", _raises(track_video, model, None, progress=False)),
        # --- writing video ----------------------------------------------------------------------
        Case("VideoWriter: .xyz", _raises(VideoWriter, folder / "v.xyz")),
        Case("VideoWriter: fps 0", _raises(VideoWriter, folder / "v.avi", fps=0)),
        Case("VideoWriter: fps nan", _raises(VideoWriter, folder / "v.avi", fps=float("nan"))),
        Case("VideoWriter: size (0, 0)", _raises(VideoWriter, folder / "v.avi", size=(0, 0))),
        Case("VideoWriter: size (-5, 10)", _raises(VideoWriter, folder / "v.avi", size=(-5, 10))),
        Case("VideoWriter: size 100000 x 100000", _raises(VideoWriter, folder / "v.avi", size=(100000, 100000))),
        Case("VideoWriter: size 'ab'", _raises(VideoWriter, folder / "v.avi", size="ab")),
        Case("VideoWriter: path is a folder", _raises(VideoWriter, _folder_named(folder, "x.avi"), size=(64, 48))),
        Case("VideoWriter: under a file", _raises(VideoWriter, a_file / "v.avi", size=(64, 48))),
        Case("VideoWriter: write a string", lambda: VideoWriter(folder / "w.avi").write("frame")),
        Case("write_video: into a folder path", _raises(write_video, _folder_named(folder, "y.avi"), video)),
        Case("write_video: fps nan", _raises(write_video, folder / "n.avi", video, fps=float("nan"))),
        Case("write_video: fps 'fast'", _raises(write_video, folder / "n.avi", video, fps="fast")),
        Case("write_video: the ground-truth path is a folder",
             _raises(write_video, _folder_named(folder, "g_gt.npz").parent / "g.avi", video)),
        Case("damage_video: frame 999", _raises(damage_video, clip, folder / "d.avi", corrupt=[999])),
        Case("damage_video: truncate 2", _raises(damage_video, clip, folder / "d.avi", truncate=2.0)),
        Case("damage_video: declare -1 frames", _raises(damage_video, clip, folder / "d.avi", declare_frames=-1)),
        Case("track_video: a model that is not one", _raises(track_video, "model.npz", clip, progress=False)),
        Case("damage_video: not an AVI", _raises(damage_video, text, folder / "d.avi")),
        Case("plot_ced: .xyz", _raises(aam.plots.plot_ced, {"a": [0.01]}, folder / "c.xyz")),
        Case("plot_ced: path is a folder", _raises(aam.plots.plot_ced, {"a": [0.01]},
                                                   _folder_named(folder, "c.png"))),
        # --- aam track (items 7 and 9) ----------------------------------------------------------
        Case("aam track: truncated video: rows, and exit 1 with the early end on stderr",
             lambda: _track_cli(m, half, folder / "k1.csv", status=1, warn="ended"), "exit"),
        Case("aam track: header declaring 200 of 60: exit 1, reported",
             lambda: _track_cli(m, lying_high, folder / "k2.csv", status=1, warn="200"), "exit"),
        Case("aam track: corrupt frames: missing rows, exit 0",
             check_csv_after(lambda: _track_cli(m, damaged, folder / "k3.csv", status=0, missing=[20, 21])), "ok"),
        Case("aam track: a video that is not one", lambda: _cli("track", m, text, "--out", folder / "k.csv"),
             "exit"),
        Case("aam track: an empty video file", lambda: _cli("track", m, empty, "--out", folder / "k.csv"), "exit"),
        Case("aam track: no such video", lambda: _cli("track", m, folder / "nope.mp4", "--out", folder / "k.csv"),
             "exit"),
        Case("aam track: camera 99", lambda: _cli("track", m, "99", "--out", folder / "k.csv"), "exit"),
        Case("aam track: a folder without images", lambda: _cli("track", m, no_images, "--out", folder / "k.csv"),
             "exit"),
        Case("aam track: --out is a folder", lambda: _before_work("track", m, clip, "--out", a_folder), "exit"),
        Case("aam track: --out under a file", lambda: _before_work("track", m, clip, "--out", a_file / "t.csv"),
             "exit"),
        Case("aam track: --out in a read-only folder",
             lambda: _as_nobody(lambda: _before_work("track", m, clip, "--out", read_only / "t.csv")), "exit"),
        Case("aam track: --overlay .xyz", lambda: _before_work("track", m, clip, "--out", folder / "k.csv",
                                                               "--overlay", folder / "o.xyz"), "exit"),
        Case("aam track: --pts-dir is a file", lambda: _before_work("track", m, clip, "--out", folder / "k.csv",
                                                                    "--pts-dir", a_file), "exit"),
        Case("aam track: --box nan,1,2,3", lambda: _cli("track", m, clip, "--out", folder / "k.csv",
                                                        "--box", "nan,1,2,3"), "exit"),
        Case("aam track: a model file that is a picture", lambda: _cli("track", png_model, clip, "--out",
                                                                      folder / "k.csv"), "exit"),
        # --- aam train (items 8 and 9) ----------------------------------------------------------
        Case("aam train: --out under a file", lambda: _before_work("train", TRAIN, "--out", a_file / "m.npz",
                                                                   "--quiet"), "exit"),
        Case("aam train: --out is a folder", lambda: _before_work("train", TRAIN, "--out", a_folder, "--quiet"),
             "exit"),
        Case("aam train: --out in a read-only folder",
             lambda: _as_nobody(lambda: _before_work("train", TRAIN, "--out", read_only / "m.npz", "--quiet")),
             "exit"),
        Case("aam train: --scales 0,1", lambda: _cli("train", TRAIN, "--out", folder / "x.npz", "--scales", "0,1"),
             "exit"),
        Case("aam train: --scales nan", lambda: _cli("train", TRAIN, "--out", folder / "x.npz", "--scales", "nan"),
             "exit"),
        Case("aam train: --scales 1.5", lambda: _cli("train", TRAIN, "--out", folder / "x.npz", "--scales", "1.5"),
             "exit"),
        Case("aam train: --scales ''", lambda: _cli("train", TRAIN, "--out", folder / "x.npz", "--scales", ""),
             "exit"),
        Case("aam train: --frame-pixels -5", lambda: _cli("train", TRAIN, "--out", folder / "x.npz",
                                                          "--frame-pixels", "-5"), "exit"),
        Case("aam train: --frame-pixels 0", lambda: _cli("train", TRAIN, "--out", folder / "x.npz",
                                                         "--frame-pixels", "0"), "exit"),
        Case("aam train: --frame-pixels 10**9", lambda: _cli("train", TRAIN, "--out", folder / "x.npz",
                                                             "--frame-pixels", str(10 ** 9)), "exit"),
        Case("aam train: --shape-variance 1.5", lambda: _cli("train", TRAIN, "--out", folder / "x.npz",
                                                             "--shape-variance", "1.5"), "exit"),
        Case("aam train: --shape-variance nan", lambda: _cli("train", TRAIN, "--out", folder / "x.npz",
                                                             "--shape-variance", "nan"), "exit"),
        Case("aam train: --texture-variance 0", lambda: _cli("train", TRAIN, "--out", folder / "x.npz",
                                                             "--texture-variance", "0"), "exit"),
        Case("aam train: --asm --shape-variance -1", lambda: _cli("train", TRAIN, "--asm", "--out",
                                                                  folder / "x.npz", "--shape-variance", "-1"), "exit"),
        Case("aam train: no such folder", lambda: _cli("train", folder / "nope", "--out", folder / "x.npz"), "exit"),
        Case("aam train: an empty folder", lambda: _cli("train", empty_images, "--out", folder / "x.npz"), "exit"),
        Case("aam train: a file, not a folder", lambda: _cli("train", one_image, "--out", folder / "x.npz"), "exit"),
        Case("aam train: landmarks of two point counts", lambda: _cli("train", mixed, "--out", folder / "x.npz",
                                                                      "--quiet"), "exit"),
        # --- aam info ---------------------------------------------------------------------------
        Case("aam info: no such model", lambda: _cli("info", folder / "nope.npz"), "exit"),
        Case("aam info: a picture named .npz", lambda: _cli("info", png_model), "exit"),
        Case("aam info: an .npz of other arrays", lambda: _cli("info", not_model), "exit"),
        Case("aam info: an empty file", lambda: _cli("info", empty), "exit"),
        Case("aam info: a folder", lambda: _cli("info", a_folder), "exit"),
        # --- aam synth --------------------------------------------------------------------------
        Case("aam synth: --n -3", lambda: _cli("synth", folder / "s", "--n", "-3"), "exit"),
        Case("aam synth: --n 0", lambda: _cli("synth", folder / "s", "--n", "0"), "exit"),
        Case("aam synth: --size 0x0", lambda: _cli("synth", folder / "s", "--size", "0x0"), "exit"),
        Case("aam synth: --size 100000x100000", lambda: _cli("synth", folder / "s", "--size", "100000x100000"),
             "exit"),
        Case("aam synth: --size 10x", lambda: _cli("synth", folder / "s", "--size", "10x"), "exit"),
        Case("aam synth: --seed -1", lambda: _cli("synth", folder / "s", "--seed", "-1", "--n", "1"), "exit"),
        Case("aam synth: OUT is a file", lambda: _before_work("synth", a_file, "--n", "2", "--quiet"), "exit"),
        # --- aam fit ----------------------------------------------------------------------------
        Case("aam fit: --box nan,1,2,3", lambda: _cli("fit", m, one_image, "--box", "nan,1,2,3", "--out",
                                                      folder / "f"), "exit"),
        Case("aam fit: --box 1,2,-3,4", lambda: _cli("fit", m, one_image, "--box=1,2,-3,4", "--out", folder / "f"),
             "exit"),
        Case("aam fit: --box inf,0,10,10", lambda: _cli("fit", m, one_image, "--box", "inf,0,10,10", "--out",
                                                        folder / "f"), "exit"),
        Case("aam fit: --box 1,2,3", lambda: _cli("fit", m, one_image, "--box", "1,2,3", "--out", folder / "f"),
             "exit"),
        Case("aam fit: --starts 0", lambda: _cli("fit", m, one_image, box_arg, "--starts", "0", "--out",
                                                 folder / "f"), "exit"),
        Case("aam fit: --starts -1", lambda: _cli("fit", m, one_image, box_arg, "--starts", "-1", "--out",
                                                  folder / "f"), "exit"),
        Case("aam fit: --starts 10**7", lambda: _cli("fit", m, one_image, box_arg, "--starts", str(10 ** 7),
                                                     "--out", folder / "f"), "exit"),
        Case("aam fit: --boxes not JSON", lambda: _cli("fit", m, one_image, "--boxes", not_json, "--out",
                                                       folder / "f"), "exit"),
        Case("aam fit: --boxes a JSON list", lambda: _cli("fit", m, one_image, "--boxes", list_json, "--out",
                                                          folder / "f"), "exit"),
        Case("aam fit: --boxes missing", lambda: _cli("fit", m, one_image, "--boxes", folder / "nope.json",
                                                      "--out", folder / "f"), "exit"),
        Case("aam fit: --boxes a folder", lambda: _cli("fit", m, one_image, "--boxes", a_folder, "--out",
                                                       folder / "f"), "exit"),
        Case("aam fit: no such image", lambda: _cli("fit", m, folder / "nope.jpg", box_arg, "--out", folder / "f"),
             "exit"),
        Case("aam fit: a folder with a broken image goes on, exit 1", fit_goes_on, "exit"),
        Case("aam fit: a folder without images", lambda: _cli("fit", m, empty_images, box_arg, "--out",
                                                               folder / "f"), "exit"),
        Case("aam fit: --out is a file", lambda: _before_work("fit", m, one_image, box_arg, "--out", a_file),
             "exit"),
        Case("aam fit: --out in a read-only folder",
             lambda: _as_nobody(lambda: _before_work("fit", m, one_image, box_arg, "--out", read_only)), "exit"),
        Case("aam fit: a model file that is a picture", lambda: _cli("fit", png_model, one_image, box_arg, "--out",
                                                                    folder / "f"), "exit"),
        Case("aam fit: an .npz of other arrays", lambda: _cli("fit", not_model, one_image, box_arg, "--out",
                                                             folder / "f"), "exit"),
        # --- aam eval ---------------------------------------------------------------------------
        Case("aam eval: --perturb -1 -1", lambda: _cli("eval", m, TEST, "--perturb", "-1", "-1"), "exit"),
        Case("aam eval: --perturb nan 0", lambda: _cli("eval", m, TEST, "--perturb", "nan", "0"), "exit"),
        Case("aam eval: --perturb inf 0", lambda: _cli("eval", m, TEST, "--perturb", "inf", "0"), "exit"),
        Case("aam eval: --seed -1", lambda: _before_work("eval", m, TEST, "--perturb", "0.1", "0.1", "--seed", "-1",
                                                         "--ced", folder / "c.png"), "exit"),
        Case("aam eval: --starts 0", lambda: _cli("eval", m, TEST, "--starts", "0"), "exit"),
        Case("aam eval: --json into a missing folder is created", eval_json_creates_folder, "ok"),
        Case("aam eval: --json is a folder", lambda: _before_work("eval", m, TEST, "--json", a_folder, "--ced",
                                                                  folder / "c.png", "--quiet"), "exit"),
        Case("aam eval: --json under a file", lambda: _before_work("eval", m, TEST, "--json", a_file / "e.json",
                                                                   "--ced", folder / "c.png", "--quiet"), "exit"),
        Case("aam eval: --json in a read-only folder",
             lambda: _as_nobody(lambda: _before_work("eval", m, TEST, "--json", read_only / "e.json", "--ced",
                                                     writable / "c.png", "--quiet")), "exit"),
        Case("aam eval: --ced out.xyz", lambda: _before_work("eval", m, TEST, "--ced", folder / "out.xyz",
                                                             "--quiet"), "exit"),
        Case("aam eval: --ced is a folder", lambda: _before_work("eval", m, TEST, "--ced",
                                                                 _folder_named(folder, "ced.png"), "--quiet"), "exit"),
        Case("aam eval: --ced in a read-only folder",
             lambda: _as_nobody(lambda: _before_work("eval", m, TEST, "--ced", read_only / "c.png", "--quiet")),
             "exit"),
        Case("aam eval: a test folder of another point count", lambda: _cli("eval", m, few, "--ced",
                                                                           folder / "c.png"), "exit"),
        Case("aam eval: no such test folder", lambda: _cli("eval", m, folder / "nope", "--ced", folder / "c.png"),
             "exit"),
        Case("aam eval: --boxes not JSON", lambda: _cli("eval", m, TEST, "--boxes", not_json, "--ced",
                                                        folder / "c.png"), "exit"),
        Case("aam eval: a model file that is a picture", lambda: _cli("eval", png_model, TEST), "exit"),
        # --- aam demo, figures ------------------------------------------------------------------
        Case("aam demo: no such data folder", lambda: _cli("demo", "--data", folder / "nope", "--out",
                                                           folder / "d"), "exit"),
        Case("aam demo: --out is a file", lambda: _before_work("demo", "--data", ROOT / "data" / "synthetic",
                                                               "--out", a_file, "--quiet"), "exit"),
        Case("aam figures: --out is a file", lambda: _before_work("figures", "--out", a_file), "exit"),
        Case("aam figures: no such data folder", lambda: _cli("figures", "--out", folder / "g", "--data",
                                                              folder / "nope"), "exit"),
        # --- aam annotate -----------------------------------------------------------------------
        Case("aam annotate: no such folder", lambda: _cli("annotate", folder / "nope", "--port", "0"), "exit"),
        Case("aam annotate: a file, not a folder", lambda: _cli("annotate", one_image, "--port", "0"), "exit"),
        Case("aam annotate: a port in use", lambda: _port_in_use(annotate_images), "exit"),
        Case("aam annotate: --port -1", lambda: _cli("annotate", annotate_images, "--port", "-1"), "exit"),
        Case("aam annotate: --port 70000", lambda: _cli("annotate", annotate_images, "--port", "70000"), "exit"),
        Case("aam annotate: --port x", lambda: _cli("annotate", annotate_images, "--port", "x"), "exit"),
        Case("aam annotate: --template missing", lambda: _cli("annotate", annotate_images, "--template",
                                                              folder / "nope.pts", "--port", "0"), "exit"),
        Case("aam annotate: --template a picture", lambda: _cli("annotate", annotate_images, "--template",
                                                                png_model, "--port", "0"), "exit"),
    ]
    return c


def _folder_named(parent, name):
    """A folder called `name` (a file name) under `parent`."""
    path = Path(parent) / "folders" / name
    path.mkdir(parents=True, exist_ok=True)
    return path


def _mkv_lost_blocks(path, originals):
    """Blocks 30-31 of an MKV zeroed (with the headers of the next ones): the rows after them follow the
    timestamps, and every frame lost is marked missing."""
    with open_video(path) as reader:
        got = list(reader)
    for i, f in enumerate(got):
        if f is not None and _nearest(f, originals) != i:
            raise AssertionError(f"position {i} holds frame {_nearest(f, originals)}")
    gone = [i for i, f in enumerate(got) if f is None]
    if not gone or len(got) != N_FRAMES:
        raise AssertionError(f"{len(got)} frames, missing {gone}")
    return gone
