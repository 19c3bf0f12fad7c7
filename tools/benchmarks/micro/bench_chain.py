#!/usr/bin/env python3
"""Allocation + PWM for the four jets, and the control step after the MPC solve: the
float path against the vectorised reference, in one process.

    python tools/benchmarks/micro/bench_chain.py [--steps N] [--random N] [--seed S]
        [--block B] [--json]

The wrenches are the ones the robot flies: a closed-loop TRACK run of the shipped
configuration (config/autopilot.toml, the parts the node flies from
``asr_autopilot.node.build.control_parts``, the loop closed on the MPC's own
prediction), plus N seeded random wrenches up to twice what the jets can give, so
that most saturate (yaw first, then surge). Both paths run on the same wrenches in
alternating blocks (``--block``, 25: one path on a block, then the other on the same
block, the first one alternating), each call timed on its own with
time.perf_counter_ns; the first 50 wrenches are a warm-up.

- ``alloc_pwm``: ``Allocator.allocate_floats`` + ``JetPwm.pulse_us`` per jet, against
  ``Allocator.allocate`` + ``PwmMap.thrust_to_pwm`` (the code before issue 14), on the
  flown wrenches;
- ``alloc_pwm_saturating``: the same on the random wrenches;
- ``chain_after_mpc``: ``ControlChain.command`` against ``ControlChain.reference_command``,
  that is ``ControlChain.step`` without the MPC solve (allocation, PWM, the applied
  wrench and the Command), on the flown MPC steps;
- ``chain_after_mpc_interleaved``: the same with blocks of one, each call right after
  the other path's, as in a flown step where it comes right after the MPC's solve: the
  caches hold the other code's data, which costs the float path most.

Prints medians and p99 in microseconds and the ratio of the medians (reference / fast);
``--json`` prints them as one JSON object. Exit status 1 if any pulse differs between
the two paths.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from asr_autopilot.control.chain import ControlChain
from asr_autopilot.control.mpc import MpcResult
from asr_autopilot.errors import AsrError
from asr_autopilot.estimation import known_nav_state
from asr_autopilot.guidance.modes import TrackMode
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES
from asr_autopilot.node.build import control_parts
from asr_autopilot.node.control_input import control_input
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store

FloatArray = npt.NDArray[np.float64]
WARMUP = 50
T = TypeVar("T")


def flown(steps: int, path: str) -> tuple[ControlChain, list[MpcResult]]:
    """The chain of the shipped configuration and the MPC steps of a closed-loop run."""
    config = load_autopilot(config_dir() / "autopilot.toml")
    params = make_store(config, None)
    chosen = params.set("TRK_PATH", SCENARIO_NAMES.index(path))
    if not chosen.accepted:
        raise AsrError(chosen.detail or chosen.message)
    parts = control_parts(config, params)
    chain, mpc = parts.chain, params.settings("mpc")
    guidance = TrackMode(parts.modes)
    guidance.start(0.0, known_nav_state(np.zeros(5)))
    x = np.zeros(5)
    results = []
    for k in range(steps):
        nav = known_nav_state(x)
        target = guidance.target(k * mpc.dt_s, nav)
        assert target is not None
        result = chain.step(control_input(nav), target.window).mpc
        assert result is not None
        results.append(result)
        chain.prepare()
        x = result.predicted_states[0]
    return chain, results


def _time_pair(
    fast: Callable[[T], tuple[int, ...]],
    reference: Callable[[T], tuple[int, ...]],
    inputs: Sequence[T],
    block: int,
) -> tuple[list[float], list[float], int]:
    """Per-call times (us) of both paths on every input, and on how many the pulses differ.

    The inputs go in blocks of ``block``: each block through one path, then the same
    block through the other, the first path alternating from block to block, so a drift
    of the machine's speed hits both alike. With ``block = 1`` every call comes right
    after the other path's call.
    """
    clock = time.perf_counter_ns
    t_fast: list[float] = []
    t_ref: list[float] = []
    pulses: dict[str, list[tuple[int, ...]]] = {"fast": [], "reference": []}
    for b, first in enumerate(range(0, len(inputs), block)):
        chunk = inputs[first : first + block]
        order = (("fast", fast, t_fast), ("reference", reference, t_ref))
        for name, path, times in order if b % 2 == 0 else order[::-1]:
            for k, item in enumerate(chunk, start=first):
                start = clock()
                out = path(item)
                end = clock()
                pulses[name].append(out)
                if k >= WARMUP:
                    times.append((end - start) / 1e3)
    mismatches = sum(f != r for f, r in zip(pulses["fast"], pulses["reference"], strict=True))
    return t_fast, t_ref, mismatches


def _summary(t_fast: list[float], t_ref: list[float]) -> dict[str, float]:
    fast_med, ref_med = statistics.median(t_fast), statistics.median(t_ref)
    return {
        "count": len(t_fast),
        "fast_median_us": fast_med,
        "fast_p99_us": float(np.percentile(t_fast, 99)),
        "reference_median_us": ref_med,
        "reference_p99_us": float(np.percentile(t_ref, 99)),
        "ratio_median": ref_med / fast_med,
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point: print (or ``--json``) the medians, p99s and ratios."""
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--steps", type=int, default=2000, help="closed-loop steps (default 2000)")
    p.add_argument("--random", type=int, default=2000, help="random wrenches (default 2000)")
    p.add_argument("--seed", type=int, default=14, help="seed of the random wrenches")
    p.add_argument("--path", default="line-y3", help="TRACK path (default line-y3)")
    p.add_argument("--block", type=int, default=25, help="inputs per timed block (default 25)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args = p.parse_args(argv)

    chain, results = flown(args.steps, args.path)
    allocator, vehicle = chain.allocator, chain.vehicle
    jets = vehicle.thrusters
    maps = [vehicle.pwm.for_jet(j.max_forward_n, j.max_reverse_n, j.reversed) for j in jets]
    fwd = np.array([j.max_forward_n for j in jets])
    rev = np.array([j.max_reverse_n for j in jets])
    flip = np.array([j.reversed for j in jets])

    def fast(tau: FloatArray) -> tuple[int, ...]:
        f_u, f_r = tau.tolist()
        thrust = allocator.allocate_floats(f_u, f_r).thrust_n
        return tuple([m.pulse_us(t) for m, t in zip(maps, thrust, strict=True)])

    def reference(tau: FloatArray) -> tuple[int, ...]:
        thrust = allocator.allocate(tau).thrust_n
        return tuple(vehicle.pwm.thrust_to_pwm(thrust, fwd, rev, flip).tolist())

    rng = np.random.default_rng(args.seed)
    capacity = np.abs(allocator.L) @ np.maximum(allocator.upper_n, -allocator.lower_n)
    random_taus = list(rng.uniform(-2.0, 2.0, size=(args.random, 2)) * capacity)
    flown_taus = [r.tau for r in results]

    a_fast, a_ref, a_bad = _time_pair(fast, reference, flown_taus, args.block)
    s_fast, s_ref, s_bad = _time_pair(fast, reference, random_taus, args.block)
    c_fast, c_ref, c_bad = _time_pair(
        lambda r: chain.command(r).pulses_us,
        lambda r: chain.reference_command(r).pulses_us,
        results,
        args.block,
    )
    cold_fast, cold_ref, cold_bad = _time_pair(
        lambda r: chain.command(r).pulses_us,
        lambda r: chain.reference_command(r).pulses_us,
        results,
        1,
    )
    applied_equal = all(
        np.array_equal(chain.command(r).tau_applied, chain.reference_command(r).tau_applied)
        for r in results
    )
    saturated = sum(allocator.allocate(t).saturated for t in flown_taus)
    random_saturated = sum(allocator.allocate(t).saturated for t in random_taus)
    out = {
        "jets": len(jets),
        "flown_wrenches": len(flown_taus),
        "flown_saturated": saturated,
        "random_wrenches": len(random_taus),
        "random_saturated": random_saturated,
        "alloc_pwm": _summary(a_fast, a_ref),
        "alloc_pwm_saturating": _summary(s_fast, s_ref),
        "chain_after_mpc": _summary(c_fast, c_ref),
        "chain_after_mpc_interleaved": _summary(cold_fast, cold_ref),
        "pulse_mismatches": a_bad + s_bad + c_bad + cold_bad,
        "applied_wrench_bit_equal": applied_equal,
    }
    if args.json:
        print(json.dumps(out))
    else:
        print(
            f"{len(jets)} jets; {len(flown_taus)} flown wrenches ({saturated} saturated), "
            f"{len(random_taus)} random ones ({random_saturated} saturated); "
            f"the first {WARMUP} not counted"
        )
        for key in (
            "alloc_pwm",
            "alloc_pwm_saturating",
            "chain_after_mpc",
            "chain_after_mpc_interleaved",
        ):
            s = out[key]
            assert isinstance(s, dict)
            print(
                f"{key:27s} fast median {s['fast_median_us']:7.1f} us, p99 "
                f"{s['fast_p99_us']:7.1f} us | reference median {s['reference_median_us']:7.1f}"
                f" us, p99 {s['reference_p99_us']:7.1f} us | ratio {s['ratio_median']:5.1f}x"
            )
        print(f"pulse mismatches {out['pulse_mismatches']}, applied wrench equal {applied_equal}")
    return 0 if out["pulse_mismatches"] == 0 and applied_equal else 1


if __name__ == "__main__":
    sys.exit(main())
