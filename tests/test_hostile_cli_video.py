"""Hostile input to video reading, output paths and the command line (issue 18, items 7-9).

Damaged videos are made here: an MJPG AVI written by :func:`aam.synthetic.write_video`,
then corrupted, cut or given a lying header by :func:`aam.synthetic.video.damage_video`.
Every decoded frame is compared with the frame written at its position, so a
shifted row cannot pass.
"""

import contextlib
import csv
import io
import json
import os
import shutil
import tempfile
import time
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

import aam
from aam.cli import main
from aam.errors import ParameterError, VideoError
from aam.evaluation import bounding_box
from aam.outputs import output_file, output_folder
from aam.plots import check_plot_path, plot_ced
from aam.synthetic import make_dataset, make_video, write_video
from aam.synthetic.video import damage_video
from aam.tracking import track_video
from aam.video import VideoReader, VideoWriter, open_video
from conftest import SYNTHETIC

SIZE = (96, 80)
N = 40


@pytest.fixture(scope="module")
def video():
    return make_video(N, seed=0, image_size=SIZE, jump_at=(), no_face=())


@pytest.fixture(scope="module")
def clip(video, tmp_path_factory):
    path, _ = write_video(tmp_path_factory.mktemp("clip") / "clip.avi", video)
    return path


@pytest.fixture(scope="module")
def model():
    images, shapes = make_dataset(15, seed=1, image_size=SIZE)
    return aam.AAM.train(images, shapes, detector=False, start_regression={"n_samples": 2})


