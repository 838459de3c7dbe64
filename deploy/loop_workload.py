"""Workload for the loop-cost estimate: a lockstep hover-recovery flight whose firmware ticks are
marked for an instruction counter (run by deploy/estimate_loop_cost.py, natively or under
qemu with deploy/qemu_insn_window.c loaded).

Each measured ``FlightLoop.tick()`` is wrapped in ``umask(MARK_BEGIN)`` / ``umask(MARK_END)``
system calls (harmless: the low 9 bits of both marks are 022); the plugin counts the guest
instructions between them. ``--empty N`` adds N empty windows (marks with nothing between),
whose count the estimator subtracts as the marks' own cost. The physics step, the scenario
script and the evaluator run outside the windows: on the board the HAL reads the sensors
instead, and the RT process does only ``tick()``.

Prints one JSON line: wall-clock ns per tick, mean and median (of the host or of the emulator,
as it runs; the median is robust to the preemptions of a shared machine), and the Python /
machine it ran on.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from array import array

MARK_BEGIN = 0x4D430012
MARK_END = 0x4D450012


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="hover-recovery")
    ap.add_argument(
        "--warmup-s",
        type=float,
        default=1.0,
        help="flight time after release before the measured ticks (s)",
    )
    ap.add_argument("--ticks", type=int, default=500, help="measured ticks")
    ap.add_argument("--empty", type=int, default=200, help="empty marker windows")
    args = ap.parse_args(argv)

    from sil.runner import Flight
    from sil.scenarios import get_scenario

    flight = Flight(get_scenario(args.scenario), seed=0)
    loop = flight.loop
    while flight.t_s < args.warmup_s:
        flight.step()

    umask = os.umask
    tick = loop.tick
    old = umask(0o022)
    wall = array("q", bytes(8 * args.ticks))  # preallocated: nothing grows inside the loop
    # Flight.step() with the tick marked (same order: physics, script, tick, evaluation)
    be = flight.backend
    script = flight._script
    for i in range(args.ticks):
        be.step()
        now = be.t_ns
        while script and now >= script[0][0]:
            script.pop(0)[1]()
        t0 = time.perf_counter_ns()
        umask(MARK_BEGIN)
        tick()
        umask(MARK_END)
        wall[i] = time.perf_counter_ns() - t0
        flight._evaluate()
    for _ in range(args.empty):
        umask(MARK_BEGIN)
        umask(MARK_END)
    umask(old)
    print(
        json.dumps(
            {
                "ticks": args.ticks,
                "wall_ns_per_tick": sum(wall) / args.ticks,
                "wall_ns_p50": sorted(wall)[args.ticks // 2],
                "machine": platform.machine(),
                "python": platform.python_version(),
                "implementation": sys.implementation.name,
                "t_s": round(flight.t_s, 3),
                "mode": loop.modes.mode.text,
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
