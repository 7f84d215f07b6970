"""The ``vlm`` command of the Python package: the console script ``vlm`` (and ``python -m
vlm``) runs the same command as the ``vlm`` binary built by cargo, from the extension
module (``vlm._vlm._cli_main``, the ``vlm-cli`` crate's code)."""

from __future__ import annotations

import signal
import sys

from vlm._vlm import _cli_main


def main() -> None:
    """Runs ``vlm`` with this process's arguments and exits with its exit code."""
    # Ctrl-C is the command's (as for the binary: the log of what was simulated is kept,
    # exit code 130), not Python's KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    sys.stdout.flush()
    sys.stderr.flush()
    raise SystemExit(_cli_main(["vlm", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
