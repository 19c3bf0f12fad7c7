"""The runs of a sweep: the grid (or the draws) of its axes, each with a stable id and
the settings it flies."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from asr_autopilot.errors import ConfigError
from asr_autopilot.schema import from_table
from asr_autopilot.settings.config import CONTROLLER_TABLES
from asr_autopilot.sweep.spec import (
    MAX_RUNS,
    Draw,
    SweepSpec,
    Value,
    check_value,
)

#: Hex digits of the run id (a SHA-256 prefix: 64 bits).
RUN_ID_CHARS = 16


@dataclass(frozen=True)
class Run:
    """One run of a sweep: its id and its axis values (in the spec's axis order)."""

    run_id: str
    values: dict[str, Value]


@dataclass(frozen=True)
class RunSettings:
    """What one run flies, resolved from its axis values and its variant."""

    scenario: str
    seed: int
    controller: dict[str, dict[str, Value]]
    """Controller table -> key -> value (``{"mpc": {"prediction_horizon": 20}}``)."""
    plant: dict[str, Value]
    """asr-sitl [plant] key -> value (the factors; the current is apart)."""
    current_north_m_s: float
    current_east_m_s: float
    sensors: str | None
    """The SITL's sensor profile (None: the runner's default)."""


def plan(spec: SweepSpec) -> list[Run]:
    """Every run of ``spec``, in a fixed order (the grid's, or the draws' then seeds')."""
    names = list(spec.axes)
    if spec.samples is None:
        lists = [spec.axes[n] for n in names]
        combos = [dict(zip(names, c, strict=True)) for c in _product(lists, spec)]
    else:
        combos = _draws(spec)
    runs = []
    seen: set[str] = set()
    for values in combos:
        _check_overlap(values, spec)
        run = Run(run_id=run_id(spec, values), values=values)
        _check_together(spec, run)
        if run.run_id not in seen:  # two draws of the same list values
            seen.add(run.run_id)
            runs.append(run)
    return runs


def _product(lists: list[list[Value] | Draw], spec: SweepSpec) -> list[tuple[Value, ...]]:
    total = math.prod(len(v) for v in lists if isinstance(v, list))
    if total > MAX_RUNS:
        raise ConfigError(spec.file, "axes", f"{total} runs; at most {MAX_RUNS}")
    return list(itertools.product(*(v for v in lists if isinstance(v, list))))


def _draws(spec: SweepSpec) -> list[dict[str, Value]]:
    """``samples`` draws of every axis but the seed, each crossed with every seed."""
    assert spec.samples is not None
    rng = np.random.default_rng(spec.sampling_seed)
    seeds = spec.axes.get("seed")
    seed_values: list[Value] = seeds if isinstance(seeds, list) else [0]
    if spec.samples * len(seed_values) > MAX_RUNS:
        raise ConfigError(spec.file, "sampling.samples", f"at most {MAX_RUNS} runs")
    out = []
    for _ in range(spec.samples):
        drawn: dict[str, Value] = {}
        for name, axis in spec.axes.items():
            if name == "seed":
                continue
            drawn[name] = _draw_one(axis, rng)
            check_value(name, drawn[name], spec, f"axes.{name}")
        for seed in seed_values:
            values = {n: (seed if n == "seed" else drawn[n]) for n in spec.axes}
            out.append(values)
    return out


def _draw_one(axis: list[Value] | Draw, rng: np.random.Generator) -> Value:
    if isinstance(axis, list):
        return axis[int(rng.integers(len(axis)))]
    if axis.kind == "integers":
        return int(rng.integers(int(axis.lo), int(axis.hi) + 1))
    if axis.kind == "log_uniform":
        return float(math.exp(rng.uniform(math.log(axis.lo), math.log(axis.hi))))
    return float(rng.uniform(axis.lo, axis.hi))


def _check_overlap(values: dict[str, Value], spec: SweepSpec) -> None:
    variant = values.get("variant")
    if not isinstance(variant, str):
        return
    both = sorted(set(spec.variants[variant]) & set(values))
    if both:
        raise ConfigError(
            spec.file, f"variants.{variant}.{both[0]}", "also an axis: set it in one place"
        )


def _check_together(spec: SweepSpec, run: Run) -> None:
    """The run's settings of each table taken together (a horizon below the control
    horizon, say), before anything runs."""
    for table, keys in resolve(spec, run).controller.items():
        try:
            from_table(
                CONTROLLER_TABLES[table], {**spec.base_table(table), **keys}, spec.file, table
            )
        except ConfigError as err:
            together = ", ".join(f"{table}.{k} = {v!r}" for k, v in keys.items())
            raise ConfigError(spec.file, "axes", f"{together} together: {err.problem}") from None


def run_id(spec: SweepSpec, values: dict[str, Value]) -> str:
    """A stable hash of everything a run's result depends on: the runner and its
    files, the simulated time, the offline noise, its axis values and the settings of
    its variant. The same run in a changed spec keeps its id; a changed run gets a new one."""
    variant = values.get("variant")
    document = {
        "runner": spec.runner,
        "files": [spec.controller] if spec.runner == "offline" else [spec.autopilot, spec.sitl],
        "duration_s": spec.duration_s,
        "noise": asdict(spec.noise) if spec.runner == "offline" else None,
        "values": values,
        "variant": spec.variants.get(variant) if isinstance(variant, str) else None,
    }
    text = json.dumps(document, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:RUN_ID_CHARS]


def resolve(spec: SweepSpec, run: Run) -> RunSettings:
    """The settings ``run`` flies: its axes', with its variant's beneath them."""
    merged: dict[str, Any] = {}
    variant = run.values.get("variant")
    if isinstance(variant, str):
        merged.update(spec.variants[variant])
    merged.update(run.values)
    controller: dict[str, dict[str, Value]] = {}
    plant: dict[str, Value] = {}
    for name, value in merged.items():
        if name.startswith("plant."):
            plant[name.removeprefix("plant.")] = value
        elif "." in name:
            table, _, key = name.partition(".")
            controller.setdefault(table, {})[key] = value
    speed = float(merged.get("current_speed_m_s", 0.0))
    direction = math.radians(float(merged.get("current_direction_deg", 0.0)))
    sensors = merged.get("sensors")
    return RunSettings(
        scenario=str(merged["scenario"]),
        seed=int(merged.get("seed", 0)),
        controller=controller,
        plant=plant,
        current_north_m_s=speed * math.cos(direction),
        current_east_m_s=speed * math.sin(direction),
        sensors=sensors if isinstance(sensors, str) else None,
    )
