"""Tests of asr_autopilot.control.allocation: tau = L u (eq. 7) with saturation and yaw priority.

The four jets of config/vehicle.toml all push forward, two on each side at y = -/+0.1 m,
1 N forward and 0.8 N reverse each. Only the per-side sums P (port) and S (starboard)
matter: F_u = P + S and F_r = 0.1 (P - S), with P, S in [-1.6, 2] N. That gives the
producible wrenches in closed form, which the tests below compare against.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.control.allocation import Allocator
from asr_autopilot.errors import DimensionError
from asr_autopilot.settings.vehicle_file import load_vehicle
from asr_autopilot.vehicle.thrusters import ThrusterSpec, effectiveness_matrix

FloatArray = npt.NDArray[np.float64]

# A RuntimeWarning (overflow, NaN arithmetic) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

VEHICLE = load_vehicle(Path(__file__).resolve().parents[2] / "config" / "vehicle.toml")
ALLOCATOR = Allocator(VEHICLE.thrusters)

ARM_M = 0.1  # |y| of every jet
SIDE_MAX_N = 2.0  # two jets of 1 N forward
SIDE_MIN_N = -1.6  # two jets of 0.8 N reverse
PURE_YAW_MAX_N_M = ARM_M * min(SIDE_MAX_N, -SIDE_MIN_N) * 2.0  # 0.32: P = -S
YAW_MAX_N_M = ARM_M * (SIDE_MAX_N - SIDE_MIN_N)  # 0.36: P = 2, S = -1.6
EXACT = 1e-9  # the Allocation.saturated threshold


def _sides(tau: FloatArray) -> tuple[float, float]:
    """Port and starboard thrust sums that produce tau exactly."""
    f_u, f_r = float(tau[0]), float(tau[1])
    return (f_u + f_r / ARM_M) / 2.0, (f_u - f_r / ARM_M) / 2.0


def _feasible(tau: FloatArray, margin: float = 0.0) -> bool:
    """tau is producible by vehicle.toml's jets (with ``margin`` N to spare per side)."""
    port, stbd = _sides(tau)
    lo, hi = SIDE_MIN_N + margin, SIDE_MAX_N - margin
    return lo <= port <= hi and lo <= stbd <= hi


def _surge_range(f_r: float) -> tuple[float, float]:
    """Producible F_u with the yaw moment held at f_r: [2 S_min + |F_r|/a, 2 S_max - |F_r|/a]."""
    return 2.0 * SIDE_MIN_N + abs(f_r) / ARM_M, 2.0 * SIDE_MAX_N - abs(f_r) / ARM_M


def _assert_inside_limits(thrust: FloatArray) -> None:
    for spec, f in zip(VEHICLE.thrusters, thrust, strict=True):
        assert -spec.max_reverse_n <= f <= spec.max_forward_n, (
            f"{spec.name}: want thrust in [-{spec.max_reverse_n}, {spec.max_forward_n}] N, got {f}"
        )


# ---------------------------------------------------------------- effectiveness matrix


