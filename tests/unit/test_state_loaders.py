"""Every state loader survives every byte string (issue 20).

``mission.json``, ``fence.json`` and ``params.json`` are loaded at every start from the
state folder. Whatever bytes they hold, the loader must return (no exception escapes):
with what the file says if it is a valid file for that loader, else with the defaults,
the file set aside as ``<name>.corrupt`` and a warning naming it and the reason.

The oracle of "valid" is written here, apart from the loaders: the bytes are at most the
loader's cap, UTF-8, JSON nested at most JSON_MAX_DEPTH_LEVELS deep, and a version-1
document with its table ("items" a list, "params" an object). A mission or fence
whose items fail their checks is damaged too (set aside), so for those the oracle is
one way: kept in place implies valid; for params it is both ways (a bad value is only
skipped).
"""

from __future__ import annotations

import errno
import json
import math
import os
import stat
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, currently_in_test_context, event, given, settings
from hypothesis import strategies as st

from asr_autopilot.io import state_file
from asr_autopilot.io.mission_store import (
    FENCE_FILE_MAX_BYTES,
    MISSION_FILE_MAX_BYTES,
    MissionStore,
)
from asr_autopilot.io.state_file import JSON_MAX_DEPTH_LEVELS, DamagedStateError
from asr_autopilot.mavlink_numbers import FenceCommand, MavFrame, MissionType
from asr_autopilot.mission.fence import check_fence
from asr_autopilot.mission.items import MAX_ITEMS, MissionItem, check_mission
from asr_autopilot.node.missions import FenceInForce
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.locate import find_config
from asr_autopilot.settings.param_table import NODE_REFS, NODE_SECTIONS
from asr_autopilot.settings.params import (
    DEFAULT_REFS,
    PARAMS_FILE_MAX_BYTES,
    ParamStore,
    specs_for,
)
from tests.harness.missions import ardupilot_style

CONFIG: AutopilotConfig = load_autopilot(find_config("autopilot.toml"))
SPECS = specs_for(NODE_SECTIONS, (*DEFAULT_REFS, *NODE_REFS))
"""The autopilot's parameter table (built once: it is the slow part of a store)."""
SECTIONS: dict[str, Any] = {
    "mpc": CONFIG.controller.mpc,
    "adaptive": CONFIG.controller.adaptive,
    "ekf": CONFIG.ekf,
    "failsafe": CONFIG.failsafe,
    "guidance": CONFIG.controller.guidance,
    "track": CONFIG.track,
}
"""The baseline settings, as asr-autopilot's make_store builds them from CONFIG."""
LONGEST_FLOAT = -2.2250738585072014e-308
"""The float of the longest repr (23 characters)."""
ITEM_FIELDS = tuple(f.name for f in fields(MissionItem))
ENCODINGS = (
    "utf-8",
    "utf-8-sig",
    "utf-16",
    "utf-16-be",
    "utf-32",
    "latin-1",
    "cp1252",
    "shift_jis",
    "gb18030",
    "koi8-r",
)


def _param_store(path: Path | None) -> ParamStore:
    return ParamStore(SECTIONS, SPECS, persist_path=path)


PARAM_NAMES = tuple(_param_store(None).names())


# -- the loaders, each as the autopilot calls it ---------------------------------------


@dataclass(frozen=True)
class Loaded:
    result: Any
    warnings: list[str]


@dataclass(frozen=True)
class Loader:
    file_name: str
    max_bytes: int
    table: str
    """The document's table: "items" (a list) or "params" (an object)."""
    load: Callable[[Path], Loaded]
    defaults: Any


def _load_mission(path: Path) -> Loaded:
    store = MissionStore(path)
    items = store.load()
    return Loaded(items, [store.load_warning] if store.load_warning else [])


def _load_fence(path: Path) -> Loaded:
    fence = FenceInForce(path)
    warning = fence.store.load_warning
    return Loaded(fence.items, [warning] if warning else [])


