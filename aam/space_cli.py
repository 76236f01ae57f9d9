"""``aam morph``, ``aam edit``, ``aam direction``: moving fitted faces in the model's space.

- ``aam morph MODEL A.jpg B.jpg --out DIR [--frames N]``: fits both faces (``--box-a`` / ``--box-b``,
  or the model's detector) and writes the frames of the straight line between them
  (``frame_000.png`` ...), a strip of them side by side (``strip.png``) and, with ``--video``, a video.
- ``aam edit MODEL IMAGE --mode 1=+2 | --texture-mode 1=+1 | --attribute FILE=+1 --out edited.png``:
  fits the face and renders the edit into the photo (the edits add up; ``--geometry-only`` moves the
  photo's pixels without repainting them).
- ``aam direction MODEL FOLDER --labels LABELS.json --out smile.json``: learns an attribute direction
  from a landmarked folder and a label per image (``{"name": number or class, ...}``).

Hook it into ``aam`` with ``space_cli.add_parsers(sub)``.

Examples
--------
>>> import argparse
>>> parser = argparse.ArgumentParser(prog="aam")
>>> add_parsers(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["edit", "face68", "photo.jpg", "--mode", "1=+2", "--out", "edited.png"])
>>> args.func is cmd_edit, args.mode
(True, ['1=+2'])
"""

from __future__ import annotations

import argparse
import os

import cv2
import numpy as np

from .boxes import check_box, detected_faces
from .errors import AAMError, FitError, ParameterError
from .landmarks import load_dataset
from .files import check_path
from .jsonfile import read_json_file
from .loading import load_model
from .outputs import output_file, output_folder
from .space import edit_photo, face_point, into_canvas, learn_direction, load_direction, mode_direction
from .space.directions import parse_mode_edit, parse_step
from .space.morph import morph_frames
from .space.render import RING
from .validation import read_image
from .video import CODECS, VideoWriter

__all__ = ["add_parsers", "cmd_morph", "cmd_edit", "cmd_direction", "fit_face"]

MAX_FRAMES = 1000


def _box(text):
    try:
        return check_box([float(v) for v in text.split(",")], "box")
    except (AAMError, ValueError) as exc:
        raise argparse.ArgumentTypeError(f"expected x,y,w,h (finite, positive w and h), got {text!r} ({exc})") from None


def _frames(text):
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 2 <= n <= MAX_FRAMES:
        raise argparse.ArgumentTypeError(f"expected an integer 2 .. {MAX_FRAMES}, got {text!r}")
    return n


def _positive(high):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            value = -1.0
        if not 0 < value <= high:
            raise argparse.ArgumentTypeError(f"expected a number in (0, {high}], got {text!r}")
        return value
    return parse


_ring = _positive(10.0)


def fit_face(model, image: np.ndarray, box=None, path: str = "image") -> np.ndarray:
    """The landmarks of the face in `image`: fitted from `box` (a landmark box) or, without one, from
    the largest face the model's detector finds, as ``aam fit`` does.

    Raises
    ------
    AAMError
        Naming `path` when no face is detected.
    """
    if box is not None:
        start = model.shape_from_box(box, kind="landmarks")
    else:
        try:
            faces, kind = detected_faces(model, image)
        except FitError:
            raise AAMError(f"{path}: no face detected (give a box)") from None
        start = model.shape_from_box(faces[0], kind=kind)
    return model.fit(image, initial_shape=start).points


def _write_image(path, image):
    if not cv2.imwrite(os.fspath(path), image):
        raise AAMError(f"{path}: OpenCV could not write the image")


