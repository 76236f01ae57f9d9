"""aam.batch: the same outputs in this process, on a pool and on a Dask cluster; bad items, resume, dead workers."""

import concurrent.futures as cf
import contextlib
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import aam
from aam import batch
from aam.cli import main
from aam.evaluation import bounding_box, normalised_error

from conftest import SYNTHETIC
from pool_tasks import (blas_threads, dies_on, environment, keep_shared, kept_digest, opencv_threads, stamped,
                        where_run)


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    """A small model file, 40 synthetic faces (the 20 test faces twice) with their boxes, a bad image."""
    root = tmp_path_factory.mktemp("batch")
    data = aam.load_dataset(SYNTHETIC / "train")
    model = aam.AAM.train(data.images[:20], data.shapes[:20], detector=False, start_regression={"n_samples": 2})
    model.save(root / "model.npz")
    images, boxes, truths = root / "images", {}, {}
    images.mkdir()
    for copy in "ab":
        for i in range(20):
            name = f"{copy}{i:02d}.jpg"
            shutil.copyfile(SYNTHETIC / "test" / f"face_{i:04d}.jpg", images / name)
            truths[name] = aam.read_pts(SYNTHETIC / "test" / f"face_{i:04d}.pts")
            boxes[name] = [float(v) for v in bounding_box(truths[name])]
    (images / "zz_bad.jpg").write_bytes(b"not a jpeg")
    boxes["zz_bad.jpg"] = [10.0, 10.0, 100.0, 100.0]
    (root / "boxes.json").write_text(json.dumps(boxes))
    return {"root": root, "model": aam.load_model(root / "model.npz"), "images": images, "truths": truths,
            "paths": sorted(str(p) for p in images.iterdir()), "boxes": boxes}


def _fit(setup, out, **options):
    boxes = [[setup["boxes"][os.path.basename(p)]] for p in setup["paths"]]
    return list(batch.fit_images(setup["model"], setup["paths"], out, boxes=boxes, report=out / "report.jsonl",
                                 **options))


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != "report.jsonl"}


