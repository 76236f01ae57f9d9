"""Many images or videos through one model: in this process, on a process pool, or on a Dask cluster.

:func:`map_model` runs ``task(model, item)`` for every item and yields an
:class:`Outcome` for each as it finishes. The model goes to each worker
once, never with each item: a pool's workers forked from this process
(:func:`aam.process_pool.forks_here`) start with it as it is here, prepared
here first (the batch commands build its fitters); those forked from the
pool's server load it in their initializer (from its file, or from one
pickle of it) and prepare it there, all at once; a Dask client scatters it to
its workers. An item that raises is an outcome with its error, and the batch
goes on. Each item's work depends on the item alone, and runs with BLAS on one thread
(:func:`aam.threads.one_blas_thread`), so the results are the same, bit for
bit, whatever the number of workers, here or on a cluster.

:func:`fit_images` and :func:`track_videos` are the batch commands' work
(``aam fit DIR``, ``aam track VIDEO ...``): every output is written
atomically, `resume` skips the items whose complete output exists (an
image's overlay is written last, a video's CSV replaces its temporary file
once the video is done), and a JSON-lines report records each item: done,
skipped or failed, with its error.

Examples
--------
>>> outcomes = map_model(lambda model, item: model * item, [1, 2, 3], 10)   # in this process
>>> [(o.index, o.value) for o in outcomes]
[(0, 10), (1, 20), (2, 30)]
>>> [o.error for o in map_model(lambda model, item: model / item, [0], 1.0)]
['ZeroDivisionError: float division by zero']
"""

from __future__ import annotations

import concurrent.futures as cf
import functools
import inspect
import json
import os
import pickle
import re
import signal
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, NamedTuple

import cv2
import numpy as np

from .boxes import detected_faces
from .drawing import draw_fit
from .errors import AAMError, FitError, ParameterError, ParameterTypeError, VideoError, one_line
from .files import write_atomic
from .landmarks import write_pts
from .loading import load_model
from .outputs import output_file, output_folder
from .process_pool import SharedBytes, pool_context, sends_files
from .progress import progress as progress_bar
from .threads import one_blas_thread, one_opencv_thread
from .tracking import Tracker, track_video
from .validation import as_bool, as_count, read_image

__all__ = ["Outcome", "map_model", "fit_images", "track_videos", "fit_boxes", "connect", "n_jobs",
           "remove_partial_files"]


class Outcome(NamedTuple):
    """What one item of a batch gave: its position, the item, the task's value, or the error (one line)."""

    index: int
    item: Any
    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def n_jobs(jobs, name: str = "jobs") -> int:
    """`jobs` as a number of worker processes: 0 means one per core (``os.cpu_count()``).

    >>> n_jobs(3), n_jobs(0) == (os.cpu_count() or 1)
    (3, True)
    """
    jobs = as_count(jobs, name, maximum=1024)
    return jobs or os.cpu_count() or 1


