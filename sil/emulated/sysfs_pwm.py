"""A fake ``/sys/class/pwm`` tree in a temporary directory, checking the kernel's rules.

Every attribute the driver writes (``export``, ``unexport``, ``period``, ``duty_cycle``,
``enable``, ``polarity``) is a named pipe read by one background thread, so the order and
the exact bytes of every write are seen, as the kernel's sysfs store callbacks see them.
The rules (Documentation/driver-api/pwm.rst; drivers/pwm/sysfs.c, core.c
``pwm_apply_state``): a channel directory appears only after ``export``; values are decimal
integers followed by a newline; ``period`` must be non-zero and not below ``duty_cycle``
(so on a fresh channel ``period`` comes before ``duty_cycle``); ``enable`` needs a period;
``polarity`` only while disabled. A write breaking a rule is recorded in ``violations``
(a pipe cannot return EINVAL to the writer as the kernel would).
"""

from __future__ import annotations

import os
import selectors
import threading
import time


class FakeSysfsPwm:
    def __init__(self, root: str, chips: dict[int, int]) -> None:
        """``chips``: pwmchip number -> number of channels (``npwm``)."""
        self.root = root
        self.npwm = dict(chips)
        self.log: list[tuple[str, str]] = []
        self.violations: list[str] = []
        self.state: dict[tuple[int, int], dict[str, object]] = {}
        self._sel = selectors.DefaultSelector()
        self._fds: list[int] = []
        self._stop = False
        self._last_activity = time.monotonic()
        self._lock = threading.Lock()
        for chip, n in chips.items():
            d = os.path.join(root, f"pwmchip{chip}")
            os.makedirs(d, exist_ok=True)
            with open(os.path.join(d, "npwm"), "w") as fh:
                fh.write(f"{n}\n")
            self._fifo(os.path.join(d, "export"), (chip, -1, "export"))
            self._fifo(os.path.join(d, "unexport"), (chip, -1, "unexport"))
        self._thread = threading.Thread(target=self._run, name="fake-sysfs-pwm", daemon=True)

    def __enter__(self) -> FakeSysfsPwm:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _fifo(self, path: str, key: tuple[int, int, str]) -> None:
        os.mkfifo(path, 0o600)
        rfd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        wfd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)  # keeps the pipe from hitting EOF
        self._fds += [rfd, wfd]
        self._sel.register(rfd, selectors.EVENT_READ, [key, b""])

    def _run(self) -> None:
        while not self._stop:
            for sk, _ in self._sel.select(timeout=0.02):
                data = sk.data
                try:
                    chunk = os.read(sk.fd, 4096)
                except BlockingIOError:
                    continue
                buf = data[1] + chunk
                *lines, rest = buf.split(b"\n")
                data[1] = rest
                for line in lines:
                    with self._lock:
                        self._on_write(data[0], line.decode(errors="replace"))
                self._last_activity = time.monotonic()

    def settle(self, quiet_s: float = 0.05, timeout_s: float = 5.0) -> None:
        """Wait until every write so far has been processed."""
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if time.monotonic() - self._last_activity > quiet_s:
                return
            time.sleep(0.01)

    def _bad(self, msg: str) -> None:
        self.violations.append(msg)

    def _on_write(self, key: tuple[int, int, str], text: str) -> None:
        chip, ch, attr = key
        name = f"pwmchip{chip}/" + (attr if ch < 0 else f"pwm{ch}/{attr}")
        self.log.append((name, text))
        if attr in ("export", "unexport", "period", "duty_cycle", "enable"):
            if not text.isdigit():
                self._bad(f"{name}: {text!r} is not a decimal integer")
                return
        if attr == "export":
            n = int(text)
            if n >= self.npwm[chip]:
                self._bad(f"{name}: channel {n} >= npwm {self.npwm[chip]}")
                return
            if (chip, n) in self.state:
                self._bad(f"{name}: channel {n} already exported (EBUSY)")
                return
            d = os.path.join(self.root, f"pwmchip{chip}")
            tmp = os.path.join(d, f".pwm{n}")
            os.makedirs(tmp)
            st: dict[str, object] = {
                "period": 0, "duty_cycle": 0, "enable": 0, "polarity": "normal",
            }
            self.state[(chip, n)] = st
            for a in ("period", "duty_cycle", "enable", "polarity"):
                self._fifo(os.path.join(tmp, a), (chip, n, a))
            os.rename(tmp, os.path.join(d, f"pwm{n}"))
            return
        if attr == "unexport":
            self.state.pop((chip, int(text)), None)
            return
        st = self.state.get((chip, ch))
        if st is None:
            self._bad(f"{name}: written while the channel is not exported")
            return
        if attr == "period":
            v = int(text)
            if v == 0:
                self._bad(f"{name}: period 0 (EINVAL)")
            elif v < int(st["duty_cycle"]):  # type: ignore[arg-type]
                self._bad(f"{name}: period {v} below duty_cycle {st['duty_cycle']} (EINVAL)")
            else:
                st["period"] = v
        elif attr == "duty_cycle":
            v = int(text)
            if int(st["period"]) == 0:  # type: ignore[arg-type]
                self._bad(f"{name}: duty_cycle written before period (EINVAL)")
            elif v > int(st["period"]):  # type: ignore[arg-type]
                self._bad(f"{name}: duty_cycle {v} above period {st['period']} (EINVAL)")
            else:
                st["duty_cycle"] = v
        elif attr == "enable":
            v = int(text)
            if v not in (0, 1):
                self._bad(f"{name}: enable {v} not 0/1 (EINVAL)")
            elif v == 1 and int(st["period"]) == 0:  # type: ignore[arg-type]
                self._bad(f"{name}: enabled with period 0 (EINVAL)")
            else:
                st["enable"] = v
        elif attr == "polarity":
            if text not in ("normal", "inversed"):
                self._bad(f"{name}: polarity {text!r} (EINVAL)")
            elif st["enable"]:
                self._bad(f"{name}: polarity changed while enabled (EBUSY)")
            else:
                st["polarity"] = text

    def duty_ns(self, chip: int, ch: int) -> int:
        with self._lock:
            return int(self.state[(chip, ch)]["duty_cycle"])  # type: ignore[arg-type]

    def close(self) -> None:
        self._stop = True
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self._fds.clear()
        self._sel.close()