def _load_params(path: Path) -> Loaded:
    store = _param_store(path)
    return Loaded({sec: store.settings(sec) for sec in SECTIONS}, store.load_warnings)


MISSION = Loader("mission.json", MISSION_FILE_MAX_BYTES, "items", _load_mission, [])
FENCE = Loader("fence.json", FENCE_FILE_MAX_BYTES, "items", _load_fence, [])
PARAMS = Loader("params.json", PARAMS_FILE_MAX_BYTES, "params", _load_params, SECTIONS)
LOADERS = {"mission": MISSION, "fence": FENCE, "params": PARAMS}


# -- valid files, as the autopilot writes them -----------------------------------------

MISSION_ITEMS = ardupilot_style()
FENCE_ITEMS = [
    MissionItem(
        seq=0,
        frame=MavFrame.GLOBAL,
        command=FenceCommand.NAV_FENCE_CIRCLE_INCLUSION,
        autocontinue=0,
        param1=150.0,
        x=473977419,
        y=85455938,
        mission_type=MissionType.FENCE,
    )
]
PARAM_SETS = {"FS_GCS_TMO": 20.0, "MPC_NC": 5.0, "TRK_CORNER_R": 0.5}


def _valid_files() -> dict[str, bytes]:
    check_mission(MISSION_ITEMS)
    check_fence(FENCE_ITEMS)
    with tempfile.TemporaryDirectory() as folder:
        MissionStore(Path(folder) / "mission.json").save(MISSION_ITEMS)
        MissionStore(Path(folder) / "fence.json").save(FENCE_ITEMS)
        store = _param_store(Path(folder) / "params.json")
        for name, value in PARAM_SETS.items():
            assert store.set(name, value).accepted, name
        return {kind: (Path(folder) / LOADERS[kind].file_name).read_bytes() for kind in LOADERS}


VALID = _valid_files()


# -- the oracle ------------------------------------------------------------------------


def _depth(doc: object) -> int:
    """Nesting of ``doc`` in levels (a scalar 0, [] 1), walked without recursion."""
    deepest = 0
    stack = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, (list, dict)):
            deepest = max(deepest, depth)
            children = node.values() if isinstance(node, dict) else node
            stack.extend((child, depth + 1) for child in children)
    return deepest


def _valid_doc(loader: Loader, data: bytes) -> dict[str, Any] | None:
    """The document if ``data`` is a valid file for ``loader`` (envelope level), else None."""
    if len(data) > loader.max_bytes:
        return None
    try:
        doc = json.loads(data.decode("utf-8"))
    except (ValueError, RecursionError):
        return None
    if _depth(doc) > JSON_MAX_DEPTH_LEVELS or not isinstance(doc, dict):
        return None
    want = list if loader.table == "items" else dict
    if doc.get("version") != 1 or not isinstance(doc.get(loader.table), want):
        return None
    return doc


def _same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN and to null (how the store writes NaN)."""
    nan = (a is None or (isinstance(a, float) and math.isnan(a))) and (
        b is None or (isinstance(b, float) and math.isnan(b))
    )
    return nan or a == b


def _event(what: str) -> None:
    """Count ``what`` in Hypothesis's statistics (--hypothesis-show-statistics)."""
    if currently_in_test_context():
        event(what)


