"""``mcr outputs-safe --board FILE``: every output of the board to its safe value.

ESCs get their stop pulse (or a zero RawCommand on CAN), servos their neutral pulse. No
sensor is touched and nothing heavy is imported (board loader, bus layer, output drivers:
standard library, python-periphery and, for CAN boards only, python-can), so it is fit for
systemd's ``ExecStopPost=`` and for the companion's lost-loop action
(:func:`outputs_safe`). Outputs are left enabled at the safe value, not unexported: a
disabled PWM line floats, and ESCs on a floating line may do anything.
"""

from __future__ import annotations

import argparse
import sys


def outputs_safe(board_file: str) -> list[str]:
    """Drive every output of ``board_file`` safe; returns one line per output group.

    Raises :class:`hal.errors.HalError` (one line) when the board file is bad; a failing
    output group does not stop the others from being made safe.
    """
    from hal.linux.board import open_board

    lb = open_board(board_file)
    report: list[str] = []
    try:
        lb.build_outputs(strict=False)
        lb.safe_outputs()
        for e in lb.devices:
            if e.kind in ("servos", "escs", "pwm_chip"):
                if e.driver is None:
                    report.append(f"{e.name}: not opened: {e.error} (FAILED)")
                    continue
                state = e.health()
                verb = "NOT safe" if state.name == "FAILED" else "safe"
                report.append(f"{e.name}: {verb} ({state.name})")
        for err in lb.output_errors:
            report.append(f"not opened: {err}")
    finally:
        lb.close()
    return report


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "outputs-safe", help="drive every output of a board to its safe value", description=__doc__
    )
    p.add_argument("--board", required=True, help="board file (TOML) or shipped board name")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    lines = outputs_safe(args.board)
    if not args.quiet:
        for line in lines:
            print(line)
    sys.stdout.flush()
    return 0 if all(line.endswith(("(OK)", "(DEGRADED)")) for line in lines) else 1


def main(argv: list[str] | None = None) -> int:
    """``python -m firmware.cli.outputs_safe_cmd --board FILE``: the same command without
    the rest of the CLI's imports (for ``ExecStopPost=``); errors: one line, exit 2."""
    from hal.errors import HalError

    p = argparse.ArgumentParser(prog="mcr outputs-safe", description=__doc__)
    p.add_argument("--board", required=True)
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    try:
        return run(args)
    except HalError as exc:
        print(f"mcr: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
