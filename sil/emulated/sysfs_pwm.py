"""A fake ``/sys/class/pwm`` tree in a temporary directory, with the kernel's rules.

The tree is real files and directories; the PWM driver's ``open``/``write``/``close`` go
through this object (its ``syscalls`` hook, the way smbus2's tests patch ``ioctl``), which
passes them to the OS and, for attribute writes, does what the kernel's sysfs store
callbacks do (drivers/pwm/sysfs.c, core.c ``pwm_apply_state``;
Documentation/driver-api/pwm.rst):

* ``export``: the ``pwmN`` directory with ``period``, ``duty_cycle``, ``enable``,
  ``polarity`` appears (EBUSY if already exported, EINVAL if N >= npwm);
* values are decimal integers followed by a newline (EINVAL otherwise);
* ``period`` must be non-zero and not below ``duty_cycle``; ``duty_cycle`` not above
  ``period`` (so on a fresh channel ``period`` comes before ``duty_cycle``); ``enable``
  needs a period; ``polarity`` only while disabled (EBUSY).

A write breaking a rule fails with the kernel's errno *and* is kept in ``violations``, so a
test sees a driver that relies on an error path. ``log`` has every write in order.
"""

from __future__ import annotations

import errno
import os


class FakeSysfsPwm:
    def __init__(self, root: str, chips: dict[int, int]) -> None:
        """``chips``: pwmchip number -> number of channels (``npwm``)."""
        self.root = os.path.abspath(root)
        self.npwm = dict(chips)
        self.log: list[tuple[str, str]] = []
        self.violations: list[str] = []
        self.state: dict[tuple[int, int], dict[str, int | str]] = {}
        self._paths: dict[int, str] = {}
        for chip, n in chips.items():
            d = os.path.join(self.root, f"pwmchip{chip}")
            os.makedirs(d, exist_ok=True)
            for name, text in (("npwm", f"{n}\n"), ("export", ""), ("unexport", "")):
                with open(os.path.join(d, name), "w") as fh:
                    fh.write(text)

    # context manager for symmetry with other fakes
    def __enter__(self) -> FakeSysfsPwm:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close_all()

    @property
    def syscalls(self) -> FakeSysfsPwm:
        return self

    # --- the syscall hook -----------------------------------------------------------------
    def open(self, path: str, flags: int, mode: int = 0o777) -> int:
        fd = os.open(path, flags, mode)
        self._paths[fd] = os.path.abspath(path)
        return fd

    def write(self, fd: int, data: bytes) -> int:
        path = self._paths.get(fd)
        if path is not None and path.startswith(self.root + os.sep):
            self._on_write(os.path.relpath(path, self.root), bytes(data))
        return os.write(fd, data)

    def close(self, fd: int) -> None:
        self._paths.pop(fd, None)
        os.close(fd)

    def close_all(self) -> None:
        for fd in list(self._paths):
            self.close(fd)

    # --- the kernel's side ----------------------------------------------------------------
    def _fail(self, err: int, msg: str) -> None:
        self.violations.append(msg)
        raise OSError(err, os.strerror(err))

    def _on_write(self, rel: str, data: bytes) -> None:
        text = data.decode(errors="replace")
        self.log.append((rel, text.rstrip("\n")))
        parts = rel.split(os.sep)
        chip = int(parts[0][len("pwmchip") :])
        attr = parts[-1]
        ch = int(parts[1][3:]) if len(parts) == 3 else -1
        value = text[:-1] if text.endswith("\n") else None
        if value is None or "\n" in value:
            self._fail(errno.EINVAL, f"{rel}: {text!r} is not one value and a newline")
        assert value is not None
        if attr != "polarity" and not value.isdigit():
            self._fail(errno.EINVAL, f"{rel}: {value!r} is not a decimal integer")
        if attr == "export":
            n = int(value)
            if n >= self.npwm[chip]:
                self._fail(errno.EINVAL, f"{rel}: channel {n} >= npwm {self.npwm[chip]}")
            if (chip, n) in self.state:
                self._fail(errno.EBUSY, f"{rel}: channel {n} already exported")
            d = os.path.join(self.root, f"pwmchip{chip}", f"pwm{n}")
            os.makedirs(d)
            for a, initial in (
                ("period", "0"),
                ("duty_cycle", "0"),
                ("enable", "0"),
                ("polarity", "normal"),
            ):
                with open(os.path.join(d, a), "w") as fh:
                    fh.write(initial + "\n")
            self.state[(chip, n)] = {
                "period": 0,
                "duty_cycle": 0,
                "enable": 0,
                "polarity": "normal",
            }
            return
        if attr == "unexport":
            self.state.pop((chip, int(value)), None)
            return
        st = self.state.get((chip, ch))
        if st is None:
            self._fail(errno.ENODEV, f"{rel}: channel not exported")
        assert st is not None
        period, duty = int(st["period"]), int(st["duty_cycle"])
        if attr == "period":
            v = int(value)
            if v == 0:
                self._fail(errno.EINVAL, f"{rel}: period 0")
            if v < duty:
                self._fail(errno.EINVAL, f"{rel}: period {v} below duty_cycle {duty}")
            st["period"] = v
        elif attr == "duty_cycle":
            v = int(value)
            if period == 0:
                self._fail(errno.EINVAL, f"{rel}: duty_cycle written before period")
            if v > period:
                self._fail(errno.EINVAL, f"{rel}: duty_cycle {v} above period {period}")
            st["duty_cycle"] = v
        elif attr == "enable":
            v = int(value)
            if v not in (0, 1):
                self._fail(errno.EINVAL, f"{rel}: enable {v} not 0/1")
            if v == 1 and period == 0:
                self._fail(errno.EINVAL, f"{rel}: enabled with period 0")
            st["enable"] = v
        elif attr == "polarity":
            if value not in ("normal", "inversed"):
                self._fail(errno.EINVAL, f"{rel}: polarity {value!r}")
            if st["enable"]:
                self._fail(errno.EBUSY, f"{rel}: polarity changed while enabled")
            st["polarity"] = value

    def duty_ns(self, chip: int, ch: int) -> int:
        return int(self.state[(chip, ch)]["duty_cycle"])  # type: ignore[call-overload]

    def enabled(self, chip: int, ch: int) -> bool:
        return bool(self.state[(chip, ch)]["enable"])