def _report(folder):
    return [json.loads(line) for line in (folder / "report.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def serial(setup):
    """The reference: every image fitted in this process, in order."""
    out = setup["root"] / "serial"
    return _fit(setup, out, jobs=1), out


def test_serial_fits_are_accurate_and_a_bad_image_is_recorded(setup, serial):
    outcomes, out = serial
    assert [o.index for o in outcomes] == list(range(41))
    bad = outcomes[-1]
    assert not bad.ok and "zz_bad.jpg" in bad.error
    errors = [normalised_error(o.value["points"][0], setup["truths"][os.path.basename(o.item[0])])
              for o in outcomes[:-1]]
    assert np.median(errors) < 0.03
    assert len(_files(out)) == 80 and not (out / "zz_bad_fit.png").exists()     # the batch went on past it
    report = _report(out)
    assert [r["status"] for r in report] == ["done"] * 40 + ["failed"]
    assert "zz_bad.jpg" in report[-1]["error"] and report[0]["files"] == ["a00.pts", "a00_fit.png"]


def test_pool_gives_the_same_bytes_as_one_process(setup, serial, tmp_path):
    outcomes, out = serial
    pooled = _fit(setup, tmp_path / "pool", jobs=2)
    assert sorted(o.index for o in pooled) == list(range(41))
    assert _files(tmp_path / "pool") == _files(out)
    failed = [r for r in _report(tmp_path / "pool") if r["status"] == "failed"]
    assert len(failed) == 1 and failed[0]["item"] == "zz_bad.jpg"
    # aam eval's fits on a pool: the same points in the order of the images
    paths, boxes = setup["paths"][:6], [setup["boxes"][os.path.basename(p)] for p in setup["paths"][:6]]
    here = batch.fit_boxes(setup["model"], paths, boxes, jobs=1)
    there = batch.fit_boxes(setup["model"], paths, boxes, jobs=2)
    assert all(np.array_equal(a.value["points"], b.value["points"]) for a, b in zip(here, there))


@contextlib.contextmanager
def another_thread():
    """A second thread alive for the block: a pool started in it cannot fork from this process, and its
    workers fork from the pool's server (aam.process_pool.forks_here)."""
    done = threading.Event()
    thread = threading.Thread(target=done.wait)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def test_prepare_runs_once_in_each_worker_of_the_server_before_its_items():
    here = list(batch.map_model(where_run, range(3), {"k": 2}, prepare=stamped))
    assert [o.value for o in here] == [(os.getpid(), os.getpid(), 2 * i) for i in range(3)]
    with another_thread():
        pooled = sorted(batch.map_model(where_run, range(12), {"k": 2}, jobs=2, prepare=stamped))
    assert [o.value[2] for o in pooled] == [2 * i for i in range(12)]
    assert all(o.value[0] == o.value[1] != os.getpid() for o in pooled)      # in the worker, not here
    with pytest.raises(aam.ParameterTypeError, match="prepare"):
        list(batch.map_model(where_run, range(3), {"k": 2}, prepare="fitters"))


@pytest.mark.parametrize("jobs", [1, 2])
def test_one_job_is_one_core_here_as_in_each_worker(jobs):
    """Every item runs with OpenCV's parallel loops on one thread, here (one job) as in a pool's worker,
    and this process's setting is back after the batch."""
    import cv2
    before = cv2.getNumThreads()
    cv2.setNumThreads(2)
    try:
        assert [o.value for o in batch.map_model(opencv_threads, range(4), None, jobs=jobs)] == [1] * 4
        assert cv2.getNumThreads() == 2
    finally:
        cv2.setNumThreads(before)


@pytest.mark.parametrize("jobs", [1, 2])
def test_blas_on_one_thread_here_and_in_the_workers_and_this_environment_kept(jobs):
    """BLAS runs on one thread for every item (a pool's server starts with it so, through its environment);
    this process's environment is as it was."""
    from aam.process_pool import ONE_THREAD_ENVIRONMENT
    before = {k: os.environ.get(k) for k in ONE_THREAD_ENVIRONMENT}
    assert [o.value for o in batch.map_model(blas_threads, range(4), None, jobs=jobs)] == [[1]] * 4
    assert {k: os.environ.get(k) for k in ONE_THREAD_ENVIRONMENT} == before
    if jobs > 1:                               # the environment of the server's workers: its own (the user's if set)
        with another_thread():
            seen = {o.item: o.value for o in batch.map_model(environment, list(ONE_THREAD_ENVIRONMENT), None,
                                                             jobs=jobs)}
        assert seen == (ONE_THREAD_ENVIRONMENT if set(before.values()) == {None} else before)


def test_the_servers_mark_is_neither_here_nor_in_the_workers():
    """The variable that tells a server it was started here (to end at once) is the server's alone:
    this process's environment is without it after the start, and the server takes it out of its own
    before it forks the workers."""
    from aam.process_pool import SERVER_ENVIRONMENT
    with another_thread():
        assert [o.value for o in batch.map_model(environment, [SERVER_ENVIRONMENT] * 2, None, jobs=2)] == [None] * 2
    assert SERVER_ENVIRONMENT not in os.environ


def test_end_at_once_flushes_the_output_and_skips_the_teardown():
    """`aam.pool_server.end_at_once` as an exit handler: what was printed is written, the handlers
    registered before it (the interpreter's teardown) never run."""
    script = ("import atexit, sys\n"
              "from aam.pool_server import end_at_once\n"
              "atexit.register(print, 'the teardown ran')\n"
              "atexit.register(end_at_once)\n"
              "print('printed', end='')\n"
              "sys.exit(3)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert (proc.stdout, proc.returncode) == ("printed", 0), proc.stderr


_FORK_SCRIPT = """
import json, os, threading
from aam import batch
from aam.process_pool import forks_here
from pool_tasks import lineage, stamped
seen = {"forks_here": forks_here()}
unpicklable = {"k": 2, "lock": threading.Lock()}           # reaches a pool's workers only by fork
seen["forked"] = [o.value for o in batch.map_model(lineage, range(6), unpicklable, jobs=2, prepare=stamped,
                                                     progress=True)]
done = threading.Event()
threading.Thread(target=done.wait).start()                 # a second thread: the server's workers
seen["forks_with_a_thread"] = forks_here()
seen["served"] = [o.value for o in batch.map_model(lineage, range(6), {"k": 2}, jobs=2, prepare=stamped)]
try:
    list(batch.map_model(lineage, range(6), unpicklable, jobs=2, prepare=stamped))
except Exception as exc:
    seen["unpicklable"] = [type(exc).__name__, str(exc)]
done.set()
seen["pid"] = os.getpid()
print(json.dumps(seen))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pools fork from their process on Linux")
def test_a_pool_forks_from_a_one_thread_process_with_its_model_as_prepared_there():
    """With BLAS on one thread and no other thread (a progress bar starts none), a pool's workers fork from
    this process: its model prepared here once, never pickled (an unpicklable one works). With a second
    thread alive they fork from the pool's server, each preparing its unpickled copy; an unpicklable
    model is then a clear error."""
    from aam.process_pool import ONE_THREAD_ENVIRONMENT
    proc = subprocess.run([sys.executable, "-c", _FORK_SCRIPT], cwd=os.path.dirname(__file__), capture_output=True,
                          text=True, timeout=120, env={**os.environ, **ONE_THREAD_ENVIRONMENT})
    assert proc.returncode == 0, proc.stderr
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    pid = seen["pid"]
    assert seen["forks_here"] and not seen["forks_with_a_thread"]
    assert all(prepared == parent == pid != worker for prepared, worker, parent in seen["forked"])
    assert all(prepared == worker != pid and parent != pid for prepared, worker, parent in seen["served"])
    kind, message = seen["unpicklable"]
    assert kind == "ParameterTypeError" and "cannot be sent to the workers" in message and "lock" in message


_READY_SCRIPT = """
import json, os, sys
from aam.process_pool import prepare_for_arguments
how = prepare_for_arguments(sys.argv[1:])
print(json.dumps([how, os.environ.get("OPENBLAS_NUM_THREADS"), "numpy" in sys.modules]))
"""


@pytest.mark.parametrize("argv, user, expected", [
    (["fit", "face68", "photos/", "--out", "fits/", "--jobs", "2"], None, ["fork", "1"]),
    (["fit", "face68", "photos/", "--out", "fits/", "--jobs", "2"], "3", ["fork", "3"]),          # the user's kept
    (["track", "face68", "a.mp4", "--out", "t/", "--jobs=0"], None, ["fork", "1"]),
    (["train", "data/", "--out", "m.npz", "--jobs", "2"], None, ["server", None]),
    (["fit", "face68", "photos/", "--out", "fits/"], None, [None, None]),
    (["fit", "face68", "photos/", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:1"], None, [None, None]),
])
@pytest.mark.skipif(not sys.platform.startswith("linux") or (os.cpu_count() or 1) < 2,
                    reason="the command forks its pool on Linux, with several cores")
def test_the_command_readies_itself_for_its_pool_before_numpy(argv, user, expected):
    """`aam fit`/`track` asking for jobs: BLAS to start on one thread in the command (the user's setting
    kept), so that its pool forks from it; `aam train`: the pool's server started; no pool: nothing.
    All before numpy is imported."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS",
                                                            "MKL_NUM_THREADS")}
    if user is not None:
        env["OPENBLAS_NUM_THREADS"] = user
    proc = subprocess.run([sys.executable, "-c", _READY_SCRIPT, *argv], capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    how, blas, numpy_imported = json.loads(proc.stdout.strip().splitlines()[-1])
    assert [how, blas] == expected and not numpy_imported


@pytest.mark.parametrize("deadly", [{5}, {0, 1, 17}])
def test_a_worker_killed_on_the_pool_costs_only_its_item(deadly):
    """A worker that dies (killed, out of memory, a crash in native code) breaks the pool: the items it
    broke it with fail, each once, and every other item of the batch runs, once."""
    outcomes = list(batch.map_model(dies_on, range(24), {"deadly": deadly}, jobs=2))
    assert sorted(o.index for o in outcomes) == list(range(24))
    assert {o.index for o in outcomes if not o.ok} == deadly
    assert all("worker process died" in o.error for o in outcomes if not o.ok)
    assert all(o.value == o.index for o in outcomes if o.ok)


def test_a_pool_whose_workers_all_die_gives_every_item_up():
    outcomes = list(batch.map_model(dies_on, range(30), {"deadly": set(range(30))}, jobs=2))
    assert sorted(o.index for o in outcomes) == list(range(30)) and not any(o.ok for o in outcomes)


def test_shared_bytes_reach_every_worker_of_a_pool():
    """The bytes a pool's workers get as an inherited file (a model's pickle): the same in every worker,
    read by several at once, and in this process; none when empty."""
    from aam.process_pool import SharedBytes, pool_context, sends_files
    context = pool_context(fork=False)
    if not sends_files(context):
        pytest.skip("this platform's pools cannot send file descriptors")
    data = os.urandom(3_000_000)
    shared = SharedBytes(data)
    try:
        with cf.ProcessPoolExecutor(2, mp_context=context, initializer=keep_shared, initargs=(shared,)) as pool:
            digests = set(pool.map(kept_digest, range(6)))
        assert shared.read() == data
    finally:
        shared.close()
    assert digests == {hashlib.sha256(data).hexdigest()}
    empty = SharedBytes(b"")
    assert empty.read() == b""
    empty.close()


def test_shared_bytes_without_memfd_use_an_unlinked_temporary_file(monkeypatch, tmp_path):
    from aam.process_pool import SharedBytes
    monkeypatch.delattr(os, "memfd_create", raising=False)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    monkeypatch.setattr("tempfile.tempdir", None)
    shared = SharedBytes(b"a model's pickle")
    try:
        assert shared.read() == b"a model's pickle" and os.listdir(tmp_path) == []   # nothing left on disk
    finally:
        shared.close()


def test_resume_after_sigkill_completes_the_rest_without_partial_files(setup, serial, tmp_path):
    _, reference = serial
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "aam", "fit", str(setup["root"] / "model.npz"), str(setup["images"]),
            "--boxes", str(setup["root"] / "boxes.json"), "--out", str(out), "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(argv, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None and len(list(out.glob("*_fit.png"))) < 4:
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)                 # the command and its workers, mid-batch
    proc.wait()
    done_before = len(list(out.glob("*_fit.png")))
    assert 4 <= done_before < 40, "the batch was not interrupted mid-way"
    assert main(["fit", str(setup["root"] / "model.npz"), str(setup["images"]), "--boxes",
                 str(setup["root"] / "boxes.json"), "--out", str(out), "--resume", "--quiet"]) == 1   # zz_bad
    assert _files(out) == _files(reference)             # nothing partial or stale left, nothing missing
    statuses = [r["status"] for r in _report(out)]
    assert statuses.count("skipped") >= done_before and statuses.count("failed") == 1
    assert len(statuses) == 41


def _cmdline(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read()
    except OSError:
        return None


def _children(pid):
    """The processes whose parent is `pid` (Linux's /proc)."""
    kids = []
    for name in os.listdir("/proc"):
        try:
            stat = open(f"/proc/{name}/stat").read() if name.isdigit() else ""
        except OSError:
            continue
        if stat and int(stat.rsplit(")", 1)[1].split()[1]) == pid:
            kids.append(int(name))
    return kids


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="finds the pool's workers in /proc")
def test_aam_fit_on_a_pool_completes_when_a_worker_is_killed(setup, serial, tmp_path):
    """`aam fit --jobs 2` with one of its workers (forked from the command) killed mid-batch: every output
    present, as in one process, no item reported twice, only the bad image failed."""
    _, reference = serial
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "aam", "fit", str(setup["root"] / "model.npz"), str(setup["images"]),
            "--boxes", str(setup["root"] / "boxes.json"), "--out", str(out), "--jobs", "2", "--quiet"]
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline, killed = time.monotonic() + 60, None
    while time.monotonic() < deadline and proc.poll() is None and killed is None:
        workers = [w for w in _children(proc.pid) if _cmdline(w) == _cmdline(proc.pid)]
        if workers and len(list(out.glob("*_fit.png"))) >= 4:
            os.kill(workers[0], signal.SIGKILL)                  # the worker process of the command's pool
            killed = workers[0]
        time.sleep(0.005)
    _, stderr = proc.communicate(timeout=120)
    assert killed is not None and len(list(out.glob("*_fit.png"))) > 4, "no worker was killed mid-batch"
    assert proc.returncode == 1, stderr                          # zz_bad, and nothing else
    assert _files(out) == _files(reference)
    report = _report(out)
    assert sorted(r["item"] for r in report) == sorted(os.path.basename(p) for p in setup["paths"])
    assert [r["item"] for r in report if r["status"] == "failed"] == ["zz_bad.jpg"]


