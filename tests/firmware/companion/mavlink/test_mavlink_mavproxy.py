"""A real ground station, MAVProxy (from PyPI), driving real-time SIL over UDP on 127.0.0.1:
connect, fetch all parameters, set one, arm, see attitude."""

from __future__ import annotations

import os
import queue
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from firmware.param_defs import default_table

MAVPROXY = shutil.which("mavproxy.py", path=os.path.dirname(sys.executable))

VEHICLE = """
import argparse, sys
from firmware.companion.process import add_arguments
from firmware.rt.realtime_sil import run_realtime_sil
p = argparse.ArgumentParser(); add_arguments(p)
a = p.parse_args(["--mavlink", "udp:127.0.0.1:%d:0", "--mavlink-state-dir", sys.argv[1],
                  "--no-log", "--duration", "60"])
a.vehicle = "mcr"; a.ground = True; a.priority = 1
sys.exit(run_realtime_sil(a))
"""


def _free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Console:
    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.lines: queue.Queue[str] = queue.Queue()
        self.log: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip())

    def send(self, cmd: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(cmd + "\n")
        self.proc.stdin.flush()

    def expect(self, needle: str, timeout: float = 20.0) -> str:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                continue
            self.log.append(line)
            if needle in line:
                return line
        raise AssertionError(f"MAVProxy never printed {needle!r}; got:\n" +
                             "\n".join(self.log[-40:]))

    def poll_until(self, cmd: str, needle: str, timeout: float) -> str:
        """Repeat ``cmd`` (e.g. a show of a value MAVProxy updates when the vehicle answers)."""
        end = time.monotonic() + timeout
        while True:
            self.send(cmd)
            try:
                return self.expect(needle, 1.0)
            except AssertionError:
                if time.monotonic() > end:
                    raise


@pytest.mark.skipif(MAVPROXY is None, reason="MAVProxy not installed (pip install MAVProxy)")
def test_mavproxy_against_realtime_sil(tmp_path: Path):
    port = _free_udp_port()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    veh = subprocess.Popen([sys.executable, "-c", VEHICLE % port, str(tmp_path / "state")],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    gcs = subprocess.Popen(
        [sys.executable, MAVPROXY, f"--master=udpin:127.0.0.1:{port}", "--no-state",
         "--default-modules=param,arm,cmdlong,misc,mode", "--source-system=255"],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=env, cwd=tmp_path)
    con = Console(gcs)
    try:
        con.expect("Detected vehicle 1:1", 30)
        n = len(default_table())
        con.send("param fetch")
        con.expect(f"Received {n} parameters", 30)
        con.send("param set COM_DL_LOSS_T 7.5")
        con.poll_until("param show COM_DL_LOSS_T", "COM_DL_LOSS_T    7.5", 10)
        con.send("arm throttle")
        con.expect("COMPONENT_ARM_DISARM: ACCEPTED", 15)
        con.expect("ARMED", 10)
        con.send("status ATTITUDE")
        line = con.expect("ATTITUDE {", 10)
        assert "roll" in line and "yawspeed" in line
        con.send("disarm")
        con.expect("COMPONENT_ARM_DISARM: ACCEPTED", 15)
    finally:
        gcs.terminate()
        try:
            gcs.wait(10)
        except subprocess.TimeoutExpired:
            gcs.kill()
        veh.send_signal(signal.SIGINT)
        try:
            veh.wait(15)
        except subprocess.TimeoutExpired:
            veh.kill()
            veh.wait()
    # the accepted set reached the parameter file
    from firmware.companion import param_store

    res = param_store.load(tmp_path / "state" / "params.txt", default_table())
    assert res.values.get("COM_DL_LOSS_T") == 7.5
