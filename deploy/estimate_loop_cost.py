#!/usr/bin/env python3
"""Estimate the firmware step cost (one ``FlightLoop.tick()``) on the board's Cortex-A8 at 720 MHz.

Method (what is measured, what is assumed):

1. **ARM instructions per tick, measured.** The tick runs in Debian bookworm armhf's own
   CPython 3.11 (the interpreter, numpy and libraries the board runs, from the root that
   ``deploy/check-armhf.sh`` builds) under ``qemu-arm`` with a TCG plugin
   (``deploy/qemu_insn_window.c``) that counts the guest instructions executed between two
   marker system calls around each tick (``deploy/loop_workload.py``: a lockstep
   hover-recovery flight, measured after release, in flying mode). The marks' own cost
   (empty windows) is subtracted. This count is exact for the ARMv7 code path; it does not
   depend on the emulator's speed.
2. **x86-64 instructions per tick, measured** the same way under ``qemu-x86_64`` with the
   host's CPython, and the host's native time per tick: the host's effective IPC, a sanity
   check of the method (a modern out-of-order x86 runs CPython at IPC 2-4).
3. **Cortex-A8 cycles per instruction, assumed**: 2.0 nominal, 1.5-3.0 range. Basis: the
   Cortex-A8's measured CPI on SPECint2000 (Hennessy & Patterson, *Computer Architecture*,
   5th ed., sec. 3.13, fig. 3.39) is about 1.3-2.5 for most programs (pipeline stalls on
   top of the dual-issue base of 0.5), more for cache-missing ones; an interpreter is
   branchy (13-stage pipeline, mispredict penalty 13 cycles) and the OMAP3's L2 is 256 KiB,
   so the upper end is the planning figure.

time on the board = ARM instructions x CPI / 720 MHz; compared with the loop period
(2 ms at 500 Hz). "Fits with margin" here means the pessimistic (CPI 3.0) p99 tick uses at
most half of the period, leaving the rest for the sensor bus transfers (``mcr bench hal``),
the companion process (MAVLink, logging: the Overo has one core) and the kernel.

Run as root after ``deploy/check-armhf.sh`` (it needs the root's venv):
``python3 deploy/estimate_loop_cost.py [--json]``. Needs gcc and Debian's ``qemu-user``
(``qemu-arm`` with plugin support; ``qemu-user-static`` cannot load plugins).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import site
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent
PLUGIN_SRC = HERE / "qemu_insn_window.c"
WORKLOAD = HERE / "loop_workload.py"
X86_64_NR_UMASK = 95
A8_MHZ = 720.0
CPI_NOMINAL = 2.0
CPI_RANGE = (1.5, 3.0)


class EstimateError(Exception):
    """A tool or input the estimate needs is missing."""


def build_plugin(cache: Path) -> Path:
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        raise EstimateError("no C compiler to build the qemu plugin (apt-get install gcc)")
    out = cache / "qemu_insn_window.so"
    if not out.exists() or out.stat().st_mtime < PLUGIN_SRC.stat().st_mtime:
        cache.mkdir(parents=True, exist_ok=True)
        subprocess.run(
            [gcc, "-shared", "-fPIC", "-O2", "-o", str(out), str(PLUGIN_SRC)], check=True
        )
    return out


def parse_windows(log: Path) -> list[int]:
    for line in log.read_text().splitlines():
        if line.startswith("mcr-insn-window:"):
            counts = line.split("counts=", 1)[1].strip()
            return [int(c) for c in counts.split(",") if c]
    raise EstimateError(f"the qemu plugin printed no counts (log {log})")


def run_counted(
    cmd: list[str], env: dict[str, str], ticks: int, empty: int, log: Path, extra: list[str]
) -> tuple[list[int], dict]:
    """Run the workload under qemu with the plugin; per-tick counts net of the marks' cost."""
    proc = subprocess.run(
        [*cmd, str(WORKLOAD), "--ticks", str(ticks), "--empty", str(empty), *extra],
        env=env,
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise EstimateError(f"{' '.join(cmd[:1])} workload failed: {proc.stderr.strip()[-400:]}")
    info = json.loads(proc.stdout.strip().splitlines()[-1])
    w = parse_windows(log)
    n = info["windows"]
    if len(w) != n + empty:
        raise EstimateError(f"expected {n + empty} windows, got {len(w)}")
    marks = statistics.median(w[n:])
    return [c - marks for c in w[:n]], info | {"marks_insn": marks}


def dist(xs: list[float]) -> dict[str, float]:
    s = sorted(xs)
    return {
        "mean": statistics.fmean(s),
        "p50": s[len(s) // 2],
        "p99": s[min(len(s) - 1, int(0.99 * len(s)))],
        "max": s[-1],
    }


def host_mhz() -> float | None:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("cpu MHz"):
                return float(line.split(":")[1])
    except OSError:
        pass
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--root",
        type=Path,
        default=Path(os.environ.get("MCR_ARMHF_CACHE", "/var/cache/mcr-armhf")) / "bookworm-armhf",
        help="armhf root made by deploy/check-armhf.sh",
    )
    ap.add_argument("--ticks", type=int, default=1000, help="measured ticks (default 1000)")
    ap.add_argument("--warmup-s", type=float, default=1.0, help="flight time before (s)")
    ap.add_argument("--rate-hz", type=float, default=500.0)
    ap.add_argument("--json", action="store_true", help="print only the JSON result")
    args = ap.parse_args(argv)
    try:
        result = estimate(args)
    except EstimateError as exc:
        print(f"estimate_loop_cost: error: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(result))
    else:
        print(json.dumps(result, indent=2))
        print(result["verdict"])
    return 0


def estimate(args: argparse.Namespace) -> dict:
    root: Path = args.root
    py_arm = root / "usr/bin/python3.11"
    venv_site = root / "opt/mcr/venv/lib/python3.11/site-packages"
    if not py_arm.exists() or not venv_site.is_dir():
        raise EstimateError(f"no armhf root with the project at {root} (run deploy/check-armhf.sh)")
    qemu_arm = shutil.which("qemu-arm")
    qemu_x86 = shutil.which("qemu-x86_64")
    if qemu_arm is None or qemu_x86 is None:
        raise EstimateError(
            "qemu-arm / qemu-x86_64 with plugin support missing "
            "(apt-get install --no-install-recommends qemu-user)"
        )
    cache = Path(os.environ.get("MCR_ARMHF_CACHE", "/var/cache/mcr-armhf"))
    plugin = build_plugin(cache)
    ticks, empty = args.ticks, 200
    wl = ["--warmup-s", str(args.warmup_s)]
    base_env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    base_env |= {"PYTHONDONTWRITEBYTECODE": "1", "PYTHONNOUSERSITE": "1", "LANG": "C.UTF-8"}

    # Debian's alternatives (libblas.so.3 for numpy) are absolute symlinks, which the kernel
    # resolves on the host, not in the root: give the guest loader their real directories.
    alt_dirs = sorted(
        {
            str(root / os.path.dirname(os.readlink(a)).lstrip("/"))
            for a in (root / "etc/alternatives").iterdir()
            if a.is_symlink() and ".so" in a.name
        }
    )
    with tempfile.TemporaryDirectory() as tmp:
        arm_log = Path(tmp) / "arm.log"
        arm, arm_info = run_counted(
            [
                qemu_arm,
                "-L",
                str(root),
                "-E",
                "LD_LIBRARY_PATH=" + ":".join(alt_dirs),
                "-plugin",
                str(plugin),
                "-d",
                "plugin",
                "-D",
                str(arm_log),
                str(py_arm),
            ],
            base_env | {"PYTHONPATH": str(venv_site)},
            ticks,
            empty,
            arm_log,
            wl,
        )
        comp_log = Path(tmp) / "companion.log"
        comp, comp_info = run_counted(
            [
                qemu_arm,
                "-L",
                str(root),
                "-E",
                "LD_LIBRARY_PATH=" + ":".join(alt_dirs),
                "-plugin",
                str(plugin),
                "-d",
                "plugin",
                "-D",
                str(comp_log),
                str(py_arm),
            ],
            base_env | {"PYTHONPATH": str(venv_site)},
            ticks,
            empty,
            comp_log,
            [*wl, "--measure", "companion"],
        )
        # host interpreter: the one running this script, with the source tree and its packages
        host_path = os.pathsep.join([str(SRC), *site.getsitepackages()])
        real_py = os.path.realpath(sys.executable)
        x86_log = Path(tmp) / "x86.log"
        x86, x86_info = run_counted(
            [
                qemu_x86,
                "-plugin",
                f"{plugin},nr={X86_64_NR_UMASK}",
                "-d",
                "plugin",
                "-D",
                str(x86_log),
                real_py,
            ],
            base_env | {"PYTHONPATH": host_path},
            ticks,
            empty,
            x86_log,
            wl,
        )
    native = subprocess.run(
        [real_py, str(WORKLOAD), "--ticks", str(ticks), "--empty", "0", *wl],
        env=base_env | {"PYTHONPATH": host_path},
        capture_output=True,
        text=True,
        check=True,
    )
    native_info = json.loads(native.stdout.strip().splitlines()[-1])
    if arm_info["mode"] != "flying" or x86_info["mode"] != "flying":
        raise EstimateError(f"the measured ticks were not in flight (mode {arm_info['mode']})")

    arm_d, x86_d = dist(arm), dist(x86)
    # ticks that carry the slower sensors' updates (mag, baro, position) stand out
    heavy = [c for c in arm if c > 1.5 * arm_d["p50"]]
    light = [c for c in arm if c <= 1.5 * arm_d["p50"]]
    classes = {
        "base_ticks": {
            "fraction": round(len(light) / len(arm), 3),
            "mean_insn": round(statistics.fmean(light)) if light else None,
        },
        "heavy_ticks": {
            "fraction": round(len(heavy) / len(arm), 3),
            "mean_insn": round(statistics.fmean(heavy)) if heavy else None,
        },
    }
    bench = None
    mcr = shutil.which("mcr", path=os.path.dirname(sys.executable)) or shutil.which("mcr")
    if mcr is not None:
        b = subprocess.run([mcr, "bench", "loop", "--json"], capture_output=True, text=True)
        if b.returncode == 0:
            bench = json.loads(b.stdout.strip().splitlines()[-1]).get("step_us")
    period_us = 1e6 / args.rate_hz
    mhz = host_mhz()
    host_ns = native_info["wall_ns_p50"]

    def board_us(insn: float, cpi: float) -> float:
        return insn * cpi / A8_MHZ

    board = {}
    for label, cpi in (
        ("optimistic", CPI_RANGE[0]),
        ("nominal", CPI_NOMINAL),
        ("pessimistic", CPI_RANGE[1]),
    ):
        board[label] = {
            "cpi": cpi,
            "tick_us": {k: round(board_us(v, cpi), 1) for k, v in arm_d.items()},
            "period_fraction_p99": round(board_us(arm_d["p99"], cpi) / period_us, 3),
            "period_fraction_mean": round(board_us(arm_d["mean"], cpi) / period_us, 3),
        }
    pess = board["pessimistic"]
    # the companion (MCAP logger draining the ring) on the same single core, per loop tick
    comp_per_tick = statistics.fmean(comp) / comp_info["pump_every"]
    for b in board.values():
        b["companion_us_per_tick"] = round(board_us(comp_per_tick, b["cpi"]), 1)
        b["cpu_load_rt_plus_companion"] = round(
            board_us(arm_d["mean"] + comp_per_tick, b["cpi"]) / period_us, 3
        )
    fits = pess["period_fraction_p99"] <= 0.5 and pess["cpu_load_rt_plus_companion"] <= 0.7
    fits_at_all = pess["tick_us"]["max"] < period_us
    verdict = (
        f"{args.rate_hz:g} Hz: tick p99 {board['nominal']['tick_us']['p99']:.0f} us nominal, "
        f"{pess['tick_us']['p99']:.0f} us pessimistic (max {pess['tick_us']['max']:.0f} us) "
        f"of a {period_us:.0f} us period; CPU load with the companion "
        f"{board['nominal']['cpu_load_rt_plus_companion']:.0%} nominal, "
        f"{pess['cpu_load_rt_plus_companion']:.0%} pessimistic -> "
        + (
            "fits with margin (pessimistic p99 <= 50% of the period, load <= 70%)"
            if fits
            else "fits without margin"
            if fits_at_all
            else "does NOT fit"
        )
    )
    return {
        "method": "ARM instructions per tick counted under qemu-arm (TCG plugin, Debian armhf "
        "CPython) x assumed Cortex-A8 CPI / 720 MHz",
        "ticks": ticks,
        "warmup_s": args.warmup_s,
        "armhf_python": arm_info["python"],
        "host_python": native_info["python"],
        "arm_insn_per_tick": {k: round(v) for k, v in arm_d.items()},
        "x86_64_insn_per_tick": {k: round(v) for k, v in x86_d.items()},
        "arm_tick_classes": classes,
        "arm_companion_insn_per_poll": {k: round(v) for k, v in dist(comp).items()},
        "companion_pump_every_ticks": comp_info["pump_every"],
        "arm_over_x86_insn": round(arm_d["mean"] / x86_d["mean"], 3),
        "host_native_us_per_tick_p50": round(host_ns / 1000.0, 2),
        "host_bench_loop_step_us": bench,  # `mcr bench loop --json` on the host, for comparison
        "host_mhz": mhz,
        "host_effective_ipc": round(x86_d["p50"] / (host_ns * 1e-3 * mhz), 2) if mhz else None,
        "board_mhz": A8_MHZ,
        "board": board,
        "period_us": period_us,
        "fits_with_margin": fits,
        "verdict": verdict,
        "host": platform.node(),
    }


if __name__ == "__main__":
    sys.exit(main())