def check_loader(loader: Loader, folder: Path, data: bytes) -> None:
    """Write ``data`` as the loader's file in ``folder``, load it, check the outcome."""
    path = folder / loader.file_name
    aside = folder / (loader.file_name + ".corrupt")
    path.write_bytes(data)
    loaded = loader.load(path)  # the point: nothing escapes
    doc = _valid_doc(loader, data)
    if aside.exists():
        _event("set aside")
        assert loaded.result == loader.defaults
        assert not path.exists(), "set aside, yet still in place"
        assert aside.read_bytes() == data
        assert len(loaded.warnings) == 1, loaded.warnings
        assert str(path) in loaded.warnings[0] and aside.name in loaded.warnings[0]
        if loader is PARAMS:  # a valid params file is never set aside (bad values skipped)
            assert doc is None, loaded.warnings
        else:  # and the next start is clean (a param store is ~40 ms to build: not there)
            assert loader.load(path) == Loaded(loader.defaults, [])
        return
    assert path.read_bytes() == data, "not set aside, yet changed"
    _event("kept: defaults" if loaded.result == loader.defaults else "kept: loaded")
    assert doc is not None, f"an invalid file was kept in place: {data[:80]!r}"
    if loader.table == "items":
        assert loaded.warnings == []
        assert len(loaded.result) == len(doc["items"])
        for item, row in zip(loaded.result, doc["items"], strict=True):
            for name in ITEM_FIELDS:
                assert _same(getattr(item, name), row[name]), (name, row)
    else:
        assert all(str(path) in w for w in loaded.warnings)
        assert all("skipped" in w for w in loaded.warnings), loaded.warnings


# -- strategies ------------------------------------------------------------------------

json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers()
    | st.integers(min_value=-(10**400), max_value=10**400)  # beyond any float
    | st.floats()  # NaN and infinities too
    | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner),
    max_leaves=6,
)
versions = st.sampled_from([1, 1.0, True, 0, 2, None, "1", [1]])


def _item_rows() -> st.SearchStrategy[dict[str, Any]]:
    """Rows with every field, each a plausible value or any JSON value; sometimes a field
    missing or one too many."""
    plausible = st.integers(-3, 70000) | st.floats(-1e3, 1e3) | json_values
    row = st.fixed_dictionaries(dict.fromkeys(ITEM_FIELDS, plausible))
    return st.one_of(
        row,
        st.builds(
            lambda r, k: {n: v for n, v in r.items() if n != k}, row, st.sampled_from(ITEM_FIELDS)
        ),
        st.builds(lambda r: {**r, "extra": 0}, row),
    )


def _documents(loader: Loader) -> st.SearchStrategy[str]:
    """JSON texts with the loader's envelope (or close to it) and hostile contents."""
    if loader.table == "items":
        table: st.SearchStrategy[Any] = st.lists(_item_rows(), max_size=3) | json_values
    else:
        names = st.sampled_from((*PARAM_NAMES, "NOT_A_PARAM"))
        table = st.dictionaries(names, json_values | st.floats(-10, 100), max_size=5)
        table |= json_values
    doc = st.fixed_dictionaries({"version": versions, loader.table: table})
    return st.one_of(doc, json_values).map(json.dumps)


