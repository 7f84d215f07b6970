"""The ``vlm`` command of the Python package: the console script ``vlm`` (and ``python -m
vlm``) runs the same command as the ``vlm`` binary built by cargo, from the extension
module (``vlm._vlm._cli_main``, the ``vlm-cli`` crate's code)."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

from vlm._vlm import _cli_main


def main() -> None:
    """Runs ``vlm`` with this process's arguments and exits with its exit code."""
    # Ctrl-C is the command's (as for the binary: the log of what was simulated is kept,
    # exit code 130), not Python's KeyboardInterrupt.
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    # `vlm fmu` packs the FMU's binary that the wheel ships beside this module.
    fmu_binary = Path(__file__).resolve().parent / "fmu" / "vlm_thrusters.so"
    if fmu_binary.is_file():
        os.environ.setdefault("VLM_FMU_BINARY", str(fmu_binary))
    sys.stdout.flush()
    sys.stderr.flush()
    raise SystemExit(_cli_main(["vlm", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
