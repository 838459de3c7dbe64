"""systemd's notification protocol (``sd_notify(3)``) over ``$NOTIFY_SOCKET``, without libsystemd.

A datagram ``READY=1`` / ``WATCHDOG=1`` / ``STATUS=...`` to the AF_UNIX socket named by
``NOTIFY_SOCKET`` (a leading ``@`` names an abstract socket). The socket is made, connected and
set non-blocking once at start-up; :meth:`SdNotifier.watchdog` sends a preallocated ``bytes``.

Why this may run in the RT loop: the executive calls it after the tick's work is measured
(outside the tick's execution budget), only every ``interval`` ticks (a divider, by default
half of ``WATCHDOG_USEC`` as ``sd_watchdog_enabled(3)`` recommends), and only while the loop
is healthy - so a stuck loop stops the pings and systemd's watchdog fires. A non-blocking
AF_UNIX datagram send is one syscall that copies a few bytes to the receiver's queue; it does
no device I/O and cannot wait: if the queue is full it fails with EAGAIN at once and the ping
is dropped (counted in ``dropped``; the next ping follows within the interval).
"""

from __future__ import annotations

import os
import socket


class SdNotifier:
    __slots__ = ("_sock", "watchdog_interval_s", "dropped", "sent")

    _WATCHDOG = b"WATCHDOG=1"

    def __init__(self, environ: dict[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        self._sock: socket.socket | None = None
        self.watchdog_interval_s: float | None = None
        self.dropped = 0
        self.sent = 0
        path = env.get("NOTIFY_SOCKET")
        if path:
            addr = "\0" + path[1:] if path.startswith("@") else path
            s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            try:
                s.connect(addr)
            except OSError:
                s.close()
            else:
                s.setblocking(False)
                self._sock = s
        usec = env.get("WATCHDOG_USEC")
        pid = env.get("WATCHDOG_PID")
        if usec and (not pid or pid == str(os.getpid())):
            try:
                self.watchdog_interval_s = int(usec) / 2e6
            except ValueError:
                self.watchdog_interval_s = None

    @property
    def enabled(self) -> bool:
        return self._sock is not None

    def notify(self, message: str) -> bool:
        """Send one state string (e.g. ``"READY=1\\nSTATUS=rt: ok"``); False if dropped."""
        return self._send(message.encode())

    def watchdog(self) -> bool:
        return self._send(self._WATCHDOG)

    def _send(self, data: bytes) -> bool:
        if self._sock is None:
            return False
        try:
            self._sock.send(data)
        except OSError:  # EAGAIN (queue full), ECONNREFUSED (manager gone): drop, never wait
            self.dropped += 1
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
