"""``mcr`` entry point: one subcommand per module, found in :data:`COMMANDS`.

Each command module has ``register(subparsers)``, which adds its parser(s) and sets
``func(args) -> int``. Every :class:`firmware.errors.McrError` (and HAL error) becomes one line
on stderr and exit status 2; argparse's own usage errors exit 2 as well.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from firmware.errors import McrError
from hal.errors import HalError

COMMANDS: tuple[str, ...] = (
    "firmware.cli.sil_cmd",  # mcr sil
    "firmware.cli.bench_cmd",  # mcr bench {sil,loop,timing,hal,estimators}
    "firmware.cli.log_cmd",  # mcr log {info,plot,export,recover}
    "firmware.cli.hal_cmd",  # mcr hal probe
    "firmware.cli.outputs_safe_cmd",  # mcr outputs-safe
    "firmware.cli.run_cmd",  # mcr run / rt / companion (board and real-time SIL)
    "firmware.cli.install_cmd",  # mcr install / uninstall
    "firmware.cli.params_cmd",  # mcr params
    "firmware.cli.calibrate_cmd",  # mcr calibrate accel|mag|compassmot
)


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line naming the problem, exit status 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="mcr", description="MCR flight stack: SIL flights, benchmarks, logs, board tools."
    )
    from firmware import __version__

    parser.add_argument("--version", action="version", version=f"mcr {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # command not built yet: simply not offered
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (McrError, HalError) as exc:
        print(f"mcr: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("mcr: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
