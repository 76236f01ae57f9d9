"""Reading back the CSV that :func:`~aam.tracking.track_video` writes.

Examples
--------
>>> import tempfile, os
>>> from aam.tracking.runner import csv_header
>>> with tempfile.TemporaryDirectory() as folder:
...     path = os.path.join(folder, "t.csv")
...     with open(path, "w") as f:
...         _ = f.write(",".join(csv_header(2, confidence=True)) + "\\n0,tracking,0.9800,1,2,3,4,0.9,0.1\\n"
...                     "1,lost,,,,,,,\\n")
...     track = read_track_csv(path)
>>> track["states"], track["points"][0].tolist(), track["confidence"][0].tolist()
(['tracking', 'lost'], [[1.0, 2.0], [3.0, 4.0]], [0.9, 0.1])
>>> bool(np.isnan(track["points"][1]).all())
True
"""

from __future__ import annotations

import csv
import io
import os

import numpy as np

from ..errors import ParameterError
from ..files import read_text_file
from ..limits import MAX_TEXT_BYTES
from .runner import csv_header

__all__ = ["read_track_csv"]


def read_track_csv(path: str | os.PathLike) -> dict:
    """Read a :func:`~aam.tracking.track_video` CSV, with or without its confidence column group.

    Returns
    -------
    dict
        ``frames`` (T,) int, ``states`` list of str, ``quality`` (T,) (NaN where empty), ``points``
        (T, N, 2) (NaN where lost or missing) and ``confidence`` (T, N) (NaN where empty), or None
        when the file has no confidence columns.

    Raises
    ------
    ParameterError
        Naming the file and line: not such a CSV (header, column count, numbers).
    """
    name = os.fspath(path)

    def error(message, line=None):
        return ParameterError(f"{name}: {message}" + ("" if line is None else f" (line {line})"))

    text = read_text_file(path, kind="a tracking CSV", error=error, max_bytes=MAX_TEXT_BYTES)
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise error("empty: expected the header frame,state,quality,x0,y0,...")
    head = rows[0]
    n_coords = sum(1 for h in head if h[:1] in ("x", "y") and h[1:].isdigit())
    n_points = n_coords // 2
    with_conf = len(head) == 3 + 3 * n_points and n_points > 0
    if head != csv_header(n_points, with_conf):
        raise error("not a tracking CSV: its header is not frame,state,quality,x0,y0,...[,c0,...]", 1)
    frames, states = [], []
    values = np.full((len(rows) - 1, len(head) - 2), np.nan)
    for i, row in enumerate(rows[1:]):
        if len(row) != len(head):
            raise error(f"{len(row)} columns, the header has {len(head)}", i + 2)
        try:
            frames.append(int(row[0]))
            values[i] = [float(v) if v != "" else np.nan for v in row[2:]]
        except ValueError:
            raise error("expected numbers (or empty) in the frame, quality, coordinate and confidence columns",
                        i + 2) from None
        states.append(row[1])
    points = values[:, 1:1 + 2 * n_points].reshape(-1, n_points, 2)
    confidence = values[:, 1 + 2 * n_points:] if with_conf else None
    return {"frames": np.array(frames, dtype=np.int64), "states": states, "quality": values[:, 0],
            "points": points, "confidence": confidence}