@st.composite
def _nested(draw: st.DrawFn, loader: Loader) -> bytes:
    """Lists or objects nested 1..100000 deep, built as text (cheap at any depth):
    alone, closed or not, or as a value inside the loader's envelope."""
    depth = draw(
        st.sampled_from([1, JSON_MAX_DEPTH_LEVELS - 2, JSON_MAX_DEPTH_LEVELS, 1000, 100000])
        | st.integers(1, 2 * JSON_MAX_DEPTH_LEVELS)
        | st.integers(1, 100000)
    )
    if draw(st.booleans()):
        opening, leaf, closing = "[" * depth, "0", "]" * depth
    else:
        opening, leaf, closing = '{"a":' * depth, "0", "}" * depth
    body = opening + leaf + (closing if draw(st.booleans()) else closing[: depth // 2])
    where = draw(st.sampled_from(["alone", "table", "value"]))
    if where == "table":
        body = f'{{"version": 1, "{loader.table}": {body}}}'
    elif where == "value":
        inner = f'{{"{PARAM_NAMES[0]}": {body}}}' if loader.table == "params" else f"[{body}]"
        body = f'{{"version": 1, "{loader.table}": {inner}}}'
    return body.encode("utf-8")


@st.composite
def _mutated_valid(draw: st.DrawFn, kind: str) -> bytes:
    """A file the autopilot wrote, as it is, cut short, with a byte changed or bytes added."""
    data = VALID[kind]
    at = draw(st.integers(0, len(data)))
    how = draw(st.sampled_from(["as is", "cut", "byte", "insert"]))
    if how == "cut":
        return data[:at]
    if how == "byte" and at < len(data):
        return data[:at] + bytes([draw(st.integers(0, 255))]) + data[at + 1 :]
    if how == "insert":
        return data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
    return data


def _encoded(texts: st.SearchStrategy[str]) -> st.SearchStrategy[bytes]:
    return st.builds(
        lambda text, encoding: text.encode(encoding, errors="replace"),
        texts,
        st.sampled_from(ENCODINGS),
    )


def _any_bytes(kind: str) -> st.SearchStrategy[bytes]:
    loader = LOADERS[kind]
    return st.one_of(
        st.binary(max_size=200),
        _encoded(st.text(max_size=60)),
        _encoded(_documents(loader)),
        _nested(loader),
        _mutated_valid(kind),
    )


# -- the property, for each loader -----------------------------------------------------

# Derandomized: the same examples every run (a failure reproduces as it is).
# The nested strategy's texts are large: their reprs are too (Hypothesis warns of it).
pytestmark = pytest.mark.filterwarnings("ignore:Generating overly large repr")
_FAST = settings(
    derandomize=True,
    max_examples=400,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
# A parameter store takes ~40 ms to build: fewer examples keep the test within seconds.
_PARAMS = settings(_FAST, max_examples=150)


@_FAST
@given(data=_any_bytes("mission"))
def test_the_mission_loader_survives_any_bytes(tmp_path: Path, data: bytes) -> None:
    check_loader(MISSION, Path(tempfile.mkdtemp(dir=tmp_path)), data)


@_FAST
@given(data=_any_bytes("fence"))
def test_the_fence_loader_survives_any_bytes(tmp_path: Path, data: bytes) -> None:
    check_loader(FENCE, Path(tempfile.mkdtemp(dir=tmp_path)), data)


@_PARAMS
@given(data=_any_bytes("params"))
def test_the_params_loader_survives_any_bytes(tmp_path: Path, data: bytes) -> None:
    check_loader(PARAMS, Path(tempfile.mkdtemp(dir=tmp_path)), data)


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_valid_file_loads_what_was_saved(tmp_path: Path, kind: str) -> None:
    loader = LOADERS[kind]
    check_loader(loader, tmp_path, VALID[kind])
    loaded = loader.load(tmp_path / loader.file_name)
    assert loaded.warnings == []
    if kind == "params":
        store = _param_store(tmp_path / loader.file_name)
        assert {name: store.get(name) for name in PARAM_SETS} == PARAM_SETS
    else:
        assert loaded.result == (MISSION_ITEMS if kind == "mission" else FENCE_ITEMS)


# -- the damage of issue 20, one example each ------------------------------------------


def _assert_set_aside(loader: Loader, folder: Path, data: bytes, reason: str) -> Loaded:
    path = folder / loader.file_name
    path.write_bytes(data)
    loaded = loader.load(path)
    assert loaded.result == loader.defaults
    assert len(loaded.warnings) == 1, loaded.warnings
    warning = loaded.warnings[0]
    assert str(path) in warning and f"{loader.file_name}.corrupt" in warning, warning
    assert reason in warning, warning
    assert not path.exists()
    assert (folder / f"{loader.file_name}.corrupt").read_bytes() == data
    return loaded


@pytest.mark.parametrize(
    "data",
    [
        b"\xff\xfe{\x00}\x00",
        '{"version": 1, "items": [], "note": "caf\u00e9"}'.encode("latin-1"),
        json.dumps({"version": 1, "items": []}).encode("utf-16"),
    ],
)
def test_a_mission_file_that_is_not_utf8_is_set_aside(tmp_path: Path, data: bytes) -> None:
    _assert_set_aside(MISSION, tmp_path, data, "not UTF-8")


@pytest.mark.parametrize("kind", sorted(LOADERS))
@pytest.mark.parametrize("data", [b"[" * 100000, b'{"a":' * 100000, b"[" * 100000 + b"]" * 100000])
def test_json_nested_100000_deep_is_set_aside(tmp_path: Path, kind: str, data: bytes) -> None:
    _assert_set_aside(LOADERS[kind], tmp_path, data, "nested too deep")


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_json_nested_past_the_cap_is_set_aside_even_if_it_decodes(
    tmp_path: Path, kind: str
) -> None:
    loader = LOADERS[kind]
    deep = "[" * JSON_MAX_DEPTH_LEVELS + "]" * JSON_MAX_DEPTH_LEVELS  # one level too many
    value = f'{{"{PARAM_NAMES[0]}": {deep}}}' if kind == "params" else f"[{deep}]"
    data = f'{{"version": 1, "{loader.table}": {value}}}'.encode()
    _assert_set_aside(loader, tmp_path, data, f"deeper than {JSON_MAX_DEPTH_LEVELS} levels")


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_file_over_the_cap_is_set_aside(tmp_path: Path, kind: str) -> None:
    loader = LOADERS[kind]
    # The valid file padded with whitespace past the cap: valid JSON, but too large.
    data = VALID[kind] + b" " * (loader.max_bytes + 1 - len(VALID[kind]))
    _assert_set_aside(loader, tmp_path, data, f"too large ({loader.max_bytes + 1} bytes")
    # At the cap exactly it loads.
    path = tmp_path / loader.file_name
    path.write_bytes(data[:-1])
    assert loader.load(path).warnings == []


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_huge_sparse_file_is_refused_without_being_read(tmp_path: Path, kind: str) -> None:
    loader = LOADERS[kind]
    path = tmp_path / loader.file_name
    with path.open("wb") as out:
        out.truncate(64 * 1024**3)  # 64 GiB of holes: reading it would take minutes
    start = time.monotonic()
    loaded = loader.load(path)
    assert time.monotonic() - start < 5.0
    assert loaded.result == loader.defaults and "too large" in loaded.warnings[0]
    assert (tmp_path / f"{loader.file_name}.corrupt").exists() and not path.exists()


def test_a_file_larger_than_its_size_said_is_read_one_byte_past_the_cap(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A file that grows between fstat and read (or whose size lies) is still refused."""
    path = tmp_path / "params.json"
    path.write_bytes(b" " * 5000)
    real_fstat = os.fstat

    def says_empty(fd: int) -> os.stat_result:
        info = list(real_fstat(fd))
        info[stat.ST_SIZE] = 0
        return os.stat_result(info)

    monkeypatch.setattr(os, "fstat", says_empty)
    with pytest.raises(DamagedStateError, match="more than 1000 bytes"):
        state_file.read_state_bytes(path, 1000)


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_directory_in_place_of_the_file_is_set_aside(tmp_path: Path, kind: str) -> None:
    loader = LOADERS[kind]
    path = tmp_path / loader.file_name
    (path / "inside").mkdir(parents=True)
    loaded = loader.load(path)
    assert loaded.result == loader.defaults
    assert len(loaded.warnings) == 1 and "a directory, not a file" in loaded.warnings[0]
    assert str(path) in loaded.warnings[0] and f"{loader.file_name}.corrupt" in loaded.warnings[0]
    assert (tmp_path / f"{loader.file_name}.corrupt" / "inside").is_dir()
    assert not path.exists()  # so the next save can write the file
    if kind == "params":
        assert _param_store(path).set("FS_GCS_TMO", 20.0).accepted
    else:
        MissionStore(path).save(MISSION_ITEMS)
    assert path.is_file()


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_fifo_in_place_of_the_file_is_set_aside_without_blocking(
    tmp_path: Path, kind: str
) -> None:
    loader = LOADERS[kind]
    path = tmp_path / loader.file_name
    os.mkfifo(path)
    loaded = loader.load(path)  # an open() without O_NONBLOCK would wait here for ever
    assert loaded.result == loader.defaults
    assert "not a regular file" in loaded.warnings[0]
    assert stat.S_ISFIFO((tmp_path / f"{loader.file_name}.corrupt").lstat().st_mode)


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_an_unreadable_file_is_set_aside(
    tmp_path: Path, kind: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Permission denied (made up: the tests may run as root, who reads anything)."""
    loader = LOADERS[kind]
    path = tmp_path / loader.file_name
    path.write_bytes(VALID[kind])
    real_open = os.open

    def denied(file: Any, flags: int, *args: Any, **kwargs: Any) -> int:
        if Path(file) == path:
            raise PermissionError(errno.EACCES, "Permission denied", str(file))
        return real_open(file, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", denied)
    loaded = loader.load(path)
    assert loaded.result == loader.defaults
    assert len(loaded.warnings) == 1
    assert loaded.warnings[0].startswith(f"{path}: unreadable (")
    assert "Permission denied" in loaded.warnings[0]
    assert (tmp_path / f"{loader.file_name}.corrupt").read_bytes() == VALID[kind]


def test_params_damage_of_before_keeps_its_messages(tmp_path: Path) -> None:
    loaded = _assert_set_aside(PARAMS, tmp_path, b"garbage", "corrupt (JSONDecodeError)")
    assert loaded.warnings[0] == (
        f"{tmp_path / 'params.json'}: corrupt (JSONDecodeError); using defaults, "
        "kept as params.json.corrupt"
    )
    _assert_set_aside(PARAMS, tmp_path, b"\xff", "corrupt (UnicodeDecodeError)")


def test_a_mission_of_bad_json_keeps_its_message(tmp_path: Path) -> None:
    loaded = _assert_set_aside(MISSION, tmp_path, b"{not json", "Expecting property name")
    assert loaded.warnings[0].endswith("; no mission, kept as mission.json.corrupt")


def test_an_integer_too_large_for_a_float_is_damage_not_a_crash(tmp_path: Path) -> None:
    huge = "1" + "0" * 400
    row = dict.fromkeys(ITEM_FIELDS, 0) | {"command": 16, "param1": huge}
    text = '{"version": 1, "items": [' + json.dumps(row).replace(f'"{huge}"', huge) + "]}"
    _assert_set_aside(MISSION, tmp_path, text.encode(), "too large to convert to float")
    # A parameter value that large is skipped, like any value out of range.
    path = tmp_path / "params.json"
    path.write_text(f'{{"version": 1, "params": {{"FS_GCS_TMO": {huge}}}}}', encoding="utf-8")
    loaded = PARAMS.load(path)
    assert loaded.result == SECTIONS and path.exists()
    assert len(loaded.warnings) == 1 and "skipped FS_GCS_TMO" in loaded.warnings[0]


def test_the_largest_plan_the_store_can_hold_fits_well_under_the_caps(tmp_path: Path) -> None:
    """MAX_ITEMS items with every number at its longest: the caps leave room to spare."""
    longest = LONGEST_FLOAT
    items = [
        MissionItem(
            seq=seq,
            frame=MavFrame.GLOBAL_RELATIVE_ALT_INT,
            command=65535,
            param1=longest,
            param2=longest,
            param3=longest,
            param4=longest,
            x=-(2**31),
            y=-(2**31),
            z=longest,
            mission_type=MissionType.FENCE,
        )
        for seq in range(MAX_ITEMS)
    ]
    path = tmp_path / "plan.json"
    MissionStore(path).save(items)
    size = path.stat().st_size
    assert 2 * size < FENCE_FILE_MAX_BYTES <= MISSION_FILE_MAX_BYTES, size
    data = state_file.read_state_bytes(path, FENCE_FILE_MAX_BYTES)
    assert data is not None and isinstance(state_file.decode_state_json(data), dict)


def test_the_largest_params_file_fits_well_under_its_cap(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    path.write_text(
        json.dumps({"version": 1, "params": dict.fromkeys(PARAM_NAMES, LONGEST_FLOAT)}),
        encoding="utf-8",
    )
    assert 100 * path.stat().st_size < PARAMS_FILE_MAX_BYTES