def test_track_videos_on_a_pool_as_in_one_process(setup, tmp_path):
    videos = []
    for seed in (0, 1):
        path, _ = aam.synthetic.write_video(tmp_path / f"v{seed}.avi", aam.synthetic.make_video(6, seed=seed))
        videos.append(path)
    (tmp_path / "broken.avi").write_text("not a video")
    videos.append(tmp_path / "broken.avi")
    outcomes = list(batch.track_videos(setup["model"], videos, tmp_path / "t1", jobs=1))
    assert [o.ok for o in outcomes] == [True, True, False] and "broken.avi" in outcomes[2].error
    # the command on a pool: one CSV per video, the broken one reported, exit status 1
    argv = ["track", str(setup["root"] / "model.npz")] + [str(v) for v in videos] + ["--out", str(tmp_path / "t2"),
                                                                                      "--jobs", "2", "--quiet"]
    assert main(argv) == 1
    report = _report(tmp_path / "t2")
    assert [r["status"] for r in report].count("failed") == 1 and len(report) == 3
    for name in ("v0.csv", "v1.csv"):
        rows = (tmp_path / "t1" / name).read_text().splitlines()
        assert len(rows) == 7 and (tmp_path / "t2" / name).read_text().splitlines() == rows
    assert sorted(os.listdir(tmp_path / "t2")) == ["report.jsonl", "v0.csv", "v1.csv"]


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        yield client