def cmd_morph(args: argparse.Namespace) -> int:
    out = output_folder(args.out, name="--out")
    if args.video:
        output_file(args.video, name="--video", extensions=tuple(CODECS))
    model = load_model(args.model)
    image_a, image_b = read_image(args.image_a), read_image(args.image_b)
    if image_a.ndim != image_b.ndim:
        image_a, image_b = (cv2.cvtColor(im, cv2.COLOR_GRAY2BGR) if im.ndim == 2 else im for im in (image_a, image_b))
    points_a = fit_face(model, image_a, args.box_a, args.image_a)
    points_b = fit_face(model, image_b, args.box_b, args.image_b)
    height, width = image_a.shape[:2]
    image_b, points_b = into_canvas(image_b, points_b, (width, height))
    start, end = face_point(model, points_a, image_a), face_point(model, points_b, image_b)
    ts = np.linspace(0.0, 1.0, args.frames)
    frames = morph_frames(model, image_a, start, image_b, end, ts, ring=args.ring)
    for i, frame in enumerate(frames):
        _write_image(os.path.join(out, f"frame_{i:03d}.png"), frame)
    thumbs = [cv2.resize(f, (max(1, round(f.shape[1] * 240 / f.shape[0])), 240), interpolation=cv2.INTER_AREA)
              for f in frames[:: max(1, len(frames) // 8)]]
    _write_image(os.path.join(out, "strip.png"), np.hstack(thumbs))
    if args.video:
        with VideoWriter(args.video, fps=args.fps) as writer:
            for frame in frames + frames[::-1]:
                writer.write(frame)
    print(f"{len(frames)} frames, strip.png{' and ' + args.video if args.video else ''} written to {out}")
    return 0


def _steps(values, parse):
    return [parse(v) for v in values or []]


def cmd_edit(args: argparse.Namespace) -> int:
    shape_edits = _steps(args.mode, parse_mode_edit)             # checked before any work
    texture_edits = _steps(args.texture_mode, parse_mode_edit)
    attribute_edits = _steps(args.attribute, parse_step)
    if not (shape_edits or texture_edits or attribute_edits):
        raise ParameterError("aam edit: give at least one --mode, --texture-mode or --attribute edit")
    output_file(args.out, name="--out")
    model = load_model(args.model)
    directions = [(load_direction(path), k) for path, k in attribute_edits]
    image = read_image(args.image)
    points = fit_face(model, image, args.box, args.image)
    face = face_point(model, points, image)
    c, b = face.c.copy(), face.b.copy()
    for mode, k in shape_edits:
        c, b = mode_direction(model, mode).apply(c, b, k)
    for mode, k in texture_edits:
        c, b = mode_direction(model, mode, space="texture").apply(c, b, k)
    for direction, k in directions:
        c, b = direction.apply(c, b, k)
    edited, new_points = edit_photo(model, image, face, c=c, b=b, ring=args.ring, appearance=not args.geometry_only)
    _write_image(args.out, edited)
    moved = float(np.max(np.linalg.norm(new_points - points, axis=1)))
    print(f"{args.image}: edited (landmarks moved up to {moved:.1f} px), written to {args.out}")
    return 0


def cmd_direction(args: argparse.Namespace) -> int:
    output_file(args.out, name="--out")
    labels_path = check_path(args.labels, "--labels")

    def error(message, line=None):
        return ParameterError(f"{labels_path}{f', line {line}' if line else ''}: {message}")

    labels = read_json_file(labels_path, kind="a labels file", error=error)
    if not isinstance(labels, dict) or not labels:
        raise error('expected a JSON object of image name: label ({"01-1m": 0, "01-2m": 1, ...})')
    model = load_model(args.model)
    data = load_dataset(args.folder)
    if data.n_points != model.n_points:
        raise ParameterError(f"{args.folder}: landmarks of {data.n_points} points, the model has {model.n_points}")
    rows, values = [], []
    for i, (name, path) in enumerate(zip(data.names, data.image_paths)):
        key = name if name in labels else os.path.basename(path)
        if key not in labels:
            continue
        face = face_point(model, data.shapes[i], data.image(i) if args.space == "joint" else None)
        rows.append(np.concatenate([face.c, face.b]) if args.space == "joint" else face.c)
        values.append(labels[key])
    if len(rows) < 2:
        raise ParameterError(f"{labels_path}: labels for {len(rows)} of the {len(data)} images of {args.folder}; "
                             f"at least 2 needed")
    if args.positive is not None:               # a class named on the command line: compare as text
        values = [str(v) for v in values]
    direction = learn_direction(np.array(rows), values, space=args.space, n_shape=model.shape_model.n_modes,
                                positive=args.positive, name=args.name or os.path.splitext(os.path.basename(args.out))[0])
    direction.save(args.out)
    print(f"{direction.space} direction from {len(rows)} labelled faces: |d| = {np.linalg.norm(direction.vector):.2f} "
          f"sigma per step, written to {args.out}")
    return 0


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    """Add ``morph``, ``edit`` and ``direction`` to the ``aam`` command's subparsers."""
    model_help = "a model file (.npz) or a bundled model's name (face68)"
    p = subparsers.add_parser("morph", help="the morph between two fitted faces: frames, a strip, a video")
    p.add_argument("model", help=model_help)
    p.add_argument("image_a")
    p.add_argument("image_b")
    p.add_argument("--out", required=True, help="folder for frame_NNN.png and strip.png")
    p.add_argument("--frames", type=_frames, default=9, help="frames from A to B, both included (default 9)")
    p.add_argument("--box-a", type=_box, help="face box x,y,w,h in A (default: detector)")
    p.add_argument("--box-b", type=_box, help="face box x,y,w,h in B (default: detector)")
    p.add_argument("--ring", type=_ring, default=RING, help="width of the ring the warp fades out in")
    p.add_argument("--video", help="also write the morph there and back as a video (.mp4, .avi, ...)")
    p.add_argument("--fps", type=_positive(240.0), default=8.0, help="frame rate of the video")
    p.set_defaults(func=cmd_morph)

    p = subparsers.add_parser("edit", help="edit a fitted face along modes or attribute directions")
    p.add_argument("model", help=model_help)
    p.add_argument("image")
    p.add_argument("--mode", action="append", metavar="MODE=STEPS", help="shape mode (from 1) and sigmas, e.g. 1=+2")
    p.add_argument("--texture-mode", action="append", metavar="MODE=STEPS", help="texture mode and sigmas")
    p.add_argument("--attribute", action="append", metavar="FILE=STEPS",
                   help="a direction file (aam direction) and steps, e.g. smile.json=+1")
    p.add_argument("--box", type=_box, help="face box x,y,w,h (default: detector)")
    p.add_argument("--ring", type=_ring, default=RING, help="width of the ring the warp fades out in")
    p.add_argument("--geometry-only", action="store_true", help="move the photo's pixels, do not repaint them")
    p.add_argument("--out", required=True, help="the edited image")
    p.set_defaults(func=cmd_edit)

    p = subparsers.add_parser("direction", help="learn an attribute direction from a labelled landmarked folder")
    p.add_argument("model", help=model_help)
    p.add_argument("folder", help="images with landmark files")
    p.add_argument("--labels", required=True, help='JSON object {"image name": number or class, ...}')
    p.add_argument("--space", choices=("shape", "joint"), default="shape",
                   help="shape coordinates, or shape and texture ones")
    p.add_argument("--positive", help="for class labels: the class the direction points to")
    p.add_argument("--name", help="the direction's name (default: the file's)")
    p.add_argument("--out", required=True, help="the direction file to write (.json)")
    p.set_defaults(func=cmd_direction)
