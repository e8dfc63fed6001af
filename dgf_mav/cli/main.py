"""``dgf-mav``: thin argument parsing; every error is mapped to an exit code here, once.

Exit codes: 0 success · 1 ran but did not succeed · 2 bad input · 3 link failure · 4 internal
error (a bug, or a flight task that failed: the safe stop was made and the record says why).
Errors are one line on stderr; ``--debug`` shows the traceback.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from dgf_mav import __version__
from dgf_mav.errors import DgfMavError


class _Parser(argparse.ArgumentParser):
    """argparse that exits 2 with one line, like every other input error."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


# One module per subcommand, each with ``add_parser(sub)``; the order is the order of ``--help``.
# An import error here is a bug or a broken install and must reach the user, not hide a command.
SUBCOMMANDS = (
    "dgf_mav.cli.sim",
    "dgf_mav.cli.fly",
    "dgf_mav.cli.sweep",
    "dgf_mav.cli.report",
    "dgf_mav.cli.view",
    "dgf_mav.cli.identify",
    "dgf_mav.cli.sitl",
)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="dgf-mav", description="Dual-Game Flocking for MAVLink multicopter swarms.")
    parser.add_argument("--version", action="version", version=f"dgf-mav {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for module in SUBCOMMANDS:
        importlib.import_module(module).add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    try:
        return int(args.func(args))
    except DgfMavError as err:
        if debug:
            raise
        print(f"dgf-mav: error: {err}", file=sys.stderr)
        return err.exit_code
    except KeyboardInterrupt:
        print("dgf-mav: interrupted", file=sys.stderr)
        return 130
    except Exception as err:  # a bug: still one line unless --debug
        if debug:
            raise
        print(f"dgf-mav: internal error: {type(err).__name__}: {err} (run with --debug for details)",
              file=sys.stderr)
        return 4


if __name__ == "__main__":
    sys.exit(main())
