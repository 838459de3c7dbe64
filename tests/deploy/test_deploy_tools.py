"""The deployment tools: the armhf check's refusal lines, the instruction-window counter."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
SETPRIV = shutil.which("setpriv")


@pytest.mark.skipif(os.geteuid() == 0 and SETPRIV is None, reason="needs setpriv to drop root")
def test_check_armhf_without_root_says_so_in_one_line_and_exits_2():
    cmd = ["bash", "-s"]  # the script on stdin: the unprivileged user need not read the tree
    if os.geteuid() == 0:
        cmd = [SETPRIV, "--reuid=65534", "--regid=65534", "--clear-groups", *cmd]
    r = subprocess.run(
        cmd,
        input=(DEPLOY / "check-armhf.sh").read_text(),
        capture_output=True,
        text=True,
        timeout=30,
        cwd="/",
        env={"PATH": os.environ.get("PATH", "/usr/bin:/bin")},
    )
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "check-armhf: cannot run: needs root (debootstrap, chroot, binfmt_misc); "
        "run it as root or with sudo"
    ]


QEMU_X86 = shutil.which("qemu-x86_64")
CC = shutil.which("gcc") or shutil.which("cc")


@pytest.mark.skipif(
    QEMU_X86 is None or CC is None, reason="needs qemu-x86_64 (Debian qemu-user) and a C compiler"
)
def test_instruction_window_plugin_counts_between_the_marks(tmp_path):
    so = tmp_path / "w.so"
    subprocess.run(
        [CC, "-shared", "-fPIC", "-O2", "-o", str(so), str(DEPLOY / "qemu_insn_window.c")],
        check=True,
    )
    # windows: 3 empty, then 3 with a loop of 2000 iterations, then 3 with 20000
    prog = (
        "import os\n"
        "B, E = 0x4D430012, 0x4D450012\n"
        "def work(n):\n"
        "    s = 0\n"
        "    for i in range(n):\n"
        "        s += i\n"
        "    return s\n"
        "old = os.umask(0o022)\n"
        "for n in (0, 0, 0, 2000, 2000, 2000, 20000, 20000, 20000):\n"
        "    os.umask(B); work(n); os.umask(E)\n"
        "os.umask(E)\n"  # an end without a begin is ignored
        "os.umask(old)\n"
    )
    log = tmp_path / "log"
    subprocess.run(
        [
            QEMU_X86,
            "-plugin",
            f"{so},nr=95",
            "-d",
            "plugin",
            "-D",
            str(log),
            os.path.realpath(sys.executable),
            "-S",
            "-c",
            prog,
        ],
        check=True,
        timeout=120,
    )
    line = next(ln for ln in log.read_text().splitlines() if ln.startswith("mcr-insn-window:"))
    counts = [int(c) for c in line.split("counts=")[1].split(",")]
    assert len(counts) == 9
    empty, small, big = counts[0:3], counts[3:6], counts[6:9]
    assert 0 < max(empty) < min(small) < min(big)
    # the loop body's cost scales with n: (big - empty) / (small - empty) close to 10
    per_small = min(small) - min(empty)
    per_big = min(big) - min(empty)
    assert 9.0 < per_big / per_small < 11.0
