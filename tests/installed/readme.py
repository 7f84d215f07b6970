"""Runs the README's snippets as pasted, against the installed package: ``make
test-installed`` calls it with the Python of the clean venv (the wheel and its extras), from
an empty directory outside the checkout.

    python tests/installed/readme.py README.md [--list]

The fenced blocks are taken from the README itself, so the two cannot drift:

- ```` ```python ```` blocks run in order in one namespace, as a user pasting them one after
  the other into one session would (a later block uses ``sc`` of an earlier one); the
  namespace's ``__name__`` is ``"__main__"``, as in a script;
- ```` ```sh ```` blocks run in order with ``bash -euo pipefail``, the venv's ``bin`` first on
  ``PATH`` (so ``vlm`` is the package's command);
- a ```` ```json ```` block is a file when the line before it is ``<!-- snippet: file NAME
  -->``: it is written to ``NAME``, where the snippets after it read it (the README says so);
- a block after ``<!-- snippet: skip: REASON -->`` is not run (the reason is printed: a
  cluster, the Rust toolchain, the source tree).

The closing line is ``readme: N passed, M failed``; exit code 1 if any snippet failed. Every
block must be run, written or skipped with a reason: a block of another language, or one
without a marker where one is needed, is a failure.
"""

from __future__ import annotations

import argparse
import functools
import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from tally import Tally  # beside this script

FENCE = re.compile(r"^```(\w*)\s*$")
MARKER = re.compile(r"^<!--\s*snippet:\s*(skip|file)\s*:?\s*(.*?)\s*-->\s*$")


@dataclass
class Block:
    line: int
    lang: str
    text: str
    marker: tuple[str, str] | None


def blocks(readme: Path) -> list[Block]:
    lines = readme.read_text(encoding="utf-8").splitlines()
    out: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        start, lang = i, m.group(1)
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        prev = next((lines[k] for k in range(start - 1, -1, -1) if lines[k].strip()), "")
        mm = MARKER.match(prev.strip())
        out.append(Block(start + 1, lang, "\n".join(lines[start + 1 : j]) + "\n", (mm.group(1), mm.group(2)) if mm else None))
        i = j + 1
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("readme", type=Path)
    ap.add_argument("--list", action="store_true", help="list the blocks and what would be done")
    args = ap.parse_args()
    readme = args.readme.resolve()
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    namespace: dict[str, object] = {"__name__": "__main__"}
    tally = Tally("readme")
    for b in blocks(readme):
        where = f"README.md:{b.line} ({b.lang or 'text'})"
        if b.marker and b.marker[0] == "skip":
            print(f"skip {where}: {b.marker[1] or 'NO REASON GIVEN'}", flush=True)
            if not b.marker[1]:
                tally.fail(where, "a skip marker without a reason")
            continue
        if args.list:
            print(f"run  {where}")
            continue
        tally.run(where, functools.partial(run_block, b, namespace, env), context=b.text)
    return tally.close()


def run_block(b: Block, namespace: dict[str, object], env: dict[str, str]) -> None:
    if b.marker and b.marker[0] == "file":
        Path(b.marker[1]).write_text(b.text, encoding="utf-8")
    elif b.lang == "python":
        exec(compile(b.text, f"README.md:{b.line}", "exec"), namespace)  # noqa: S102 - the README's own code
    elif b.lang == "sh":
        p = subprocess.run(["bash", "-euo", "pipefail", "-c", b.text], env=env, check=False)
        if p.returncode != 0:
            raise RuntimeError(f"exit code {p.returncode}")
    else:
        raise RuntimeError(f"a {b.lang or 'plain'} block with no snippet marker: mark it skip or file")

if __name__ == "__main__":
    raise SystemExit(main())