def test_dask_cluster_gives_the_pool_outputs(setup, serial, dask_client, tmp_path):
    _, reference = serial
    outcomes = _fit(setup, tmp_path / "dask", client=dask_client)
    assert sorted(o.index for o in outcomes) == list(range(41))
    assert _files(tmp_path / "dask") == _files(reference)
    # aam eval on the cluster (--scheduler ADDRESS) as on one process
    model, test = str(setup["root"] / "model.npz"), str(SYNTHETIC / "test")
    per_image = []
    for where in (["--jobs", "1"], ["--scheduler", dask_client.scheduler.address]):
        js = tmp_path / f"eval{len(per_image)}.json"
        assert main(["eval", model, test, "--json", str(js), "--ced", str(tmp_path / "ced.png"), "--quiet"] + where) == 0
        per_image.append(json.loads(js.read_text())["per_image"])
    assert per_image[0] == per_image[1] and len(per_image[0]) == 20
    # the bundled model's fits sum over bases large enough for BLAS to split them over its threads:
    # every item runs on one BLAS thread, here as on the workers, and gives the same points bit for bit
    face68 = aam.load_model("face68")
    paths, boxes = setup["paths"][:2], [setup["boxes"][os.path.basename(p)] for p in setup["paths"][:2]]
    here = batch.fit_boxes(face68, paths, boxes, jobs=1)
    there = batch.fit_boxes(face68, paths, boxes, client=dask_client)
    assert all(np.array_equal(a.value["points"], b.value["points"]) for a, b in zip(here, there))