def connect(address: str, *, name: str = "--scheduler"):
    """A ``dask.distributed.Client`` of the scheduler at `address` (``tcp://host:port``).

    Raises
    ------
    ParameterError
        Dask is not installed (``pip install aam[distributed]``), or no scheduler answers at `address`.
    """
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError(f"{name} {address}: needs dask.distributed (pip install 'aam[distributed]')") from None
    try:
        return Client(address, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ParameterError(f"{name} {address}: no Dask scheduler answers there ({one_line(exc)})") from None


# ---------------------------------------------------------------------------
# the map

def _describe(exc: BaseException) -> str:
    """An item's error on one line: the library's own message, or the type and message of anything else."""
    if isinstance(exc, (AAMError, OSError)):
        return one_line(exc)
    return f"{type(exc).__name__}: {one_line(exc)}"


def _call(task, model, index, item):
    """``(index, value, None)``, or ``(index, None, error)`` when the task raises; BLAS on one thread."""
    try:
        with one_blas_thread():
            return index, task(model, item), None
    except Exception as exc:                   # one bad item never stops the batch
        return index, None, _describe(exc)


_WORKER_MODEL = None


def _init_worker(how: str, payload, prepare) -> None:
    """A pool worker's start: its one copy of the model, prepared; Ctrl-C is the parent's to handle.
    `how`: ``"inherited"`` (forked from the parent, `payload` the parent's prepared model), ``"file"``
    (`payload` its path) or ``"object"`` (`payload` its pickle, in a :class:`SharedBytes` or bytes)."""
    global _WORKER_MODEL
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    cv2.setNumThreads(1)                       # the pool's parallelism is its processes (same results)
    one_blas_thread()                          # (from here on: never restored, as the server's environment)
    if how == "inherited":
        _WORKER_MODEL = payload
        return
    if how == "file":
        model = load_model(payload)
    else:
        in_file = isinstance(payload, SharedBytes)
        model = pickle.loads(payload.read() if in_file else payload)
        if in_file:
            payload.close()
    _WORKER_MODEL = _prepared(model, prepare)


def _model_here(how, payload, prepare):
    """The model in this process, prepared: loaded from its file (`how` ``"file"``), or the object."""
    return _prepared(load_model(payload) if how == "file" else payload, prepare)


def _prepared(model, prepare):
    """`model` after ``prepare(model)`` (when given), which runs with BLAS on one thread."""
    if prepare is None:
        return model
    with one_blas_thread():
        return prepare(model)


def _call_in_worker(task, index, item):
    return _call(task, _WORKER_MODEL, index, item)


def map_model(task: Callable[[Any, Any], Any], items: Iterable, model, *, jobs=1, client=None,
              prepare: Callable[[Any], Any] | None = None, progress: bool = False, desc: str = "batch",
              unit: str = "item") -> Iterator[Outcome]:
    """Run ``task(model, item)`` for every item; yield an :class:`Outcome` for each as it finishes.

    Parameters
    ----------
    task : callable
        ``task(model, item) -> value``; for a pool or a cluster a module-level function (or a
        ``functools.partial`` of one), and the items and values picklable.
    items : iterable
        Read as the work goes: a pool or a cluster holds :data:`IN_FLIGHT` per worker at once.
    model : aam.AAM, aam.ASM, str or path-like
        The model, or its file (or bundled name), or any object the task takes. A pool's workers
        forked from this process (:func:`aam.process_pool.forks_here`) start with it as it is here
        (loaded here from its file); those forked from the pool's server load the file themselves,
        or get one pickle of the object (which must then be picklable).
    jobs : int
        Worker processes: 1 runs the items here, in order; 0 is one per core. Here as in each worker,
        OpenCV and BLAS run on one thread: one job is one core.
    client : dask.distributed.Client, optional
        Run on this Dask cluster instead (`jobs` is then ignored); the model is scattered to
        every worker once, and an item whose worker dies is run again on another.
    prepare : callable, optional
        ``prepare(model) -> model``, run once with BLAS on one thread before the first item: here,
        when the items run here or the pool's workers fork from here; else in each worker of the
        pool's server, after it has its copy (the workers at once). For a pool a module-level
        function (or a ``functools.partial`` of one). What it builds (a fitter's matrices) is then
        the same in every worker.
    progress : bool
        One tqdm bar over the batch.
    desc, unit : str
        The bar's label and step.

    Yields
    ------
    Outcome
        ``index`` (position in `items`), ``item``, ``value`` (the task's) or ``error`` (one
        line; the task raised, or its worker died).
    """
    jobs = n_jobs(jobs)
    progress = as_bool(progress, "progress")
    if not callable(task):
        raise ParameterTypeError(f"task: expected a callable, got {type(task).__name__}")
    if prepare is not None and not callable(prepare):
        raise ParameterTypeError(f"prepare: expected a callable, got {type(prepare).__name__}")
    try:
        total = len(items)
    except TypeError:                          # a generator: read as the work goes, never all held
        total = None
    if isinstance(model, (str, os.PathLike)):
        how, payload = "file", os.fspath(model)
    else:                                      # a model, or what else the task takes (AAM.train's frames)
        how, payload = "object", model
    pending = {}                               # the items in flight, by index
    numbered = _numbered(items, pending)
    if client is None and jobs > 1 and (total is None or total > 1):
        runs = _on_pool(task, numbered, how, payload, prepare, jobs if total is None else min(jobs, total))
    else:
        model = _model_here(how, payload, prepare)
        runs = _here(task, numbered, model) if client is None else _on_dask(client, task, numbered, model)
    bar = progress_bar(total=total, desc=desc, enabled=progress, unit=unit)
    failed = 0
    try:
        for index, value, error in runs:
            failed += error is not None
            bar.update(1)
            if failed:
                bar.set_postfix(failed=failed, refresh=False)
            yield Outcome(index, pending.pop(index), value, error)
    finally:
        runs.close()
        bar.close()


_DIED = "the worker process died (killed, or out of memory)"

#: Items a pool or a cluster holds at once per worker (sent, running or done and not yet taken): the
#: batch's items are read as the work goes (a generator of images is never all in memory).
IN_FLIGHT = 4


def _numbered(items, pending):
    """``(index, item)`` of each item, each kept in `pending` until its outcome is yielded."""
    for index, item in enumerate(items):
        pending[index] = item
        yield index, item


def _here(task, numbered, model):
    # as in a pool's worker: one job is one core, the batch's parallelism its jobs (and the same results)
    with one_opencv_thread(), one_blas_thread():
        for index, item in numbered:
            yield _call(task, model, index, item)


#: Fresh pools in a row that may break before any outcome (a worker that cannot start) before every item
#: left is given up as died.
BARREN_POOLS = 5


def _on_pool(task, numbered, how, payload, prepare, jobs):
    """The outcomes of the items on a pool of `jobs` workers. A worker that dies (killed, out of memory,
    a crash in native code) breaks the pool: its items in flight then run again on a new pool, one at a
    time, and the item that breaks a pool alone is the one with the error :data:`_DIED`; the others,
    and the rest of the batch, go on. Each pool forks from this process when it can
    (:func:`aam.process_pool.forks_here`, decided as it starts), else from the pool's server."""
    here, shipped = None, None                 # the model prepared here; its pickle for a server's workers

    def new_pool():
        nonlocal here, shipped
        context = pool_context(start=True)
        if context.get_start_method() == "fork":
            if here is None:
                here = _model_here(how, payload, prepare)
            initargs = ("inherited", here, None)
        elif how == "file":
            initargs = (how, payload, prepare)
        else:                                  # the pickle, once, as a file the workers read (where they can)
            if shipped is None:
                pickled = _pickled(payload)
                shipped = SharedBytes(pickled) if sends_files(context) else pickled
            initargs = (how, shipped, prepare)
        return cf.ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_init_worker,
                                      initargs=initargs)

    pool, futures, suspects, items = new_pool(), {}, deque(), iter(numbered)
    gave, barren = False, 0                    # whether this pool gave an outcome; pools in a row that gave none
    try:
        while True:
            lost = []
            while len(futures) < (1 if suspects else IN_FLIGHT * jobs):
                entry = suspects.popleft() if suspects else next(items, None)
                if entry is None:
                    break
                try:
                    futures[pool.submit(_call_in_worker, task, *entry)] = entry
                except cf.process.BrokenProcessPool:
                    lost.append(entry)
                    break
            if not futures and not lost:
                return
            done, _ = cf.wait(futures, return_when=cf.ALL_COMPLETED if lost else cf.FIRST_COMPLETED)
            for future in done:
                entry = futures.pop(future)
                try:
                    outcome = future.result()
                except cf.process.BrokenProcessPool:
                    lost.append(entry)
                    continue
                gave = True
                yield outcome
            if not lost:
                continue
            lost.extend(futures.values())      # the broken pool's other items fail with it too
            futures.clear()
            pool.shutdown(wait=True, cancel_futures=True)
            barren = 0 if gave else barren + 1
            if barren >= BARREN_POOLS:         # no worker lives to give an outcome: every item left is lost
                for index, _ in sorted(lost) + list(suspects) + list(items):
                    yield index, None, _DIED
                return
            if len(lost) == 1:                 # it was alone in flight: it broke the pool
                yield lost[0][0], None, _DIED
            else:                              # each runs again alone
                suspects.extend(sorted(lost))
            pool, gave = new_pool(), False
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        if isinstance(shipped, SharedBytes):
            shipped.close()