def test_effectiveness_matrix_of_the_shipped_jets() -> None:
    # given the H layout of vehicle.toml: port jets at y = -0.1 m, starboard at +0.1 m
    names = [t.name for t in VEHICLE.thrusters]
    assert names == ["port_fwd", "port_aft", "stbd_fwd", "stbd_aft"]
    L = effectiveness_matrix(VEHICLE.thrusters)
    # then every jet pushes 1 N of surge per N, and by N = x F_y - y F_x a port jet
    # pushing forward yaws the bow to starboard (positive, clockwise from above)
    np.testing.assert_allclose(L[0], [1.0, 1.0, 1.0, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(L[1], [0.1, 0.1, -0.1, -0.1], rtol=0, atol=1e-15)
    assert L.shape == (2, 4)
    np.testing.assert_array_equal(ALLOCATOR.L, L)


def test_effectiveness_matrix_of_angled_jets_uses_n_equals_x_fy_minus_y_fx() -> None:
    # a bow jet pushing to starboard (angle +90 deg) turns the bow to starboard: +x F_y;
    # a jet pushing aft from the starboard side (180 deg) yaws to starboard too: -y F_x
    bow = ThrusterSpec(
        name="bow", channel=1, x_m=0.2, y_m=0.0, angle_deg=90.0, max_forward_n=1, max_reverse_n=1
    )
    aft = ThrusterSpec(
        name="aft", channel=2, x_m=0.0, y_m=0.1, angle_deg=180.0, max_forward_n=1, max_reverse_n=1
    )
    diagonal = ThrusterSpec(
        name="diag", channel=3, x_m=0.1, y_m=-0.1, angle_deg=45.0, max_forward_n=1, max_reverse_n=1
    )
    L = effectiveness_matrix([bow, aft, diagonal])
    c = math.cos(math.pi / 4.0)
    np.testing.assert_allclose(L, [[0.0, -1.0, c], [0.2, 0.1, 0.1 * c + 0.1 * c]], atol=1e-15)


# ---------------------------------------------------------------- feasible wrenches


THRUST = st.floats(-0.8, 1.0)


@settings(derandomize=True, max_examples=300, deadline=None)
@given(t1=THRUST, t2=THRUST, t3=THRUST, t4=THRUST)
def test_every_producible_wrench_is_produced_exactly(
    t1: float, t2: float, t3: float, t4: float
) -> None:
    # given a wrench made by some thrusts inside the jets' limits
    tau = ALLOCATOR.L @ np.array([t1, t2, t3, t4])
    # when it is allocated
    result = ALLOCATOR.allocate(tau)
    # then it is produced exactly, and nothing is reported as saturated
    assert not result.saturated, f"want {tau} produced, got {result.achieved}"
    np.testing.assert_allclose(result.achieved, tau, rtol=0, atol=EXACT)
    np.testing.assert_allclose(result.unallocated, 0.0, rtol=0, atol=EXACT)
    _assert_inside_limits(result.thrust_n)


@pytest.mark.parametrize(
    "tau",
    [
        [0.0, 0.0],
        [4.0, 0.0],  # all four jets full forward
        [-3.2, 0.0],  # all four jets full reverse
        [0.0, 0.32],  # the largest pure yaw moment
        [0.4, 0.36],  # the largest yaw moment: port full forward, starboard full reverse
        [0.4, -0.36],
        [0.4, 0.34],  # beyond pure yaw, producible only with some surge
        [0.25, -0.335],
        [0.55, 0.34],
        [3.0, 0.1],
        [-2.0, -0.1],
    ],
)
def test_producible_wrenches_at_and_near_the_edge_of_the_envelope(tau: list[float]) -> None:
    wanted = np.array(tau)
    assert _feasible(wanted, margin=-1e-12), "test case outside the closed-form envelope"
    result = ALLOCATOR.allocate(wanted)
    assert not result.saturated, f"want {wanted} produced, got {result.achieved}"
    np.testing.assert_allclose(result.achieved, wanted, rtol=0, atol=EXACT)
    _assert_inside_limits(result.thrust_n)


def test_small_feasible_wrench_uses_the_pseudo_inverse_split() -> None:
    # without saturation the minimum-norm solution splits equally within each side
    result = ALLOCATOR.allocate(np.array([2.0, 0.1]))
    np.testing.assert_allclose(result.thrust_n, [0.75, 0.75, 0.25, 0.25], atol=1e-12)


# ---------------------------------------------------------------- infeasible wrenches

WRENCH_COMPONENT = st.one_of(
    st.floats(-6.0, 6.0),
    st.floats(-0.5, 0.5),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0]),
)


