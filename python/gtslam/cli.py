"""The ``gtslam`` command line.

Each subcommand lives in its own module under :mod:`gtslam.commands` and exposes
``add_parser(subparsers)`` and ``run(args) -> int``. Parsers are built without importing heavy
libraries; a command imports cv2, gtsam or matplotlib only when it runs.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

from gtslam import __version__
from gtslam.errors import GtslamError, printable

#: Subcommand modules, in the order ``gtslam --help`` lists them.
COMMANDS = (
    "synth",
    "fetch",
    "vocab",
    "run",
    "localize",
    "view",
    "evaluate",
    "mosaic",
    "sweep",
    "demo",
    "bench",
)

log = logging.getLogger("gtslam")


class _PrintableFormatter(logging.Formatter):
    """Log lines with control characters escaped (file names in messages come from disk)."""

    def formatMessage(self, record: logging.LogRecord) -> str:  # noqa: N802 (logging's name)
        return printable(super().formatMessage(record))


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="gtslam", description="Multi-session ground-texture SLAM."
    )
    parser.add_argument("--version", action="version", version=f"gtslam {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug messages")
    subparsers = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(f"gtslam.commands.{name}")
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; exit codes: 0 ok, 1 known error, 2 usage error."""
    args = build_parser().parse_args(argv)
    handler = logging.StreamHandler()
    handler.setFormatter(_PrintableFormatter("%(levelname)s: %(message)s"))
    # gtslam's own messages from INFO, other libraries' from WARNING (all with --verbose).
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.WARNING, handlers=[handler]
    )
    log.setLevel(logging.DEBUG if args.verbose else logging.INFO)
    try:
        code: int = args.run(args)
    except (GtslamError, OSError) as error:
        log.error("%s", error)
        return 1
    except KeyboardInterrupt:
        log.error("interrupted")
        return 1
    return code


if __name__ == "__main__":
    sys.exit(main())