def _pickled(model) -> bytes:
    """`model`'s pickle, for the workers of a pool's server."""
    try:
        return pickle.dumps(model)
    except Exception as exc:                   # (pickling raises what the object's own methods raise)
        raise ParameterTypeError(f"model: a {type(model).__name__} cannot be sent to the workers of the pool's "
                                 f"server ({_describe(exc)}); give its file instead, or start the pool from a "
                                 f"process that runs one thread, whose workers fork from it "
                                 f"(aam.process_pool.forks_here)") from None


def _on_dask(client, task, numbered, model):
    try:
        from distributed import as_completed
    except ImportError:
        raise ParameterError("client: needs dask.distributed (pip install 'aam[distributed]')") from None
    shared = client.scatter(model, broadcast=True)
    limit = IN_FLIGHT * max(1, sum(client.nthreads().values()))
    index_of, live, futures = {}, {}, as_completed()
    try:
        for index, item in numbered:
            future = client.submit(_call, task, shared, index, item, pure=False)
            index_of[future.key], live[future.key] = index, future
            futures.add(future)
            while futures.count() >= limit:
                yield _dask_outcome(live.pop(next(futures).key), index_of)
        for future in futures:
            yield _dask_outcome(live.pop(future.key), index_of)
    finally:
        client.cancel(list(live.values()))


