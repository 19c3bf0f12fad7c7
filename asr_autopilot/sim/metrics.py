"""Tracking metrics of a closed-loop run, as asr-sim prints them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.guidance.trajectory import Path, angle_diff

FloatArray = npt.NDArray[np.float64]

#: The cross-track error below which a run counts as converged (m).
CONVERGED_M = 0.05


@dataclass(frozen=True)
class RunLog:
    """What a closed-loop run recorded, one row per control step."""

    t_s: FloatArray
    """Time of the step (s)."""
    state: FloatArray
    """(N, 5) state x(k) at the step, before the command acts."""
    tau: FloatArray
    """(N, 2) wrench commanded at the step, [F_u N, F_r N m]."""
    reference: FloatArray
    """(N, 5) reference state at t_s."""
    step_time_s: FloatArray
    """Wall time of the whole MPC step (relinearise, update, solve)."""
    constrained: npt.NDArray[np.bool_]
    """A U / dU bound or a soft speed limit shaped the solution."""
    solved: npt.NDArray[np.bool_]
    """The QP solved (else a fallback command was used)."""
    q_weights: FloatArray
    """(N, ny) output weights used at each step."""


def cross_track_m(path: Path, north_m: FloatArray, east_m: FloatArray) -> FloatArray:
    """Signed distance of each position to the nearest point of ``path`` (m, + starboard)."""
    return np.array(
        [
            path.nearest(float(n), float(e)).cross_track_m
            for n, e in zip(north_m, east_m, strict=True)
        ]
    )


def _rms(x: FloatArray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def _max_abs(x: FloatArray) -> float:
    return float(np.max(np.abs(x))) if x.size else float("nan")


def compute_metrics(log: RunLog, path: Path, dt_s: float) -> dict[str, float | int | None]:
    """The metrics table of one run.

    Converged means the first step whose |cross-track error| is below
    :data:`CONVERGED_M`; the ``*_converged`` entries cover the run from there on.
    The heading error is against the reference heading at the same time.
    """
    xte = cross_track_m(path, log.state[:, 0], log.state[:, 1])
    heading_err = np.asarray(angle_diff(log.state[:, 2], log.reference[:, 2]))
    inside = np.flatnonzero(np.abs(xte) < CONVERGED_M)
    k0 = int(inside[0]) if inside.size else None
    outside = np.flatnonzero(np.abs(xte) >= CONVERGED_M)
    settle_s: float | None = None  # from the last entry into the band, if it stays
    if inside.size and not outside.size:
        settle_s = float(log.t_s[0])
    elif inside.size and outside[-1] + 1 < len(log.t_s):
        settle_s = float(log.t_s[outside[-1] + 1])
    after = slice(k0, None) if k0 is not None else slice(0, 0)
    step_us = log.step_time_s * 1e6
    return {
        "steps": len(log.t_s),
        "cross_track_rms_m": _rms(xte),
        "cross_track_max_m": _max_abs(xte),
        "converge_time_s": float(log.t_s[k0]) if k0 is not None else None,
        "settle_time_s": settle_s,
        "cross_track_rms_converged_m": _rms(xte[after]) if k0 is not None else None,
        "cross_track_max_converged_m": _max_abs(xte[after]) if k0 is not None else None,
        "heading_rms_rad": _rms(heading_err),
        "heading_rms_converged_rad": _rms(heading_err[after]) if k0 is not None else None,
        "effort_f_u_rms_n": _rms(log.tau[:, 0]),
        "effort_f_r_rms_n_m": _rms(log.tau[:, 1]),
        "effort_integral_n2_s": float(np.sum(np.square(log.tau)) * dt_s),
        "constrained_steps": int(np.count_nonzero(log.constrained)),
        "solver_failures": int(np.count_nonzero(~log.solved)),
        "step_time_mean_us": float(np.mean(step_us)),
        "step_time_p99_us": float(np.percentile(step_us, 99)),
    }


_LABELS = {
    "steps": ("control steps", "", "{:d}"),
    "cross_track_rms_m": ("cross-track RMS (whole run)", "m", "{:.4f}"),
    "cross_track_max_m": ("cross-track max (whole run)", "m", "{:.4f}"),
    "converge_time_s": (f"time to converge (first < {CONVERGED_M} m)", "s", "{:.2f}"),
    "settle_time_s": (f"settling time (< {CONVERGED_M} m from then on)", "s", "{:.2f}"),
    "cross_track_rms_converged_m": ("cross-track RMS after converging", "m", "{:.4f}"),
    "cross_track_max_converged_m": ("cross-track max after converging", "m", "{:.4f}"),
    "heading_rms_rad": ("heading error RMS (whole run)", "rad", "{:.4f}"),
    "heading_rms_converged_rad": ("heading error RMS after converging", "rad", "{:.4f}"),
    "effort_f_u_rms_n": ("control effort F_u RMS", "N", "{:.3f}"),
    "effort_f_r_rms_n_m": ("control effort F_r RMS", "N m", "{:.3f}"),
    "effort_integral_n2_s": ("control effort integral of |tau|^2", "N^2 s", "{:.2f}"),
    "constrained_steps": ("steps with an active constraint", "", "{:d}"),
    "solver_failures": ("solver failures (fallback used)", "", "{:d}"),
    "step_time_mean_us": ("MPC step time mean", "us", "{:.0f}"),
    "step_time_p99_us": ("MPC step time p99", "us", "{:.0f}"),
}


def format_table(metrics: dict[str, float | int | None], title: str) -> str:
    """The metrics as an aligned text table."""
    width = max(len(label) for label, _, _ in _LABELS.values())
    lines = [title, "-" * (width + 20)]
    for key, (label, unit, fmt) in _LABELS.items():
        value = metrics.get(key)
        text = "never" if value is None else fmt.format(value)
        lines.append(f"{label:<{width}}  {text:>10} {unit}")
    return "\n".join(lines)
