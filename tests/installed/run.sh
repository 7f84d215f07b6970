#!/usr/bin/env bash
# The installed-package check (`make test-installed`): the wheel in dist/ installed into a
# fresh venv and used from a directory outside the checkout, as a user would.
#
#   tests/installed/run.sh PYTHON DIST CHECKOUT DEV_PYTHON
#
# 1. The wheel and the sdist carry what they must (package data, the scenarios for a build
#    from source).
# 2. A venv with the wheel and its runtime dependencies only (numpy): the public API
#    (smoke.py), and each optional extra's ImportError naming the extra to install.
# 3. The command the wheel installs (the console script, not the cargo-built binary) under
#    the whole CLI test suite (tests/python/test_cli*.py with VLM_BIN pointing at it, run by
#    DEV_PYTHON, the development venv that has pytest and mcap): exit codes, logs, Ctrl-C,
#    a killed run.
# 4. The same venv with the extras the examples and the README use: the API again, every
#    script of examples/ (short runs), every snippet of the README (readme.py).
# The venv and the work directory are temporary and removed at the end.
set -euo pipefail
PYTHON=$1
DIST=$(cd "$2" && pwd)
CHECKOUT=$(cd "$3" && pwd)
DEV_PYTHON=$4
EXTRAS=plot,control,scipy,pandas,dask,parquet,progress,salib,basilisk,fmu,log

shopt -s nullglob
wheels=("$DIST"/vlm_propulsion-*.whl)
sdists=("$DIST"/vlm_propulsion-*.tar.gz)
if [ ${#wheels[@]} -ne 1 ] || [ ${#sdists[@]} -ne 1 ]; then
  echo "expected one wheel and one sdist in $DIST, found: ${wheels[*]} ${sdists[*]}" >&2
  exit 1
fi
WHEEL=${wheels[0]}
SDIST=${sdists[0]}

WORK=$(mktemp -d "${TMPDIR:-/tmp}/vlm-installed.XXXXXX")
trap 'rm -rf "$WORK"' EXIT
case "$WORK" in "$CHECKOUT"/*) echo "the work directory $WORK is inside the checkout" >&2; exit 1 ;; esac

echo "-- contents of $(basename "$WHEEL") and $(basename "$SDIST")"
"$PYTHON" - "$WHEEL" "$SDIST" "$CHECKOUT" <<'EOF'
import sys, tarfile, zipfile
from pathlib import Path
wheel, sdist, checkout = sys.argv[1:]
names = zipfile.ZipFile(wheel).namelist()
need = ["vlm/data/measured_chips.json", "vlm/py.typed", "vlm/_vlm/__init__.pyi", "vlm/_cli.py", "vlm/fmu/vlm_thrusters.so"]
missing = [n for n in need if n not in names]
assert not missing, f"the wheel lacks {missing}"
assert any(n.startswith("vlm/_vlm.") and n.endswith(".so") for n in names), "no extension module in the wheel"
entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
scripts = zipfile.ZipFile(wheel).read(entry).decode().replace(" ", "")
assert "vlm=vlm._cli:main" in scripts, f"no vlm console script: {scripts}"
assert "-abi3-" in Path(wheel).name and "-cp310-" in Path(wheel).name, f"not an abi3 wheel for 3.10+: {wheel}"
members = tarfile.open(sdist).getnames()
shipped = sorted(p.name for p in Path(checkout, "scenarios").glob("*.json"))
in_sdist = sorted(Path(m).name for m in members if "/scenarios/" in m and m.endswith(".json"))
assert in_sdist == shipped, f"the sdist's scenarios {in_sdist} are not the shipped ones {shipped}"
print(f"ok   wheel {Path(wheel).stat().st_size / 1e6:.1f} MB ({len(names)} files), sdist {len(members)} members")
EOF

echo "-- a fresh venv with the wheel and its runtime dependencies only"
"$PYTHON" -m venv "$WORK/venv"
PY="$WORK/venv/bin/python"
"$PY" -m pip install --quiet --upgrade pip
"$PY" -m pip install "$WHEEL"
mkdir "$WORK/run"
cd "$WORK/run"
"$PY" "$CHECKOUT/tests/installed/smoke.py" --checkout "$CHECKOUT" --extras-missing

echo "-- the CLI test suite against the wheel's vlm command"
VLM_BIN="$WORK/venv/bin/vlm" "$DEV_PYTHON" -m pytest -q -p no:cacheprovider \
  "$CHECKOUT/tests/python/test_cli.py" "$CHECKOUT/tests/python/test_cli_killed_run.py"

echo "-- the extras [$EXTRAS] added: the API again, the examples, the README's snippets"
"$PY" -m pip install "$WHEEL[$EXTRAS]"
"$PY" "$CHECKOUT/tests/installed/smoke.py" --checkout "$CHECKOUT"
"$PY" "$CHECKOUT/tests/installed/examples.py" --checkout "$CHECKOUT"
mkdir "$WORK/readme"
cd "$WORK/readme"
"$PY" "$CHECKOUT/tests/installed/readme.py" "$CHECKOUT/README.md"