@settings(derandomize=True, max_examples=600, deadline=None)
@given(f_u=WRENCH_COMPONENT, f_r=WRENCH_COMPONENT)
def test_any_wrench_gives_thrust_inside_the_limits_and_an_honest_remainder(
    f_u: float, f_r: float
) -> None:
    # given any wanted wrench, huge and non-finite components included
    result = ALLOCATOR.allocate(np.array([f_u, f_r]))
    # non-finite components are treated as zero
    wanted = np.array([f_u if math.isfinite(f_u) else 0.0, f_r if math.isfinite(f_r) else 0.0])
    # then every jet stays inside [-max_reverse, max_forward]
    assert np.all(np.isfinite(result.thrust_n))
    _assert_inside_limits(result.thrust_n)
    # and achieved is what the thrusts make, and achieved + unallocated is the wanted wrench
    np.testing.assert_allclose(result.achieved, ALLOCATOR.L @ result.thrust_n, rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.achieved + result.unallocated, wanted, rtol=1e-15, atol=1e-15)
    # and saturation is reported exactly when the wrench cannot be produced
    if _feasible(wanted):
        assert not result.saturated, f"want {wanted} produced, got {result.achieved}"
    elif not _feasible(wanted, margin=-1e-6):
        assert result.saturated, f"want saturation reported for {wanted}, got {result}"


@settings(derandomize=True, max_examples=400, deadline=None)
@given(
    f_u=st.one_of(st.floats(-1e6, 1e6), st.sampled_from([1e300, -1e300, 4.5, -3.5])),
    f_r=st.floats(-PURE_YAW_MAX_N_M, PURE_YAW_MAX_N_M),
)
def test_yaw_has_priority_and_surge_gives_way(f_u: float, f_r: float) -> None:
    # given a wrench whose yaw moment alone is producible but which as a whole is not
    wanted = np.array([f_u, f_r])
    if _feasible(wanted, margin=-1e-9):
        return  # producible, or within round-off of it: the exact-production tests
    result = ALLOCATOR.allocate(wanted)
    # then the yaw moment is produced exactly
    assert result.achieved[1] == pytest.approx(f_r, abs=1e-12), (
        f"want yaw {f_r} N m kept, got {result.achieved[1]}"
    )
    # and the surge force is cut to the largest the jets can give beside that moment
    lo, hi = _surge_range(f_r)
    want_u = min(max(f_u, lo), hi)
    assert result.achieved[0] == pytest.approx(want_u, abs=1e-9), (
        f"want surge {want_u} N (clip of {f_u} to [{lo}, {hi}]), got {result.achieved[0]}"
    )
    assert abs(result.achieved[0]) <= abs(f_u)
    assert result.saturated


@pytest.mark.parametrize(("f_u", "f_r"), [(1.0, 0.33), (0.0, 0.36), (-2.0, -0.5), (5.0, 4.0)])
def test_yaw_beyond_pure_yaw_capacity_is_scaled_then_surge_fills_what_is_left(
    f_u: float, f_r: float
) -> None:
    # given an unproducible wrench whose yaw moment alone is beyond the 0.32 N m the
    # jets make with zero surge
    wanted = np.array([f_u, f_r])
    assert not _feasible(wanted)
    result = ALLOCATOR.allocate(wanted)
    # then the moment is scaled to the pure-yaw capacity, keeping its sign, ...
    want_r = math.copysign(PURE_YAW_MAX_N_M, f_r)
    assert result.achieved[1] == pytest.approx(want_r, abs=1e-12)
    # ... and the surge force takes what the jets have left beside it
    lo, hi = _surge_range(want_r)
    assert result.achieved[0] == pytest.approx(min(max(f_u, lo), hi), abs=1e-9)
    assert result.saturated
    _assert_inside_limits(result.thrust_n)