def _dask_outcome(future, index_of):
    """A finished Dask future's ``(index, value, error)``, its result then released."""
    try:
        if future.status == "finished":
            return future.result()
        try:                                   # a worker died too often on it, or the task was lost
            error = _describe(future.exception())
        except BaseException as exc:           # cancelled
            error = _describe(exc)
        return index_of[future.key], None, error
    finally:
        future.release()


# ---------------------------------------------------------------------------
# outputs

#: The temporary files `aam.files.write_atomic` fills before it renames them.
_PARTIAL = re.compile(r"\..+\.[0-9a-f]{12}\.tmp\Z")


def remove_partial_files(folder: str | os.PathLike) -> list[str]:
    """Remove the temporary files an interrupted batch left in `folder` (``.NAME.<12 hex>.tmp``, what
    :func:`aam.files.write_atomic` writes before renaming); the names removed.

    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     open(os.path.join(folder, ".a.pts.0123456789ab.tmp"), "w").close()
    ...     open(os.path.join(folder, "a.pts"), "w").close()
    ...     remove_partial_files(folder), sorted(os.listdir(folder))
    (['.a.pts.0123456789ab.tmp'], ['a.pts'])
    """
    removed = []
    for name in sorted(os.listdir(folder)):
        if _PARTIAL.match(name):
            try:
                os.unlink(os.path.join(folder, name))
                removed.append(name)
            except FileNotFoundError:
                pass
    return removed


class _Report:
    """A JSON-lines file, one line per item, flushed as each comes."""

    def __init__(self, path):
        self.file = None if path is None else open(path, "w", encoding="utf-8")

    def write(self, item: str, status: str, **fields) -> None:
        if self.file is not None:
            self.file.write(json.dumps({"item": item, "status": status, **fields}) + "\n")
            self.file.flush()

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


def _run_batch(task, items, names, model, prepare, done, report, *, out, jobs, client, progress, desc, unit):
    """`map_model` over the items not `done`; each outcome (skipped ones too) recorded in `report`."""
    report_file = _Report(report)
    todo = [i for i, name in enumerate(names) if not done(i)]
    try:
        for i in sorted(set(range(len(items))) - set(todo)):
            report_file.write(names[i], "skipped")
            yield Outcome(i, items[i], "skipped")
        for o in map_model(task, [items[i] for i in todo], model, jobs=jobs, client=client, prepare=prepare,
                           progress=progress, desc=desc, unit=unit):
            i = todo[o.index]
            if o.ok:
                report_file.write(names[i], "done", **{k: v for k, v in o.value.items() if k != "points"})
            else:
                report_file.write(names[i], "failed", error=o.error)
            yield o._replace(index=i, item=items[i])
        remove_partial_files(out)          # what a worker killed while writing left (its item was done again)
    finally:
        report_file.close()


def _loaded(model, *, jobs, client):
    """`model` loaded here, once, if it is a file (a bad one is then one clear error, not a broken pool);
    first, the pool's server started if the pool cannot fork from here, so that it imports while this
    process loads."""
    if n_jobs(jobs) > 1 and client is None:
        pool_context(start=True)
    return load_model(model) if isinstance(model, (str, os.PathLike)) else model


def _with_fitters(model, fit_options=None, tracker_options=None):
    """`model` with the fitters of these options built (cached on it): a batch's `prepare`, so that a
    pool's workers build them at once, each on one BLAS thread, all with the same matrices."""
    if tracker_options is not None:
        Tracker(model, **tracker_options)
    else:
        accepted = inspect.signature(model.fitter).parameters
        model.fitter(**{k: v for k, v in fit_options.items() if k in accepted})
    return model