@pytest.fixture(scope="module")
def model_path(model, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "m.npz"
    model.save(path)
    return path


def _frame_number(frame, video):
    """The frame of `video` that `frame` (decoded) is, judged by the top quarter (intact in a cut frame)."""
    rows = frame.shape[0] // 4
    f = frame[:rows].astype(np.int16)
    return int(np.argmin([np.abs(f - np.asarray(o[:rows], np.int16)).mean() for o in video.frames]))


def _read(path, video):
    """Read `path`: the reader, and per position the frame number there (None where missing)."""
    reader = open_video(path)
    return reader, [None if f is None else _frame_number(f, video) for f in reader]


# ---------------------------------------------------------------------------------------------
# item 7: videos that lie about their length


def test_healthy_file_is_read_in_place(clip, video):
    reader, numbers = _read(clip, video)
    assert numbers == list(range(N)) and not reader.ended_early and reader.position == N


@pytest.mark.parametrize("bad", [[5], [20, 21], [10, 11, 12, 30]])
def test_corrupt_frames_are_missing_at_their_positions(clip, video, tmp_path, bad):
    damaged = damage_video(clip, tmp_path / "bad.avi", corrupt=bad)
    reader, numbers = _read(damaged, video)
    assert len(numbers) == N and not reader.ended_early
    assert [i for i, k in enumerate(numbers) if k is None] == bad
    assert all(k == i for i, k in enumerate(numbers) if k is not None)


def test_first_frames_corrupt_still_opens(clip, video, tmp_path):
    reader, numbers = _read(damage_video(clip, tmp_path / "first.avi", corrupt=[0, 1, 2]), video)
    assert numbers[:3] == [None] * 3 and numbers[3:] == list(range(3, N))


def test_every_frame_corrupt_is_an_error(clip, tmp_path):
    with pytest.raises(VideoError, match="no readable frame"):
        open_video(damage_video(clip, tmp_path / "all.avi", corrupt=range(N)))


@pytest.mark.parametrize("keep", [0.5, 0.8, 0.25])
def test_truncated_file_ends_early(clip, video, tmp_path, keep):
    reader, numbers = _read(damage_video(clip, tmp_path / "cut.avi", truncate=keep), video)
    assert reader.ended_early and 0 < len(numbers) < N
    assert all(k == i for i, k in enumerate(numbers) if k is not None)


def test_last_frame_corrupt_ends_early(clip, video, tmp_path):
    reader, numbers = _read(damage_video(clip, tmp_path / "last.avi", corrupt=[N - 1]), video)
    assert numbers == list(range(N - 1)) and reader.ended_early


def test_frames_cut_out_of_an_avi_are_reported(clip, video, tmp_path):
    # an AVI carries no timestamps: frames gone without a trace cannot be placed, but the short count shows
    reader, numbers = _read(damage_video(clip, tmp_path / "drop.avi", drop=[15, 16]), video)
    assert numbers[:15] == list(range(15)) and len(numbers) == N - 2 and reader.ended_early


@pytest.mark.parametrize("declared, early", [(3 * N, True), (N + 1, True), (10, False), (N, False)])
def test_frame_count_that_lies(clip, video, tmp_path, declared, early):
    reader, numbers = _read(damage_video(clip, tmp_path / "lie.avi", declare_frames=declared), video)
    assert reader.frame_count == declared
    assert numbers == list(range(N)) and reader.ended_early is early


def test_timestamps_place_frames_after_lost_blocks(video, tmp_path):
    mkv, _ = write_video(tmp_path / "clip.mkv", video)
    data = bytearray(Path(mkv).read_bytes())
    soi = [i for i in range(len(data) - 2) if data[i:i + 3] == b"\xff\xd8\xff"]
    data[soi[20]:soi[22] - 20] = bytes(soi[22] - 20 - soi[20])        # frames 20, 21 and the next headers
    (tmp_path / "lost.mkv").write_bytes(bytes(data))
    reader, numbers = _read(tmp_path / "lost.mkv", video)
    gone = [i for i, k in enumerate(numbers) if k is None]
    assert len(numbers) == N and gone[:2] == [20, 21] and len(gone) >= 2
    assert all(k == i for i, k in enumerate(numbers) if k is not None)
    half = tmp_path / "half.mkv"
    half.write_bytes(Path(mkv).read_bytes()[:Path(mkv).stat().st_size // 2])
    reader, numbers = _read(half, video)
    assert reader.ended_early and all(k == i for i, k in enumerate(numbers) if k is not None)


def test_not_videos(tmp_path):
    (tmp_path / "text.avi").write_text("not a video\n" * 20)
    (tmp_path / "empty.avi").write_bytes(b"")
    (tmp_path / "riff.avi").write_bytes(b"RIFF\0\0\0\0AVI LIST" + bytes(range(256)) * 4)
    for name, match in (("text.avi", "cannot open"), ("empty.avi", "empty file"), ("riff.avi", "cannot open")):
        with pytest.raises(VideoError, match=name):
            open_video(tmp_path / name)
    for source in (-1, -5, 2.5, None, True, ""):
        with pytest.raises(VideoError):
            open_video(source)


def _png_claiming(path, width, height):
    data = bytearray(cv2.imencode(".png", np.zeros((1, 1, 3), np.uint8))[1].tobytes())
    at = data.find(b"IHDR")
    data[at + 4:at + 12] = width.to_bytes(4, "big") + height.to_bytes(4, "big")
    data[at + 17:at + 21] = zlib.crc32(bytes(data[at:at + 17])).to_bytes(4, "big")
    path.write_bytes(bytes(data))


def test_folder_with_unreadable_frames(video, tmp_path):
    for i in range(8):
        cv2.imwrite(str(tmp_path / f"f{i}.png"), video.frames[i])
    (tmp_path / "f2.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    (tmp_path / "f4.png").write_bytes(b"")
    _png_claiming(tmp_path / "f6.png", 60000, 60000)               # more pixels than OpenCV decodes
    reader, numbers = _read(tmp_path, video)
    assert numbers == [0, 1, None, 3, None, 5, None, 7] and not reader.ended_early


def test_track_video_rows_follow_the_frames(model, clip, video, tmp_path):
    damaged = damage_video(clip, tmp_path / "bad.avi", corrupt=[12, 13])
    summary = track_video(model, damaged, out_csv=tmp_path / "t.csv", box=bounding_box(video.points[0]),
                          progress=False)
    rows = list(csv.reader(open(tmp_path / "t.csv")))[1:]
    assert [int(r[0]) for r in rows] == list(range(N))
    assert [int(r[0]) for r in rows if r[1] == "missing"] == [12, 13]
    assert summary["missing"] == 2 and summary["ended_early"] is False and summary["expected_frames"] == N
    half = damage_video(clip, tmp_path / "half.avi", truncate=0.5)
    summary = track_video(model, half, out_csv=tmp_path / "h.csv", box=bounding_box(video.points[0]),
                          progress=False)
    assert summary["ended_early"] is True and summary["frames"] < summary["expected_frames"] == N
    summary = track_video(model, half, max_frames=5, box=bounding_box(video.points[0]), progress=False)
    assert summary["frames"] == 5 and summary["ended_early"] is False      # stopped, not ended


def test_track_video_checks_its_outputs_first(model, clip, tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir.csv").mkdir()
    bad = [dict(out_csv=tmp_path / "dir.csv"), dict(out_csv=tmp_path / "file" / "t.csv"),
           dict(pts_dir=tmp_path / "file"), dict(overlay=tmp_path / "o.xyz"), dict(overlay=tmp_path / "dir.csv"),
           dict(max_frames=-1), dict(max_frames="3"), dict(max_frames=2.5)]
    for kwargs in bad:
        seen = []
        with pytest.raises(aam.AAMError):
            track_video(model, clip, progress=False, on_frame=lambda f, r: seen.append(r), **kwargs)
        assert seen == [], kwargs
    for not_a_model in ("model.npz", None, 42):
        with pytest.raises(aam.AAMError, match="model"):
            track_video(not_a_model, clip, progress=False)


# ---------------------------------------------------------------------------------------------
# writing: VideoWriter, plots, output paths


def test_video_writer_refuses_bad_sizes_and_paths(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir.avi").mkdir()
    for size in [(0, 0), (-5, 10), (100000, 100000), "ab", (1.5, 2), (10,)]:
        with pytest.raises(ParameterError, match="size"):
            VideoWriter(tmp_path / "v.avi", size=size)
    for path in (tmp_path / "dir.avi", tmp_path / "file" / "v.avi"):
        with pytest.raises(ParameterError, match="video"):
            VideoWriter(path, size=(64, 48))
    with pytest.raises(VideoError, match="extension"):
        VideoWriter(tmp_path / "v.gif")
    with VideoWriter(tmp_path / "new" / "v.avi", size=(64, 48)) as writer:     # a missing folder is made
        writer.write(np.zeros((48, 64, 3), np.uint8))
    assert (tmp_path / "new" / "v.avi").stat().st_size > 0


def test_write_video_checks_its_arguments_and_both_files(video, tmp_path):
    (tmp_path / "clip_gt.npz").mkdir()
    with pytest.raises(ParameterError, match="clip_gt.npz: is a folder"):
        write_video(tmp_path / "clip.avi", video)
    assert not (tmp_path / "clip.avi").exists()                 # refused before the video was written
    for fps in ("fast", float("nan"), 0, -1, float("inf")):
        with pytest.raises(aam.AAMError, match="fps"):
            write_video(tmp_path / "other.avi", video, fps=fps)
    with pytest.raises(aam.AAMError, match="AVI"):
        damage_video(__file__, tmp_path / "d.avi")


def test_plot_paths_are_checked_before_drawing(tmp_path):
    (tmp_path / "c.png").mkdir()
    for path, match in ((tmp_path / "ced.xyz", "extension"), (tmp_path / "c.png", "is a folder"),
                        (tmp_path / "ced", "extension")):
        with pytest.raises(ParameterError, match=match):
            plot_ced({"aic": [0.01, 0.02]}, path)
    assert plot_ced({"aic": [0.01]}, tmp_path / "sub" / "ced.PDF") and (tmp_path / "sub" / "ced.PDF").exists()
    assert check_plot_path(tmp_path / "x.svg", name="--ced").endswith("x.svg")


def test_output_paths(tmp_path):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir").mkdir()
    with pytest.raises(ParameterError, match="--out .*dir: is a folder, not a file"):
        output_file(tmp_path / "dir", name="--out")
    with pytest.raises(ParameterError, match="--out .*file: is a file, not a folder"):
        output_folder(tmp_path / "file", name="--out")
    with pytest.raises(ParameterError, match="file is a file, not a folder"):
        output_file(tmp_path / "file" / "deeper" / "m.npz", name="--out")
    with pytest.raises(ParameterError, match="file is a file"):
        output_folder(tmp_path / "file" / "sub", name="--out")
    with pytest.raises(ParameterError, match="unsupported extension '.txt'"):
        output_file(tmp_path / "a.txt", name="--ced", extensions=(".png",))
    with pytest.raises(ParameterError, match="empty path"):
        output_file("", name="--out")
    assert output_file(tmp_path / "a" / "b" / "m.npz") and (tmp_path / "a" / "b").is_dir()
    assert output_folder(tmp_path / "c" / "d") and (tmp_path / "c" / "d").is_dir()
    assert not [p for p in tmp_path.rglob(".aam-write-check-*")]                # the probe is gone


def _as_nobody(argv):
    """``aam ARGV`` in a forked child, as the user nobody when we are root (root writes into read-only
    folders); its exit status, stdout and stderr."""
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:                                      # the child: drop root, run, report, leave at once
        try:
            os.close(read)
            if os.geteuid() == 0:
                os.setgid(65534)
                os.setuid(65534)
            out, err = io.StringIO(), io.StringIO()
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                status = _cli(argv)
            report = [status, out.getvalue(), err.getvalue()]
        except BaseException as exc:                  # noqa: BLE001 -- reported to the parent
            report = [None, "", repr(exc)]
        with os.fdopen(write, "w") as f:
            json.dump(report, f)
        os._exit(0)
    os.close(write)
    with os.fdopen(read) as f:
        report = json.load(f)
    os.waitpid(pid, 0)
    return report


def test_read_only_folder_refused_before_training():
    base = Path(tempfile.mkdtemp(prefix="aam-read-only-"))     # not under pytest's 0700 folders
    try:
        os.chmod(base, 0o755)
        ro = base / "ro"
        ro.mkdir()
        os.chmod(ro, 0o555)
        for argv in (["train", SYNTHETIC / "train", "--out", ro / "m.npz"],
                     ["fit", ro / "m.npz", SYNTHETIC / "test" / "face_0000.jpg", "--out", ro / "fit"],
                     ["eval", ro / "m.npz", SYNTHETIC / "test", "--ced", ro / "ced.png"],
                     ["track", ro / "m.npz", SYNTHETIC / "test", "--out", ro / "t.csv"]):
            t0 = time.perf_counter()
            status, out, err = _as_nobody(argv)
            assert status == 2 and out == "", (argv, out, err)
            lines = err.strip().splitlines()
            assert len(lines) == 1 and "Permission denied" in lines[0] and str(ro) in lines[0], lines
            assert ".tmp" not in lines[0] and time.perf_counter() - t0 < 30
    finally:
        os.chmod(base / "ro", 0o755)
        shutil.rmtree(base)


# ---------------------------------------------------------------------------------------------
# items 8 and 9: the command line


def _one_line_error(capsys, status, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    for word in words:
        assert word in err[0], err
    return err[0]


def _cli(argv):
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:            # argparse: status 2 and the usage
        return exc.code


@pytest.mark.parametrize("argv, option", [
    (["train", "D", "--out", "m.npz", "--scales", "0,1"], "--scales"),
    (["train", "D", "--out", "m.npz", "--scales", "nan"], "--scales"),
    (["train", "D", "--out", "m.npz", "--scales", "0.5,2"], "--scales"),
    (["train", "D", "--out", "m.npz", "--frame-pixels", "-5"], "--frame-pixels"),
    (["train", "D", "--out", "m.npz", "--frame-pixels", "1e9"], "--frame-pixels"),
    (["train", "D", "--out", "m.npz", "--frame-pixels", str(10 ** 7)], "--frame-pixels"),
    (["train", "D", "--out", "m.npz", "--shape-variance", "1.5"], "--shape-variance"),
    (["train", "D", "--out", "m.npz", "--shape-variance", "0"], "--shape-variance"),
    (["train", "D", "--out", "m.npz", "--texture-variance", "inf"], "--texture-variance"),
    (["synth", "S", "--n", "-3"], "--n"),
    (["synth", "S", "--n", "0"], "--n"),
    (["synth", "S", "--size", "0x0"], "--size"),
    (["synth", "S", "--size", "100000x100000"], "--size"),
    (["synth", "S", "--seed", "-1"], "--seed"),
    (["fit", "m.npz", "i.png", "--out", "o", "--box", "nan,1,2,3"], "--box"),
    (["fit", "m.npz", "i.png", "--out", "o", "--box", "1,2,inf,4"], "--box"),
    (["fit", "m.npz", "i.png", "--out", "o", "--box=1,2,-3,4"], "--box"),
    (["fit", "m.npz", "i.png", "--out", "o", "--starts", "0"], "--starts"),
    (["fit", "m.npz", "i.png", "--out", "o", "--starts", "100000"], "--starts"),
    (["eval", "m.npz", "T", "--perturb", "-1", "-1"], "--perturb"),
    (["eval", "m.npz", "T", "--perturb", "0.1", "nan"], "--perturb"),
    (["eval", "m.npz", "T", "--seed", "-2"], "--seed"),
    (["track", "m.npz", "v.avi", "--out", "t.csv", "--box", "1,2,3"], "--box"),
    (["annotate", "photos", "--port", "-1"], "--port"),
    (["annotate", "photos", "--port", "70000"], "--port"),
])
def test_numeric_options_are_checked_by_argparse(argv, option, capsys):
    assert _cli(argv) == 2
    err = capsys.readouterr().err
    assert f"argument {option}" in err and "Traceback" not in err


def test_outputs_are_checked_before_the_work(model_path, tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    (tmp_path / "dir.npz").mkdir()
    test = SYNTHETIC / "test"
    for argv, words in [
        (["train", SYNTHETIC / "train", "--out", tmp_path / "dir.npz"], ["--out", "is a folder"]),
        (["train", SYNTHETIC / "train", "--out", tmp_path / "file" / "m.npz"], ["--out", "is a file"]),
        (["eval", model_path, test, "--json", tmp_path / "dir.npz"], ["--json", "is a folder"]),
        (["eval", model_path, test, "--json", tmp_path / "file" / "e.json"], ["--json"]),
        (["eval", model_path, test, "--ced", tmp_path / "out.xyz"], ["--ced", "'.xyz'"]),
        (["eval", model_path, test, "--ced", tmp_path / "dir.npz"], ["--ced"]),
        (["fit", model_path, test, "--out", tmp_path / "file"], ["--out", "is a file"]),
        (["track", model_path, test, "--out", tmp_path / "dir.npz"], ["--out", "is a folder"]),
        (["track", model_path, test, "--out", tmp_path / "t.csv", "--overlay", tmp_path / "o.xyz"],
         ["--overlay", "'.xyz'"]),
        (["track", model_path, test, "--out", tmp_path / "t.csv", "--pts-dir", tmp_path / "file"], ["--pts-dir"]),
        (["synth", tmp_path / "file", "--n", "2"], ["is a file"]),
        (["demo", "--out", tmp_path / "file"], ["--out"]),
        (["figures", "--out", tmp_path / "file"], ["--out"]),
    ]:
        t0 = time.perf_counter()
        assert _cli(argv) == 2, argv
        assert capsys.readouterr().out == "", argv           # refused before anything was done
        assert time.perf_counter() - t0 < 10
        capsys.readouterr()
        assert main([str(a) for a in argv]) == 2
        _one_line_error(capsys, 2, *words)


def test_eval_json_into_a_missing_folder(model_path, tmp_path):
    target = tmp_path / "new" / "deeper" / "e.json"
    assert main(["eval", str(model_path), str(SYNTHETIC / "test"), "--json", str(target),
                 "--ced", str(tmp_path / "plots" / "c.png"), "--quiet"]) == 0
    assert target.read_text().startswith("{") and (tmp_path / "plots" / "c.png").exists()


def test_a_failed_write_names_the_target_not_the_temporary_file(model_path, tmp_path, capsys, monkeypatch):
    def refuse(path, text):
        raise PermissionError(13, "Permission denied", os.path.join(os.path.dirname(path), ".e.json.3f2a.tmp"))

    monkeypatch.setattr("aam.cli.write_text_atomic", refuse)
    target = tmp_path / "e.json"
    assert main(["eval", str(model_path), str(SYNTHETIC / "test"), "--json", str(target), "--ced",
                 str(tmp_path / "c.png"), "--quiet"]) == 2
    line = _one_line_error(capsys, 2, str(target), "Permission denied")
    assert ".tmp" not in line


def test_user_errors_are_one_line(model_path, tmp_path, capsys):
    (tmp_path / "boxes.json").write_text("{not json")
    (tmp_path / "garbage.avi").write_text("not a video")
    (tmp_path / "pic.npz").write_bytes((SYNTHETIC / "test" / "face_0000.jpg").read_bytes())
    few = tmp_path / "few"
    few.mkdir()
    for name in ("face_0000", "face_0001"):
        (few / f"{name}.jpg").write_bytes((SYNTHETIC / "test" / f"{name}.jpg").read_bytes())
        aam.write_pts(few / f"{name}.pts", aam.read_pts(SYNTHETIC / "test" / f"{name}.pts")[:5])
    image = SYNTHETIC / "test" / "face_0000.jpg"
    cases = [
        (["fit", model_path, image, "--boxes", tmp_path / "boxes.json", "--out", tmp_path / "f"], ["not valid JSON"]),
        (["fit", tmp_path / "pic.npz", image, "--box", "1,1,50,50", "--out", tmp_path / "f"], ["pic.npz"]),
        (["fit", model_path, tmp_path / "nope.jpg", "--box", "1,1,50,50", "--out", tmp_path / "f"], ["nope.jpg"]),
        (["eval", model_path, few, "--ced", tmp_path / "c.png"], ["5 points"]),
        (["eval", model_path, tmp_path / "nope", "--ced", tmp_path / "c.png"], ["does not exist"]),
        (["track", model_path, tmp_path / "garbage.avi", "--out", tmp_path / "t.csv"], ["garbage.avi"]),
        (["track", model_path, "97", "--out", tmp_path / "t.csv"], ["camera 97"]),
        (["train", tmp_path / "nope", "--out", tmp_path / "m.npz"], ["does not exist"]),
        (["info", tmp_path / "pic.npz"], ["pic.npz"]),
        (["annotate", tmp_path / "nope", "--port", "0"], ["no such folder"]),
    ]
    for argv, words in cases:
        assert main([str(a) for a in argv]) == 2, argv
        _one_line_error(capsys, 2, *words)


def test_annotate_port_in_use(tmp_path, capsys):
    import socket

    (tmp_path / "a.jpg").write_bytes((SYNTHETIC / "test" / "face_0000.jpg").read_bytes())
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        assert main(["annotate", str(tmp_path), "--port", str(s.getsockname()[1])]) == 2
    _one_line_error(capsys, 2, "cannot listen")


def test_fit_folder_goes_on_and_an_empty_one_is_an_error(model_path, tmp_path, capsys):
    images = tmp_path / "images"
    images.mkdir()
    for name in ("face_0000.jpg", "face_0001.jpg"):
        (images / name).write_bytes((SYNTHETIC / "test" / name).read_bytes())
    (images / "face_0002.jpg").write_bytes(b"not a jpeg")
    out = tmp_path / "out"
    assert main(["fit", str(model_path), str(images), "--box", "60,60,120,120", "--out", str(out), "--quiet"]) == 1
    assert sorted(p.name for p in out.glob("*.pts")) == ["face_0000.pts", "face_0001.pts"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "face_0002.jpg" in err[0]
    (tmp_path / "empty").mkdir()
    assert main(["fit", str(model_path), str(tmp_path / "empty"), "--box", "1,1,9,9", "--out", str(out)]) == 2
    _one_line_error(capsys, 2, "no image files")


def test_track_reports_a_video_that_ends_early(model_path, clip, video, tmp_path, capsys):
    half = damage_video(clip, tmp_path / "half.avi", truncate=0.5)
    box = ",".join(f"{v:.1f}" for v in bounding_box(video.points[0]))
    assert main(["track", str(model_path), half, "--out", str(tmp_path / "t.csv"), "--box", box, "--quiet"]) == 1
    warning = _one_line_error(capsys, 1, "half.avi", f"of the {N} frames")
    assert warning.startswith("aam track: warning:")
    rows = list(csv.reader(open(tmp_path / "t.csv")))[1:]
    assert 0 < len(rows) < N and [int(r[0]) for r in rows] == list(range(len(rows)))
    damaged = damage_video(clip, tmp_path / "bad.avi", corrupt=[7])
    assert main(["track", str(model_path), damaged, "--out", str(tmp_path / "d.csv"), "--box", box,
                 "--quiet"]) == 0
    rows = list(csv.reader(open(tmp_path / "d.csv")))[1:]
    assert len(rows) == N and rows[7][1] == "missing" and "1 missing" in capsys.readouterr().out


def test_video_reader_is_exported_and_documented():
    assert "ended_early" in VideoReader.__doc__ and VideoReader.MAX_FAILED_READS > 0
