"""Ground truth of every physics step, written to ``.csv`` or ``.npz``.

CSV is streamed: a comment line with the units, a header of column names, then one
row per physics step, flushed every frame, so the file is complete up to the last
frame even if the process is killed and readable while the simulation runs (tests
read the current truth this way). NPZ is written when the writer closes (normal exit,
SIGINT or SIGTERM): one array per column plus ``units``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import FormatError
from asr_autopilot.io.truth_file import read_truth

__all__ = ["TruthWriter", "read_truth"]


class TruthWriter:
    """Append-only truth log with named columns and units."""

    def __init__(self, path: str | Path, columns: Sequence[tuple[str, str]]) -> None:
        self.path = Path(path)
        self.columns = tuple(columns)
        suffix = self.path.suffix.lower()
        if suffix not in (".csv", ".npz"):
            raise FormatError(f"truth file {self.path}: want a .csv or .npz name")
        self._csv: TextIO | None = None
        self._rows: list[tuple[float, ...]] = []
        if suffix == ".npz":
            # Fail now, not after the whole run: the folder must take the file.
            self._tmp = self.path.with_name(self.path.name + ".tmp.npz")
            self._tmp.open("wb").close()
        if suffix == ".csv":
            self._csv = self.path.open("w", encoding="ascii", newline="\n")
            units = ", ".join(f"{name} [{unit}]" for name, unit in self.columns)
            self._csv.write(f"# asr-sitl ground truth, one row per physics step; {units}\n")
            self._csv.write(",".join(name for name, _ in self.columns) + "\n")
            self._csv.flush()
        self.rows_written = 0

    def write(self, row: Sequence[float]) -> None:
        """Record one physics step."""
        if len(row) != len(self.columns):
            raise FormatError(f"truth row has {len(row)} values for {len(self.columns)} columns")
        if self._csv is not None:
            self._csv.write(",".join(repr(float(v)) for v in row) + "\n")
        else:
            self._rows.append(tuple(map(float, row)))
        self.rows_written += 1

    def flush(self) -> None:
        """Make everything written so far visible to readers (CSV only)."""
        if self._csv is not None:
            self._csv.flush()

    def close(self) -> None:
        """Finish the file; safe to call twice."""
        if self._csv is not None:
            self._csv.close()
            self._csv = None
            return
        if self.path.suffix.lower() == ".npz" and self._rows is not None:
            data = np.array(self._rows, dtype=np.float64).reshape(-1, len(self.columns))
            arrays: dict[str, npt.NDArray[np.generic]] = {
                name: data[:, i] for i, (name, _) in enumerate(self.columns)
            }
            arrays["units"] = np.array([unit for _, unit in self.columns])
            np.savez(self._tmp, **arrays)  # type: ignore[arg-type]
            self._tmp.replace(self.path)
            self._rows = []


def override_figures(
    truth: dict[str, npt.NDArray[np.float64]], t0_s: float, t1_s: float
) -> tuple[float, float]:
    """The RC_CHANNELS_OVERRIDEs the SITL accepted in [t0_s, t1_s] of a truth file's
    columns (:func:`read_truth`; its ``overrides`` column counts them): their rate, Hz,
    and the longest time without one, s, at the physics rate's resolution. (0, inf)
    with fewer than two in the window."""
    t, count = truth["t_s"], truth["overrides"]
    inside = (t >= t0_s) & (t <= t1_s)
    ts, cs = t[inside], count[inside]
    arrivals = ts[1:][np.diff(cs) > 0]
    if arrivals.size < 2:
        return 0.0, math.inf
    rate_hz = float((cs[-1] - cs[0]) / (ts[-1] - ts[0]))
    edges = np.concatenate(([ts[0]], arrivals, [ts[-1]]))
    return rate_hz, float(np.max(np.diff(edges)))