def _unique_stems(paths, what):
    stems = {}
    for path in paths:
        stem = os.path.splitext(os.path.basename(path))[0]
        if stem in stems:
            raise ParameterError(f"{what}: {stems[stem]} and {path} would write the same outputs ({stem}.*)")
        stems[stem] = path
    return list(stems)


# ---------------------------------------------------------------------------
# fitting images

def _fit_one(model, item, *, out, options):
    """Fit every face of one image; write its ``.pts`` files, then (last) its overlay."""
    path, boxes = item
    stem = os.path.splitext(os.path.basename(path))[0]
    if boxes is not None and len(boxes) == 0:
        raise AAMError(f"{path}: no box for this image")
    image = read_image(path)
    if boxes is None:                          # every face the model's detector finds, largest first
        try:
            boxes, kind = detected_faces(model, image)
        except FitError:
            raise AAMError(f"{path}: no face detected (give --box or --boxes)") from None
        names = [f"{stem}_{k}.pts" for k in range(1, len(boxes) + 1)]
    else:
        kind, names = "landmarks", [f"{stem}.pts"]
    results = [model.fit(image, initial_shape=model.shape_from_box(box, kind=kind), **options) for box in boxes]
    overlay = image
    for name, result in zip(names, results):
        write_pts(os.path.join(out, name), result.points)
        overlay = draw_fit(overlay, result, model.contours, label=f"{result.method} {result.status}")  # no time:
        # the overlay, as the points, is the same whatever the load or the number of jobs
    ok, png = cv2.imencode(".png", overlay)
    if not ok:
        raise AAMError(f"{os.path.join(out, stem + '_fit.png')}: OpenCV could not encode the overlay")
    write_atomic(os.path.join(out, stem + "_fit.png"), lambda f: f.write(png.tobytes()))
    return {"files": names + [stem + "_fit.png"], "points": [r.points for r in results],
            "fit_status": [r.status for r in results], "residual": [float(r.residual) for r in results],
            "mahalanobis": [float(r.mahalanobis) for r in results], "time_ms": [float(r.time_ms) for r in results]}


def fit_images(model, paths: Sequence[str | os.PathLike], out: str | os.PathLike, *, boxes=None, jobs=1,
               client=None, resume: bool = False, report: str | os.PathLike | None = None,
               progress: bool = False, **fit_options) -> Iterator[Outcome]:
    """Fit images and write, for each, ``<stem>.pts`` (or ``<stem>_1.pts, <stem>_2.pts, ...`` for the
    detected faces) and then ``<stem>_fit.png`` in `out`; yield an :class:`Outcome` per image.

    Parameters
    ----------
    model : aam.AAM, aam.ASM, str or path-like
        As for :func:`map_model`.
    paths : sequence of path
        The image files (their stems name the outputs, so they must differ).
    out : path
        The output folder (created if missing).
    boxes : sequence, optional
        For each image a list of landmark boxes ``(x, y, w, h)`` to fit (an empty one: the image
        fails, it has no box), or None to fit every face the model's detector finds (the default
        for all).
    jobs, client
        As for :func:`map_model`.
    resume : bool
        Skip the images whose overlay (written last) exists: their outputs are complete.
    report : path, optional
        A JSON-lines file, one line per image: ``{"item", "status": "done" | "skipped" |
        "failed", "files" or "error", ...}``.
    progress : bool
        One progress bar over the batch.
    **fit_options
        For :meth:`model.fit` (``method``, ``prior``, ``n_starts``, ...).

    Yields
    ------
    Outcome
        ``value`` is ``"skipped"``, or a dict of the ``files`` written, the faces' ``points``,
        ``fit_status``, ``residual``, ``mahalanobis`` and ``time_ms``; ``error`` names the image.
    """
    out = output_folder(out, name="out")
    if report is not None:
        output_file(report, name="report")
    paths = [os.fspath(p) for p in paths]
    stems = _unique_stems(paths, "paths")
    if boxes is None:
        boxes = [None] * len(paths)
    elif len(boxes) != len(paths):
        raise ParameterError(f"boxes: {len(boxes)} entries for {len(paths)} images")
    if as_bool(resume, "resume"):
        remove_partial_files(out)
    done = (lambda i: os.path.exists(os.path.join(out, stems[i] + "_fit.png"))) if resume else (lambda i: False)
    items = [(p, None if b is None else [tuple(map(float, x)) for x in b]) for p, b in zip(paths, boxes)]
    task = functools.partial(_fit_one, out=out, options=dict(fit_options))
    model = _loaded(model, jobs=jobs, client=client)
    prepare = functools.partial(_with_fitters, fit_options=dict(fit_options))
    return _run_batch(task, items, [os.path.basename(p) for p in paths], model, prepare, done, report, out=out,
                      jobs=jobs, client=client, progress=progress, desc="fitting", unit="img")


