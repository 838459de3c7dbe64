"""``mcr bench log``: what logging at full loop rate costs the companion.

A synthetic 500 Hz flight (:mod:`firmware.logs.synthetic`: IMU + TELEMETRY every tick,
mag 100 Hz, baro 50 Hz, position 20 Hz, TIMING 1 Hz) goes through the real ring and the
companion's record pump twice, as fast as the CPU allows: once with no service, once with
the MCAP logger (flush + fsync every ``--flush-s`` of flight time, zstd). The difference of
the process CPU time, divided by the flight's duration, is the logger's share of one core
at full rate (the issue's budget: 15 %). Also reported: MB per minute of flight, encode
cost per message, and the wall time of the slowest flush (write + fsync), which is how long
the companion can be busy in one go.

The RT loop does not share any of this work: it only writes ring slots, which it does with
or without a logger; a slow companion loses records (counted), it never delays the loop.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

from firmware.companion.logger import McapLogger
from firmware.logs.synthetic import RATE_HZ, SyntheticFlight


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--duration", type=float, default=60.0, help="flight seconds to log")
    p.add_argument("--flush-s", type=float, default=1.0, help="logger flush interval (s)")
    p.add_argument("--dir", default=None, help="log directory (default: a temporary one)")
    p.add_argument("--keep", action="store_true", help="keep the log file")


class _TimedLogger(McapLogger):
    """The logger, with the wall time of its slowest poll (a flush) recorded."""

    max_poll_s = 0.0

    def poll(self, now_ns: int) -> None:
        t = time.perf_counter()
        super().poll(now_ns)
        dt = time.perf_counter() - t
        if dt > self.max_poll_s:
            self.max_poll_s = dt


def _run(services: list, seconds: float) -> tuple[float, float, int]:
    fl = SyntheticFlight(services)
    fl.start()
    c0, w0 = time.process_time(), time.perf_counter()
    fl.run(seconds)
    fl.close()
    return time.process_time() - c0, time.perf_counter() - w0, fl.records


def run(args: argparse.Namespace) -> dict[str, object]:
    seconds = float(args.duration)
    tmp = args.dir or tempfile.mkdtemp(prefix="mcr-bench-log-")
    try:
        base_cpu, base_wall, records = _run([], seconds)
        lg = _TimedLogger(tmp, flush_interval_s=args.flush_s)
        log_cpu, log_wall, _ = _run([lg], seconds)
        size = os.path.getsize(lg.status.path)
        messages = lg.status.messages_written
        path = lg.status.path
    finally:
        if not args.keep and args.dir is None:
            shutil.rmtree(tmp, ignore_errors=True)
    logger_cpu = max(0.0, log_cpu - base_cpu)
    return {
        "flight_s": seconds,
        "loop_rate_hz": RATE_HZ,
        "records": records,
        "messages_logged": messages,
        "logger_cpu_s": round(logger_cpu, 4),
        "logger_cpu_share_of_one_core": round(logger_cpu / seconds, 5),
        "budget_share": 0.15,
        "within_budget": logger_cpu / seconds <= 0.15,
        "pump_and_ring_cpu_share": round(base_cpu / seconds, 5),
        "us_per_message": round(1e6 * logger_cpu / max(1, messages), 3),
        "mb_per_min": round(size / 1e6 / (seconds / 60.0), 3),
        "file_bytes": size,
        "slowest_flush_ms": round(1e3 * lg.max_poll_s, 3),
        "flush_interval_s": args.flush_s,
        "wall_s": round(log_wall + base_wall, 3),
        "log_file": path if args.keep or args.dir else None,
    }