def test_full_ahead_with_a_turn_keeps_the_turn() -> None:
    # given full surge and a moderate yaw moment: closed form P = 2, S = 2 - 10 F_r
    result = ALLOCATOR.allocate(np.array([4.0, 0.3]))
    np.testing.assert_allclose(result.thrust_n, [1.0, 1.0, -0.5, -0.5], atol=1e-12)
    np.testing.assert_allclose(result.achieved, [1.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(result.unallocated, [3.0, 0.0], atol=1e-12)
    assert result.saturated


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_components_are_treated_as_zero(bad: float) -> None:
    # a NaN (or inf) component asks for nothing on that axis; no NaN reaches a jet
    result = ALLOCATOR.allocate(np.array([bad, 0.1]))
    reference = ALLOCATOR.allocate(np.array([0.0, 0.1]))
    np.testing.assert_array_equal(result.thrust_n, reference.thrust_n)
    np.testing.assert_allclose(result.achieved, [0.0, 0.1], atol=1e-12)
    assert not result.saturated
    both = ALLOCATOR.allocate(np.array([bad, bad]))
    np.testing.assert_array_equal(both.thrust_n, np.zeros(4))


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize("shape", [(1,), (3,), (2, 1), ()])
def test_wrong_wrench_shape_raises_dimension_error(shape: tuple[int, ...]) -> None:
    with pytest.raises(DimensionError, match=r"tau must have shape \(2,\)"):
        ALLOCATOR.allocate(np.zeros(shape))


def test_no_thrusters_raises_dimension_error() -> None:
    with pytest.raises(DimensionError, match="at least one thruster"):
        Allocator([])


def test_jets_on_the_centre_line_cannot_yaw() -> None:
    # given two forward jets on the centre line: L has rank 1
    jets = [
        ThrusterSpec(name=f"j{i}", channel=i, x_m=x, y_m=0.0, max_forward_n=1, max_reverse_n=1)
        for i, x in ((1, 0.1), (2, -0.1))
    ]
    with pytest.raises(DimensionError, match="cannot produce both surge force and yaw moment"):
        Allocator(jets)


# ---------------------------------------------------------------- wrench boxes


def test_the_thruster_box_is_allocatable() -> None:
    # given the box F_u in [-2, 3] N, F_r in [-0.1, 0.1] N m (inside the closed form)
    ok, _ = ALLOCATOR.wrench_box_is_allocatable(np.array([-2.0, -0.1]), np.array([3.0, 0.1]))
    assert ok


def test_the_paper_box_is_not_allocatable_and_the_corner_saturates() -> None:
    # given the paper's +-4 box, far beyond 0.36 N m of yaw
    lo, hi = np.array([-4.0, -4.0]), np.array([4.0, 4.0])
    ok, corner = ALLOCATOR.wrench_box_is_allocatable(lo, hi)
    assert not ok
    corners = [[a, b] for a in (-4.0, 4.0) for b in (-4.0, 4.0)]
    assert corner.tolist() in corners, f"want one of {corners}, got {corner}"
    assert ALLOCATOR.allocate(corner).saturated
    assert not _feasible(corner)


def test_a_box_beyond_pure_yaw_capacity_but_inside_the_envelope_is_allocatable() -> None:
    # every corner of F_u in [0.35, 0.45], F_r in [0.33, 0.35] is producible (the
    # closed form allows F_u in [0.3, 0.5] at 0.35 N m), so by convexity the whole box is
    lo, hi = np.array([0.35, 0.33]), np.array([0.45, 0.35])
    for wanted in ([0.35, 0.33], [0.35, 0.35], [0.45, 0.33], [0.45, 0.35]):
        assert _feasible(np.array(wanted))
    ok, corner = ALLOCATOR.wrench_box_is_allocatable(lo, hi)
    assert ok, f"want the box allocatable, got corner {corner} rejected"


@pytest.mark.parametrize(
    ("lo", "hi", "want"),
    [
        ([-3.2, 0.0], [4.0, 0.0], True),  # the full surge range, no yaw
        ([0.0, -0.32], [0.0, 0.32], True),  # the full pure-yaw range
        ([-2.0, -0.1], [3.1, 0.1], False),  # 3.1 N with 0.1 N m needs S = 1.05 + P = 2.05
        ([-2.5, -0.1], [3.0, 0.1], False),  # -2.5 N with 0.1 N m needs S = -1.75
        ([-2.0, -0.1], [3.0, 0.2], False),  # only the F_r = 0.2 corners fail
        ([-1.0, -0.1], [3.5, 0.1], False),  # only the F_u = 3.5 corners fail
        ([-3.0, -0.02], [-1.0, 0.0], True),
    ],
)
def test_wrench_box_answer_agrees_with_the_closed_form(
    lo: list[float], hi: list[float], want: bool
) -> None:
    corners = [np.array([a, b]) for a in (lo[0], hi[0]) for b in (lo[1], hi[1])]
    assert all(_feasible(c, margin=-1e-12) for c in corners) == want
    ok, corner = ALLOCATOR.wrench_box_is_allocatable(np.array(lo), np.array(hi))
    assert ok == want, f"want {want}, got {ok} (corner {corner})"
    if not ok:
        assert not _feasible(corner)


# ---------------------------------------------------------------- the float path
# Allocator.allocate_floats is the per-step path of the control chain; Allocator.allocate,
# the vectorised implementation, is the reference it must reproduce: thrusts, achieved
# and unallocated wrench to 1e-12, the same saturation, and (through the PWM map) the
# same integer pulses. Every failure names its seed and the wrench.


def _random_jets(rng: np.random.Generator) -> list[ThrusterSpec]:
    """2-6 jets anywhere, pointing anywhere, some with no reverse thrust at all."""
    jets = []
    for i in range(int(rng.integers(2, 7))):
        angle = float(rng.choice([0.0, 180.0, 90.0, -90.0, float(rng.uniform(-180.0, 180.0))]))
        jets.append(
            ThrusterSpec(
                name=f"j{i}",
                channel=i + 1,
                x_m=float(rng.uniform(-0.3, 0.3)),
                y_m=float(rng.uniform(-0.3, 0.3)),
                angle_deg=angle,
                max_forward_n=float(rng.uniform(0.2, 3.0)),
                max_reverse_n=float(rng.choice([0.0, float(rng.uniform(0.1, 3.0))])),
                reversed=bool(rng.integers(2)),
            )
        )
    return jets


def _random_wrenches(rng: np.random.Generator, allocator: Allocator, count: int) -> FloatArray:
    """Wrenches of every kind the chain can ask for: producible ones, ones on the edge of
    the envelope (every jet at a limit, and 1e-10 either side of it), saturating ones,
    huge, tiny (about the 1e-12 and 1e-9 thresholds), one axis only, non-finite, and
    ones whose exact split puts a jet on its limit."""
    lo, hi = allocator.lower_n, allocator.upper_n
    capacity = np.abs(allocator.L) @ np.maximum(hi, -lo)
    taus = np.empty((count, 2))
    for k in range(count):
        kind = int(rng.integers(8))
        if kind == 0:
            tau = allocator.L @ rng.uniform(lo, hi)
        elif kind == 1:
            corner = np.where(rng.integers(2, size=lo.size) == 1, hi, lo)
            tau = allocator.L @ corner * (1.0 + float(rng.choice([0.0, 1e-10, -1e-10])))
        elif kind == 2:
            tau = rng.uniform(-2.0, 2.0, size=2) * capacity
        elif kind == 3:
            tau = rng.choice([-1.0, 1.0], size=2) * 10.0 ** rng.uniform(3.0, 300.0, size=2)
        elif kind == 4:
            tau = rng.choice([-1.0, 1.0], size=2) * 10.0 ** rng.uniform(-14.0, -8.0, size=2)
        elif kind == 5:
            tau = np.zeros(2)
            tau[int(rng.integers(2))] = rng.uniform(-1.5, 1.5) * capacity.max()
        elif kind == 6:
            tau = rng.uniform(-1.5, 1.5, size=2) * capacity
            tau[int(rng.integers(2))] = rng.choice([math.nan, math.inf, -math.inf])
        else:
            u = rng.uniform(lo, hi)
            j = int(rng.integers(lo.size))
            u[j] = hi[j] if rng.integers(2) else lo[j]
            tau = allocator.L @ u
        taus[k] = tau
    return taus


def _assert_float_path_is_the_reference(
    allocator: Allocator, taus: FloatArray, seed: int
) -> list[tuple[FloatArray, tuple[float, ...]]]:
    """Check every wrench; return (reference thrust, float-path thrust) of each."""
    lower, upper = allocator.lower_n.tolist(), allocator.upper_n.tolist()
    thrusts = []
    for k, tau in enumerate(taus):
        ref = allocator.allocate(tau)
        fast = allocator.allocate_floats(float(tau[0]), float(tau[1]))
        where = f"seed {seed}, wrench {k}: tau = {tau.tolist()!r}"
        assert len(fast.thrust_n) == ref.thrust_n.size, where
        np.testing.assert_allclose(fast.thrust_n, ref.thrust_n, rtol=0, atol=1e-12, err_msg=where)
        np.testing.assert_allclose(fast.achieved, ref.achieved, rtol=0, atol=1e-12, err_msg=where)
        # (a huge wrench leaves a huge remainder: the same to its last ulps)
        np.testing.assert_allclose(
            fast.unallocated, ref.unallocated, rtol=1e-15, atol=1e-12, err_msg=where
        )
        assert fast.saturated == ref.saturated, where
        assert all(lo <= t <= hi for t, lo, hi in zip(fast.thrust_n, lower, upper, strict=True)), (
            f"{where}: want thrust in [{lower}, {upper}], got {fast.thrust_n}"
        )
        thrusts.append((ref.thrust_n, fast.thrust_n))
    return thrusts


@pytest.mark.parametrize("seed", [1401, 1402])
def test_float_path_gives_the_reference_allocation_and_pulses_for_the_shipped_jets(
    seed: int,
) -> None:
    # given the four jets of vehicle.toml and 1000 seeded wrenches of every kind
    rng = np.random.default_rng(seed)
    taus = _random_wrenches(rng, ALLOCATOR, 1000)
    # then the float path allocates each as the vectorised reference does
    thrusts = _assert_float_path_is_the_reference(ALLOCATOR, taus, seed)
    # and through the PWM map the pulses are the same integers
    jets = VEHICLE.thrusters
    limits = ([j.max_forward_n for j in jets], [j.max_reverse_n for j in jets])
    flips = [j.reversed for j in jets]
    maps = [VEHICLE.pwm.for_jet(j.max_forward_n, j.max_reverse_n, j.reversed) for j in jets]
    for k, (ref, fast) in enumerate(thrusts):
        want = VEHICLE.pwm.thrust_to_pwm(ref, *limits, flips).tolist()
        got = [m.pulse_us(t) for m, t in zip(maps, fast, strict=True)]
        assert got == want, f"seed {seed}, wrench {k}: tau = {taus[k].tolist()!r}"


@pytest.mark.parametrize("seed", range(1410, 1426))
def test_float_path_gives_the_reference_allocation_for_any_geometry(seed: int) -> None:
    # given a random set of 2-6 jets (any position, angle and limits, some reverse-less)
    rng = np.random.default_rng(seed)
    jets = _random_jets(rng)
    while np.linalg.matrix_rank(effectiveness_matrix(jets)) < 2:
        jets = _random_jets(rng)
    allocator = Allocator(jets)
    # then on 100 seeded wrenches of every kind the float path is the reference
    _assert_float_path_is_the_reference(allocator, _random_wrenches(rng, allocator, 100), seed)


@pytest.mark.parametrize(
    "tau",
    [
        [0.0, 0.0],
        [-0.0, -0.0],
        [4.0, 0.0],
        [-3.2, 0.0],
        [0.4, 0.36],
        [0.4, -0.36],
        [4.0, 0.3],
        [1.0, 0.33],
        [0.0, 0.36],
        [5.0, 4.0],
        [1e300, -1e300],
        [math.nan, 0.1],
        [math.inf, -math.inf],
        [1.6, 0.0],  # every jet at 0.4 N, the knot whose pulse is a rounding tie
    ],
)
def test_float_path_on_the_closed_form_cases(tau: list[float]) -> None:
    _assert_float_path_is_the_reference(ALLOCATOR, np.array([tau]), seed=0)
    fast = ALLOCATOR.allocate_floats(tau[0], tau[1])
    assert isinstance(fast.thrust_n, tuple)
    assert all(type(t) is float for t in (*fast.thrust_n, *fast.achieved, *fast.unallocated))