def _fit_box(model, item, *, options):
    path, box = item
    result = model.fit(read_image(path), box=box, keep_history=False, **options)
    return {"points": result.points, "initial_points": result.initial_points, "time_ms": float(result.time_ms)}


def fit_boxes(model, paths: Sequence[str | os.PathLike], boxes: Sequence, *, jobs=1, client=None,
              progress: bool = False, **fit_options) -> list[Outcome]:
    """Fit image ``paths[i]`` from landmark box ``boxes[i]``, for every i; the outcomes in the order of
    `paths` (``value``: the ``points``, ``initial_points`` and ``time_ms``; nothing is written)."""
    if len(boxes) != len(paths):
        raise ParameterError(f"boxes: {len(boxes)} boxes for {len(paths)} images")
    items = [(os.fspath(p), np.asarray(b, dtype=float)) for p, b in zip(paths, boxes)]
    task = functools.partial(_fit_box, options=dict(fit_options))
    model = _loaded(model, jobs=jobs, client=client)
    prepare = functools.partial(_with_fitters, fit_options=dict(fit_options))
    return sorted(map_model(task, items, model, jobs=jobs, client=client, prepare=prepare, progress=progress,
                            desc="evaluating", unit="img"))


# ---------------------------------------------------------------------------
# tracking videos

def _track_one(model, item, *, out, options, confidence=False):
    """Track one video into ``<stem>.csv``: written to a temporary file, renamed once the video is done."""
    video, csv = item
    partial = os.path.join(out, f".{os.path.basename(csv)}.{os.urandom(6).hex()}.tmp")
    try:
        summary = track_video(model, video, out_csv=partial, progress=False, confidence=confidence, **options)
        os.replace(partial, csv)
    finally:
        if os.path.exists(partial):
            os.unlink(partial)
    if summary["ended_early"]:
        raise VideoError(f"{video}: the video ended after {summary['frames']} of the {summary['expected_frames']} "
                         f"frames its header declares (a truncated or damaged file); {csv} holds those frames")
    keep = ("frames", "tracking", "uncertain", "reacquired", "lost", "missing", "fps", "fps_tracking")
    return {"files": [os.path.basename(csv)], **{k: summary[k] for k in keep}}


def track_videos(model, videos: Sequence[str | os.PathLike], out: str | os.PathLike, *, jobs=1, client=None,
                 resume: bool = False, report: str | os.PathLike | None = None, progress: bool = False,
                 confidence: bool = False, **tracker_options) -> Iterator[Outcome]:
    """Track a face through each video (:func:`aam.track_video`) into ``<stem>.csv`` in `out`; yield an
    :class:`Outcome` per video.

    A video's CSV appears only once the video is done (a temporary file fills meanwhile), so
    `resume` skips the videos whose CSV exists. A video that ends before the frame count its
    header declares is reported failed (its CSV holds the frames it had). `confidence` adds each
    point's confidence to the CSVs (as :func:`aam.track_video`). Other parameters as
    :func:`fit_images`; ``value`` holds the ``files`` and the frame counts of
    :func:`aam.track_video`.
    """
    out = output_folder(out, name="out")
    if report is not None:
        output_file(report, name="report")
    videos = [os.fspath(v) for v in videos]
    stems = _unique_stems(videos, "videos")
    if as_bool(resume, "resume"):
        remove_partial_files(out)
    csvs = [os.path.join(out, stem + ".csv") for stem in stems]
    done = (lambda i: os.path.exists(csvs[i])) if resume else (lambda i: False)
    task = functools.partial(_track_one, out=out, options=dict(tracker_options),
                             confidence=as_bool(confidence, "confidence"))
    model = _loaded(model, jobs=jobs, client=client)
    prepare = functools.partial(_with_fitters, tracker_options=dict(tracker_options))
    return _run_batch(task, list(zip(videos, csvs)), videos, model, prepare, done, report, out=out, jobs=jobs,
                      client=client, progress=progress, desc="tracking", unit="video")
