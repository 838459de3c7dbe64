"""``mcr bench sil``: real-time factor of a lockstep SIL flight, everything the default run
does switched on (sensor noise, records to the rings). Target >= 30x on one core."""

from __future__ import annotations

import argparse
import time
from typing import Any


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scenario", default="hover-recovery")
    p.add_argument("--duration", type=float, default=60.0, help="simulated seconds")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeat", type=int, default=1, help="runs; the best is reported")


def run(args: argparse.Namespace) -> dict[str, Any]:
    from firmware.errors import ScenarioError
    from sil.runner import run_scenario
    from sil.scenarios import SCENARIOS

    if args.scenario not in SCENARIOS:
        runner = _external(args.scenario)
        if runner is None:
            raise ScenarioError(f"unknown scenario {args.scenario!r}")
        return runner(args)
    if not args.duration > 0:
        raise ScenarioError("--duration must be > 0")
    best = None
    for _ in range(max(1, args.repeat)):
        t0, c0 = time.perf_counter(), time.process_time()
        summary, flight = run_scenario(args.scenario, args.duration, seed=args.seed)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        simulated = args.duration + flight.scenario.hold_s
        rtf = simulated / wall
        if best is None or rtf > best["real_time_factor"]:
            best = {
                "scenario": args.scenario,
                "simulated_s": simulated,
                "wall_s": round(wall, 4),
                "real_time_factor": round(rtf, 2),
                # simulated seconds per CPU second of this process: the figure when other
                # processes share the cores (wall time then includes their share)
                "cpu_real_time_factor": round(simulated / cpu, 2),
                "physics_hz": flight.backend.options.physics_hz,
                "loop_hz": flight.loop.rate_hz,
                "passed": summary["passed"],
            }
    assert best is not None
    return best


def _external(name: str):  # type: ignore[no-untyped-def]
    """Benchmarks of scenarios that live in other modules (multi-vehicle worlds)."""
    try:
        from sil.grasp_world import GRASP_SCENARIOS, bench_grasp  # type: ignore[attr-defined]
    except ImportError:
        return None
    return bench_grasp if name in GRASP_SCENARIOS else None
