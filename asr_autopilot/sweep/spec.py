"""A sweep's specification (``SPEC.toml``): the runner, the axes and their values, and
what to compare; every key and value checked before anything runs.

::

    runner = "offline"            # asr-sim's closed loop; "sitl": asr-sitl + asr-autopilot
    timeout_s = 300               # wall seconds a run may take before it is killed
    [axes]
    scenario = ["line-y3", "rectangle", "missions/square.plan"]
    seed = {from = 1, to = 20}
    current_speed_m_s = [0.0, 0.1]
    variant = ["fixed", "adaptive"]
    "mpc.prediction_horizon" = [10, 20]
    [variants.fixed]
    "adaptive.enabled" = false
    [variants.adaptive]
    "adaptive.enabled" = true
    [compare]
    axis = "variant"
    baseline = "fixed"

An axis is a list of values (a grid crosses them all), ``{from = A, to = B}`` (the
integers A to B), or, with ``[sampling] samples = N``, ``{uniform = [LO, HI]}``,
``{log_uniform = [LO, HI]}`` or ``{integers = [LO, HI]}`` drawn N times (lists are then
drawn from too; seeds are always crossed, so every draw is flown on every seed). The
errors name the spec file and the key, as the config loaders do.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from asr_autopilot.errors import ConfigError
from asr_autopilot.gcs.mission_files import MissionFileError
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES
from asr_autopilot.schema import check_integer, check_number, from_table, is_number, to_table
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import CONTROLLER_TABLES, ControllerConfig, load_controller
from asr_autopilot.settings.files import check_keys, read_toml
from asr_autopilot.settings.locate import find_config
from asr_autopilot.settings.sensor_profile import SHIPPED_PROFILES
from asr_autopilot.sweep.columns import (
    MAIN_METRIC,
    METRIC_NAMES,
    Comparison,
    fixed_columns,
    value_text,
)
from asr_autopilot.vehicle.plant import PlantSettings

RUNNERS = ("offline", "sitl")

#: asr-sitl's [plant] keys a sweep may set (sitl/settings.py PlantSettings); the offline
#: plant simulates the first three (the factors on the model) and the current.
PLANT_KEYS = (
    "mass_factor",
    "inertia_factor",
    "damping_factor",
    "thruster_lag_s",
    "reverse_thrust_factor",
    "sway_coupling",
)
OFFLINE_PLANT_KEYS = PLANT_KEYS[:3]
#: Axes that are not settings of a file.
SPECIAL_AXES = (
    "scenario",
    "seed",
    "variant",
    "current_speed_m_s",
    "current_direction_deg",
    "sensors",
)
MAX_RUNS = 100_000

Value = str | int | float | bool | list[float] | list[int]


@dataclass(frozen=True)
class Draw:
    """A sampled axis: ``kind`` is uniform, log_uniform or integers, over [lo, hi]."""

    kind: str
    lo: float
    hi: float


@dataclass(frozen=True)
class OfflineNoise:
    """What a seed changes in an offline run (the SITL has its own sensor models)."""

    initial_offset_sigma_m: float = 0.1
    """1-sigma of the start position's offset from the scenario's, north and east (m)."""
    initial_heading_sigma_rad: float = 0.05
    """1-sigma of the start heading's offset (rad)."""
    position_noise_m: float = 0.02
    """1-sigma of the noise on the position the controller is given, each axis (m)."""
    heading_noise_rad: float = 0.01
    """1-sigma of the noise on the heading the controller is given (rad)."""


SEARCHES = ("random", "tpe")
#: Diagonal entries of Q (x, y, psi, u, r) and of R (F_u, F_r) a tune searches.
N_Q, N_R = 5, 2


