"""Reading the SITL's truth files (``.csv`` or ``.npz``, written by ``sitl.truth``).

The format is shared: the SITL writes it, the figures and the tests read it. It lives
here because the autopilot package (the figures, ``asr-demo``) never imports the SITL.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt


def read_truth(path: str | Path) -> dict[str, npt.NDArray[np.float64]]:
    """Columns of a truth file (.csv or .npz) by name; the units are in the names."""
    path = Path(path)
    if path.suffix.lower() == ".npz":
        with np.load(path) as data:
            return {k: np.asarray(data[k], dtype=np.float64) for k in data.files if k != "units"}
    text = path.read_text(encoding="ascii")
    lines = text.splitlines()
    if text and not text.endswith("\n"):
        lines = lines[:-1]  # a reader may race the writer: only complete lines count
    header = next(line for line in lines if not line.startswith("#"))
    names = header.split(",")
    rows = [ln.split(",") for ln in lines[lines.index(header) + 1 :]]
    values = [[float(v) for v in r] for r in rows if len(r) == len(names)]
    table = np.array(values, dtype=np.float64).reshape(-1, len(names))
    return {name: table[:, i] for i, name in enumerate(names)}