def test_training_on_the_cluster_gives_the_model_of_one_process(dask_client, train, tmp_path):
    images, shapes = train.images[:12], train.shapes[:12]
    arrays = []
    for where in ({}, {"client": dask_client}):
        model = aam.AAM.train(images, shapes, start_regression={"n_samples": 2}, **where)
        model.meta["training_seconds"] = 0.0
        model.save(tmp_path / "m.npz")
        with np.load(tmp_path / "m.npz") as f:
            arrays.append({k: f[k] for k in f.files})
    assert sorted(arrays[0]) == sorted(arrays[1])
    assert all(np.array_equal(arrays[0][k], arrays[1][k]) for k in arrays[0])
    one, there = aam.ASM.train(images, shapes), aam.ASM.train(images, shapes, client=dask_client)
    assert all(np.array_equal(a, b) for a, b in zip(one.profile_icovs, there.profile_icovs))


def test_dask_batch_survives_a_killed_worker(setup, serial, dask_client, tmp_path):
    _, reference = serial
    pids = list(dask_client.run(os.getpid).values())
    out, seen, killed = tmp_path / "dask", [], False
    paths = setup["paths"][:24]
    boxes = [[setup["boxes"][os.path.basename(p)]] for p in paths]
    for o in batch.fit_images(setup["model"], paths, out, boxes=boxes, client=dask_client,
                              report=out / "report.jsonl"):
        seen.append(o.index)
        if not killed:
            os.kill(pids[0], signal.SIGKILL)            # a worker dies with items of the batch on it
            killed = True
    assert sorted(seen) == list(range(24))               # every item once
    expected = {name: data for name, data in _files(reference).items() if name[:3] in {os.path.basename(p)[:3]
                                                                                      for p in paths}}
    assert len(expected) == 48 and _files(out) == expected   # every output present, none twice, none partial
    report = _report(out)
    assert sorted(r["item"] for r in report) == [os.path.basename(p) for p in paths]
    assert all(r["status"] == "done" for r in report)