@dataclass(frozen=True)
class TuneSettings:
    """``[tune]``: the search of ``asr-sweep tune`` for the best fixed Q and R."""

    trials: int
    """Candidates tried besides the spec's own setting (trial 0)."""
    seed: int
    search: str
    """random (log-uniform draws) or tpe (Optuna's TPE sampler, the tune extra)."""
    q_ranges: tuple[tuple[float, float], ...] | None
    """Each diagonal entry of Q drawn log-uniformly in its [lo, hi] (five pairs); None:
    Q held at the spec's own (``q_weights = "fixed"``)."""
    r_ranges: tuple[tuple[float, float], ...] | None
    """The same for R (two pairs); None: R held at the spec's own."""


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep specification."""

    path: Path
    name: str
    runner: str
    axes: dict[str, list[Value] | Draw]
    """Axis -> values, or a draw when sampling; in the file's order."""
    variants: dict[str, dict[str, Value]] = field(default_factory=dict)
    samples: int | None = None
    sampling_seed: int = 0
    comparison: Comparison | None = None
    metric: str = MAIN_METRIC
    timeout_s: float = 600.0
    duration_s: float | None = None
    """Simulated seconds of an offline run (default: the scenario's own)."""
    controller: str = "asr.toml"
    """Offline: the controller file the settings apply to (the search order's name)."""
    autopilot: str = "autopilot.toml"
    """SITL: the autopilot file the settings apply to."""
    sitl: str = "sitl.toml"
    """SITL: the simulated robot's file the plant settings apply to."""
    noise: OfflineNoise = OfflineNoise()
    tune: TuneSettings | None = None
    base: ControllerConfig | None = None
    """The controller the runs start from (the offline controller file, or the autopilot
    file's controller with its [mpc]): settings are checked against it (set by
    :func:`load_spec`)."""

    def base_table(self, table: str) -> dict[str, Any]:
        """One table of :attr:`base` as a plain dict (``mpc``, ``adaptive``, ...)."""
        assert self.base is not None, "load_spec sets it"
        table_dict: dict[str, Any] = to_table(getattr(self.base, table))
        return table_dict

    @property
    def file(self) -> str:
        return str(self.path)

    def scenario_path(self, name: str) -> Path | None:
        """The mission file a scenario value names (relative to the spec), or None for
        one of the paper's cases."""
        if name in SCENARIO_NAMES:
            return None
        path = Path(name)
        return path if path.is_absolute() else self.path.parent / path


