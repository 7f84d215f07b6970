"""The pass/fail count of the installed-package scripts: each check runs, is reported on one
line (``ok`` with its time, or ``FAIL`` with the traceback) and the run goes on; the closing
line is ``<label>: N passed, M failed`` (the plain closing line CI reads)."""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable


class Tally:
    def __init__(self, label: str) -> None:
        self.label, self.passed, self.failed = label, 0, 0

    def run(self, name: str, fn: Callable[[], object], context: str = "") -> None:
        """Runs `fn`; an exception is a failure, reported with `context` and the traceback."""
        t0 = time.perf_counter()
        try:
            fn()
        except Exception:  # noqa: BLE001 - each check reports and the run goes on
            self.fail(name, f"{context}{traceback.format_exc()}")
        else:
            self.passed += 1
            print(f"ok   {name} in {time.perf_counter() - t0:.1f} s", flush=True)

    def fail(self, name: str, detail: str = "") -> None:
        self.failed += 1
        print(f"FAIL {name}\n{detail}".rstrip() + "\n", flush=True)

    def close(self) -> int:
        """Prints the closing line; the exit code (1 if anything failed)."""
        print(f"{self.label}: {self.passed} passed, {self.failed} failed", flush=True)
        return 1 if self.failed else 0