_TOP_KEYS = {
    "name",
    "runner",
    "axes",
    "variants",
    "sampling",
    "compare",
    "metric",
    "timeout_s",
    "duration_s",
    "controller",
    "autopilot",
    "sitl",
    "offline",
    "tune",
}


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep specification; a ConfigError names the file and the key."""
    path = Path(path)
    file = str(path)
    doc = read_toml(path)
    check_keys(doc, _TOP_KEYS, file)
    runner = doc.get("runner")
    if runner not in RUNNERS:
        raise ConfigError(file, "runner", f"want one of {', '.join(RUNNERS)}, got {runner!r}")
    spec = SweepSpec(
        path=path,
        name=_text(doc.get("name", path.stem), file, "name"),
        runner=runner,
        axes={},
        metric=_metric(doc.get("metric", MAIN_METRIC), file, "metric"),
        timeout_s=_positive(doc.get("timeout_s", 600.0), file, "timeout_s", 86400.0),
        duration_s=(
            None
            if "duration_s" not in doc
            else _positive(doc["duration_s"], file, "duration_s", 86400.0)
        ),
        controller=_text(doc.get("controller", "asr.toml"), file, "controller"),
        autopilot=_text(doc.get("autopilot", "autopilot.toml"), file, "autopilot"),
        sitl=_text(doc.get("sitl", "sitl.toml"), file, "sitl"),
        noise=from_table(OfflineNoise, _table(doc, "offline", file), file, "offline")
        if "offline" in doc
        else OfflineNoise(),
    )
    spec = replace(spec, base=_base_controller(spec))
    if "offline" in doc and runner != "offline":
        raise ConfigError(file, "offline", "only the offline runner takes this table")
    sampling = _table(doc, "sampling", file)
    check_keys(sampling, {"samples", "seed"}, file, "sampling.")
    samples = None
    if "samples" in sampling:
        samples = _integer(sampling["samples"], file, "sampling.samples", 1, MAX_RUNS)
    spec = replace(
        spec,
        samples=samples,
        sampling_seed=_integer(sampling.get("seed", 0), file, "sampling.seed", 0, 2**63 - 1),
    )
    variants = _variants(_table(doc, "variants", file), spec)
    spec = replace(spec, variants=variants)
    axes = _table(doc, "axes", file)
    if not axes:
        raise ConfigError(file, "axes", "want at least one axis")
    spec = replace(spec, axes={name: _axis(name, raw, spec) for name, raw in axes.items()})
    if "scenario" not in spec.axes:
        raise ConfigError(file, "axes.scenario", "every sweep needs its scenarios")
    spec = replace(spec, comparison=_comparison(_table(doc, "compare", file), spec))
    if "tune" in doc:
        spec = replace(spec, tune=_tune(_table(doc, "tune", file), spec))
    return spec


def _tune(raw: Mapping[str, Any], spec: SweepSpec) -> TuneSettings:
    file = spec.file
    check_keys(raw, {"trials", "seed", "search", "q_weights", "r_weights"}, file, "tune.")
    for taken in ("mpc.q_weights", "mpc.r_weights"):
        if taken in spec.axes or any(taken in v for v in spec.variants.values()):
            raise ConfigError(file, taken, "asr-sweep tune searches it: not an axis or variant")
    search = raw.get("search", "random")
    if search not in SEARCHES:
        raise ConfigError(file, "tune.search", f"want one of {', '.join(SEARCHES)}")
    q_ranges = _log_ranges(raw.get("q_weights", {"log_uniform": [0.1, 100.0]}), file, "q", N_Q)
    r_ranges = _log_ranges(raw.get("r_weights", {"log_uniform": [0.01, 100.0]}), file, "r", N_R)
    if q_ranges is None and r_ranges is None:
        raise ConfigError(file, "tune.q_weights", 'Q and R both "fixed": nothing to search')
    return TuneSettings(
        trials=_integer(raw.get("trials", 20), file, "tune.trials", 1, 10_000),
        seed=_integer(raw.get("seed", 0), file, "tune.seed", 0, 2**63 - 1),
        search=search,
        q_ranges=q_ranges,
        r_ranges=r_ranges,
    )


#: The largest weight a tune may draw.
WEIGHT_MAX = 1e6


def _log_ranges(raw: Any, file: str, which: str, n: int) -> tuple[tuple[float, float], ...] | None:
    """``{log_uniform = [LO, HI]}`` (every entry), ``{log_uniform = [[LO, HI], ...]}`` (one
    pair per entry) or ``"fixed"`` (None: the spec's own weights)."""
    key = f"tune.{which}_weights"
    if raw == "fixed":
        return None
    want = (
        f"want {{log_uniform = [LO, HI]}}, {{log_uniform = [[LO, HI], ...]}} with {n} pairs, "
        f'or "fixed", with 0 < LO <= HI <= {WEIGHT_MAX:g}, got {raw!r}'
    )
    bounds = raw.get("log_uniform") if isinstance(raw, Mapping) and len(raw) == 1 else None
    if not isinstance(bounds, list):
        raise ConfigError(file, key, want)
    pairs = bounds if bounds and all(isinstance(b, list) for b in bounds) else [bounds] * n
    if len(pairs) != n or not all(_is_log_range(p) for p in pairs):
        raise ConfigError(file, key, want)
    return tuple((float(lo), float(hi)) for lo, hi in pairs)


def _is_log_range(pair: Any) -> bool:
    return (
        isinstance(pair, list)
        and len(pair) == 2
        and all(is_number(b) for b in pair)
        and 0.0 < pair[0] <= pair[1] <= WEIGHT_MAX
    )


def _base_controller(spec: SweepSpec) -> ControllerConfig:
    beside = spec.path.parent
    if spec.runner == "offline":
        base = load_controller(
            find_config(spec.controller, beside=beside, referrer=(spec.file, "controller"))
        )
    else:
        autopilot = find_config(spec.autopilot, beside=beside, referrer=(spec.file, "autopilot"))
        base = load_autopilot(autopilot).controller
    return base


def _axis(name: str, raw: Any, spec: SweepSpec) -> list[Value] | Draw:
    key = f"axes.{name}"
    file = spec.file
    if name in fixed_columns() or name == "run_id":
        raise ConfigError(file, key, "this name is a column of the results table")
    if isinstance(raw, Mapping):
        if set(raw) == {"from", "to"}:
            lo = _integer(raw["from"], file, f"{key}.from", -(2**31), 2**31 - 1)
            hi = _integer(raw["to"], file, f"{key}.to", lo, lo + MAX_RUNS)
            values: list[Value] = list(range(lo, hi + 1))
        else:
            return _draw(name, raw, spec)
    elif isinstance(raw, list):
        values = list(raw)
    else:
        raise ConfigError(file, key, f"want a list of values or a range table, got {raw!r}")
    if not values:
        raise ConfigError(file, key, "want at least one value")
    for i, value in enumerate(values):
        check_value(name, value, spec, f"{key}[{i}]")
    texts = [repr(v) for v in values]
    if len(set(texts)) != len(texts):
        raise ConfigError(file, key, "a value appears twice")
    return values


def _draw(name: str, raw: Mapping[str, Any], spec: SweepSpec) -> Draw:
    key = f"axes.{name}"
    file = spec.file
    kinds = ("uniform", "log_uniform", "integers")
    if len(raw) != 1 or next(iter(raw)) not in kinds:
        forms = ", ".join(f"{{{k} = [LO, HI]}}" for k in kinds)
        raise ConfigError(file, key, "a range table is {from = A, to = B} or one of " + forms)
    kind, bounds = next(iter(raw.items()))
    if spec.samples is None:
        raise ConfigError(file, key, f"a {kind} draw needs [sampling] samples = N")
    if name in ("seed", "scenario", "variant", "sensors"):
        raise ConfigError(file, key, "this axis takes a list of values, not a draw")
    ok = (
        isinstance(bounds, list)
        and len(bounds) == 2
        and all(is_number(b) for b in bounds)
        and bounds[0] <= bounds[1]
        and (kind != "log_uniform" or bounds[0] > 0)
        and (kind != "integers" or all(isinstance(b, int) for b in bounds))
    )
    if not ok:
        raise ConfigError(file, key, f"{kind} wants [LO, HI] with LO <= HI, got {bounds!r}")
    lo, hi = float(bounds[0]), float(bounds[1])
    for bound, where in ((lo, "lo"), (hi, "hi")):
        value: Value = int(bound) if kind == "integers" else bound
        check_value(name, value, spec, f"{key}.{kind} {where}")
    return Draw(kind, lo, hi)


def check_value(name: str, value: Any, spec: SweepSpec, key: str) -> None:
    """Refuse ``value`` for axis ``name`` (a ConfigError naming ``key``) unless a run
    can fly it: a scenario that exists, a setting within its range, ..."""
    file = spec.file
    if name == "scenario":
        _check_scenario(value, spec, key)
    elif name == "seed":
        _integer(value, file, key, 0, 2**31 - 1)
    elif name == "variant":
        if value not in spec.variants:
            known = ", ".join(spec.variants) or "none: add [variants.NAME] tables"
            raise ConfigError(file, key, f"unknown variant {value!r}; variants: {known}")
    elif name == "current_speed_m_s":
        _number(value, file, key, 0.0, 5.0)
    elif name == "current_direction_deg":
        _number(value, file, key, -360.0, 360.0)
    elif name == "sensors":
        if spec.runner != "sitl":
            raise ConfigError(file, key, "the sensor profile is the sitl runner's axis")
        if value not in SHIPPED_PROFILES:
            raise ConfigError(
                file, key, f"unknown profile {value!r}; profiles: {', '.join(SHIPPED_PROFILES)}"
            )
    elif name.startswith("plant."):
        check_plant(name.removeprefix("plant."), value, spec, key)
    else:
        check_setting(name, value, spec, key)


def _check_scenario(value: Any, spec: SweepSpec, key: str) -> None:
    file = spec.file
    if not isinstance(value, str) or not value:
        raise ConfigError(file, key, f"want a scenario name or a mission file, got {value!r}")
    mission = spec.scenario_path(value)
    if mission is None:
        return
    if not mission.is_file():
        raise ConfigError(
            file,
            key,
            f"{value!r} is neither one of the paper's cases ({', '.join(SCENARIO_NAMES)}) "
            f"nor a mission file ({mission} not found)",
        )
    from asr_autopilot.sweep.missions import read_waypoints  # noqa: PLC0415

    try:
        read_waypoints(mission)
    except MissionFileError as err:
        raise ConfigError(file, key, str(err)) from None


def check_plant(name: str, value: Any, spec: SweepSpec, key: str) -> None:
    """A [plant] key of asr-sitl within its range (sitl/settings.py)."""
    allowed = OFFLINE_PLANT_KEYS if spec.runner == "offline" else PLANT_KEYS
    if name not in allowed:
        raise ConfigError(
            spec.file,
            key,
            f"the {spec.runner} runner's plant takes {', '.join('plant.' + k for k in allowed)}",
        )
    try:
        from_table(PlantSettings, {name: value}, spec.file, "plant")
    except ConfigError as err:
        raise ConfigError(spec.file, key, err.problem) from None


def check_setting(name: str, value: Any, spec: SweepSpec, key: str) -> None:
    """A controller setting by its config key (``mpc.prediction_horizon``) within the
    range its table declares, with the rest of the table as the runs fly it; unknown
    tables and keys are refused."""
    file = spec.file
    table, _, setting = name.partition(".")
    cls = CONTROLLER_TABLES.get(table)
    if cls is None or not setting:
        known = ", ".join(f"{t}.KEY" for t in CONTROLLER_TABLES)
        raise ConfigError(
            file,
            key,
            f"unknown axis; axes are {', '.join(SPECIAL_AXES)}, plant.KEY and {known}",
        )
    try:
        from_table(cls, {**spec.base_table(table), setting: value}, file, table)
    except ConfigError as err:
        # Name the spec's key: the table's own message with the axis where it is.
        raise ConfigError(file, key, err.problem) from None


def _variants(raw: Mapping[str, Any], spec: SweepSpec) -> dict[str, dict[str, Value]]:
    out: dict[str, dict[str, Value]] = {}
    for name, table in raw.items():
        if not isinstance(table, Mapping):
            raise ConfigError(spec.file, f"variants.{name}", "want a table of settings")
        for setting, value in table.items():
            where = f"variants.{name}.{setting}"
            if setting.startswith("plant."):
                check_plant(setting.removeprefix("plant."), value, spec, where)
            else:
                check_setting(setting, value, spec, where)
        out[name] = dict(table)
    return out


def _comparison(raw: Mapping[str, Any], spec: SweepSpec) -> Comparison | None:
    if not raw:
        return None
    file = spec.file
    check_keys(raw, {"axis", "baseline", "metric"}, file, "compare.")
    axis = raw.get("axis")
    values = spec.axes.get(axis) if isinstance(axis, str) else None
    if not isinstance(values, list) or axis == "seed":
        raise ConfigError(file, "compare.axis", f"want an axis with listed values, got {axis!r}")
    baseline = raw.get("baseline")
    texts = [value_text(v) for v in values]
    if value_text(baseline) not in texts:
        raise ConfigError(file, "compare.baseline", f"want one of {', '.join(texts)}")
    if len(values) < 2:
        raise ConfigError(file, "compare.axis", "a comparison needs two values or more")
    metric = _metric(raw.get("metric", spec.metric), file, "compare.metric")
    return Comparison(axis=str(axis), baseline=value_text(baseline), metric=metric)


def _table(doc: Mapping[str, Any], key: str, file: str) -> Mapping[str, Any]:
    table = doc.get(key, {})
    if not isinstance(table, Mapping):
        raise ConfigError(file, key, f"want a table, got {table!r}")
    return table


def _metric(value: Any, file: str, key: str) -> str:
    if value not in METRIC_NAMES:
        raise ConfigError(file, key, f"want one of {', '.join(METRIC_NAMES)}, got {value!r}")
    return str(value)


def _text(value: Any, file: str, key: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ConfigError(file, key, f"want a non-empty string, got {value!r}")
    return value


def _number(value: Any, file: str, key: str, lo: float, hi: float) -> float:
    return check_number(value, file, key, lo=lo, hi=hi)


def _positive(value: Any, file: str, key: str, hi: float) -> float:
    return check_number(value, file, key, lo=0.0, hi=hi, lo_open=True, unit="s")


def _integer(value: Any, file: str, key: str, lo: int, hi: int) -> int:
    return check_integer(value, file, key, lo=lo, hi=hi)
