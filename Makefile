# One local entry point that does what CI does: `make test` (CI runs .ci/run -> make test).
#
#   make venv    .venv with maturin, numpy, pytest, mypy and the extras (once; redone when this file changes)
#   make build   every Rust target (vlm-py via maturin) and the Python module into .venv
#   make test    clippy (-D warnings), build, then cargo tests, stubtest of the .pyi stubs, mypy --strict,
#                a smoke run of every bench, the check of the docs' generated numbers, the
#                installed-package check, pytest; each stage announces itself with a "== " line
#   make wheel   the abi3 wheel (release build) and the sdist, into dist/
#   make test-installed  the wheel in a fresh temporary venv, used from outside the checkout
#                (tests/installed/run.sh: the API, the missing extras' messages, the examples,
#                the README's snippets)
#   make doc-tables  rewrite the generated numbers of docs/validation.md and docs/model.md
#   make run     the main job: the paper's scenario to out/paper.mcap
#   make bench   criterion benches and the Python benches, from release builds
#   make lint    clippy on everything, warnings as errors
#   make fuzz    the cargo-fuzz targets for a bounded time (nightly; installs cargo-fuzz once)
#   make clean   remove build products and .venv

CARGO ?= cargo
PYTHON ?= python3
VENV ?= .venv
# Loose pins; mirror pyproject.toml ([build-system] and the `test` extra).
VENV_REQUIREMENTS ?= "maturin>=1.9.4,<2" "numpy>=1.24" "pytest>=8" "mypy>=1.11" "mcap>=1.2" "zstandard>=0.22" "scipy>=1.10" "SALib>=1.4" "pandas>=2" "hypothesis>=6" "matplotlib>=3.7" \
	"dask>=2024.8" "distributed>=2024.8" "pyarrow>=14" "tqdm>=4.66" "control>=0.10.1" "bsk>=2.12.1,<3" "fmpy>=0.3.20" "mcap-protobuf-support>=0.5"

VENV_PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.stamp
CARGO_LOCKED := --locked
DIST ?= dist

# The banner of a stage: `make test` says what it is doing before each long step.
STAGE = @printf '\n== %s: %s\n' '$@' $(1)

export PIP_DISABLE_PIP_VERSION_CHECK := 1
export PIP_NO_INPUT := 1

.PHONY: all venv build build-rust build-python build-python-release test test-rust test-python \
	stubtest typecheck run bench bench-smoke lint fuzz fuzz-cmin fuzz-tool clean doc-tables doc-tables-check \
	wheel test-installed

all: build

venv: $(VENV_STAMP)

$(VENV_STAMP): Makefile
	$(call STAGE,"$(VENV) with maturin; the test tools and every extra (about a minute; from PyPI)")
	test -x $(VENV_PY) || $(PYTHON) -m venv $(VENV)
	$(VENV_PY) -m pip install --quiet --upgrade pip
	$(VENV_PY) -m pip install --progress-bar off $(VENV_REQUIREMENTS)
	$(VENV_PY) -m pip check
	touch $@

build: build-rust build-python

# vlm-py (the cdylib) is left to maturin: maturin builds pyo3 with its own
# PYO3_CONFIG_FILE, and a plain cargo build of vlm-py would rebuild pyo3 and numpy
# every time the two alternate. `make lint` still checks vlm-py.
build-rust:
	$(call STAGE,"every Rust target but vlm-py (cargo build)")
	$(CARGO) build --workspace --exclude vlm-py --all-targets $(CARGO_LOCKED)

# Editable install into .venv: python/vlm is imported in place and the extension module
# is copied into python/vlm/ (git-ignored). Dev profile, like build-rust and cargo test:
# no second (release) build of vlm-core. maturin >= 1.9.4 sets PYO3_BUILD_EXTENSION_MODULE
# (pyo3 >= 0.26's replacement for the `extension-module` feature).
build-python: $(VENV_STAMP)
	$(call STAGE,"the Python module into $(VENV) (maturin develop)")
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop $(CARGO_LOCKED)

# The module from a release build, for the benches (`make test` puts the dev build back).
build-python-release: $(VENV_STAMP)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --release $(CARGO_LOCKED)

# pytest last: its summary is the closing line of the log.
test: lint build test-rust stubtest typecheck bench-smoke doc-tables-check test-installed test-python

# Includes the replay of the fuzz corpus (crates/vlm-core/tests/fuzz_corpus.rs), on stable.
test-rust: build-rust
	$(call STAGE,"the Rust tests (cargo test)")
	$(CARGO) test --workspace --exclude vlm-py $(CARGO_LOCKED)

test-python: build-python
	$(call STAGE,"the Python tests (pytest)")
	$(VENV_PY) -m pytest tests/python -q

stubtest: build-python
	$(call STAGE,"the .pyi stubs against the module (mypy.stubtest)")
	$(VENV_PY) -m mypy.stubtest vlm._vlm

# The numbers of docs/validation.md and docs/model.md between `<!-- generated: NAME -->` markers,
# from the paper scenario, the comparison runs and the fast-stepping contract (docs/tables.py;
# it prints its own time): the check fails with a diff when a committed number no longer
# matches the code.
doc-tables-check: build-python
	$(call STAGE,"the docs' generated numbers (docs/tables.py --check)")
	$(VENV_PY) docs/tables.py --check

doc-tables: build-python
	$(VENV_PY) docs/tables.py --write

# The package and the tests against the stubs (mypy --strict, see pyproject.toml).
typecheck: $(VENV_STAMP)
	$(call STAGE,"mypy --strict on the package and the tests")
	$(VENV_PY) -m mypy python/vlm tests/python tests/installed

# The wheel users install: abi3 (one wheel for CPython 3.10+), release build, with the `vlm`
# command inside (crates/vlm-cli through vlm-py); the sdist builds the same from source.
wheel: $(VENV_STAMP)
	$(call STAGE,"the abi3 wheel (release build) and the sdist into $(DIST)/")
	rm -f $(DIST)/vlm_propulsion-*
	# The FMU's binary (`vlm fmu`) travels in the wheel as package data, stripped.
	$(CARGO) build --release $(CARGO_LOCKED) -p vlm-fmu
	mkdir -p python/vlm/fmu
	strip -o python/vlm/fmu/vlm_thrusters.so target/release/libvlm_fmu.so
	$(VENV)/bin/maturin build --release $(CARGO_LOCKED) --out $(DIST)
	$(VENV)/bin/maturin sdist --out $(DIST)
	@$(VENV_PY) -c "import pathlib; [print(f'{p}: {p.stat().st_size / 1e6:.1f} MB') for p in sorted(pathlib.Path('$(DIST)').glob('vlm_propulsion-*'))]"

# Users run the installed package: the wheel in a fresh venv, from outside the checkout.
test-installed: wheel
	$(call STAGE,"the wheel in a fresh venv; from outside the checkout (tests/installed/run.sh)")
	bash tests/installed/run.sh $(PYTHON) $(DIST) $(CURDIR) $(abspath $(VENV_PY))

run:
	mkdir -p out
	$(CARGO) run --release $(CARGO_LOCKED) -p vlm-cli -- run -o out/paper.mcap

bench: build-python-release
	$(CARGO) bench $(CARGO_LOCKED) -p vlm-benches
	$(CARGO) build --release $(CARGO_LOCKED) -p vlm-cli -p vlm-fmu
	$(VENV_PY) benches/python/bench_log.py --vlm target/release/vlm
	$(VENV_PY) benches/python/bench_python.py
	$(VENV_PY) benches/python/bench_distributed.py
	$(VENV_PY) benches/python/bench_sensitivity.py

# Every bench once (criterion's --test mode; the Python benches --quick, on the dev build
# `make test` installs): they must keep running, they are not measured here.
bench-smoke: build-python
	$(call STAGE,"every bench once; not measured")
	$(CARGO) bench $(CARGO_LOCKED) -p vlm-benches -- --test
	$(VENV_PY) benches/python/bench_log.py --quick --vlm target/debug/vlm
	$(VENV_PY) benches/python/bench_python.py --quick
	$(VENV_PY) benches/python/bench_distributed.py --quick
	$(VENV_PY) benches/python/bench_sensitivity.py --quick

lint:
	$(call STAGE,"cargo fmt --check and clippy -D warnings")
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets $(CARGO_LOCKED) -- -D warnings

# Fuzzing (fuzz/README.md): not part of `make test`, which replays the committed corpus on
# stable instead. Each target runs FUZZ_SECONDS with one job; the inputs it finds go to
# fuzz/work/<target> (git-ignored), crashes to fuzz/artifacts/<target>; `make fuzz-cmin`
# merges what adds coverage into the committed fuzz/corpus/<target> and minimises it.
# Sanitizer none by default: vlm-core has no unsafe code, bounds and overflow checks are on
# (cargo-fuzz builds with debug assertions), and AddressSanitizer makes a run 6x slower;
# FUZZ_SANITIZER=address for the unsafe code of the dependencies (then FUZZ_RSS_MB=2048:
# its quarantine alone holds some 500 MB).
FUZZ_CARGO ?= cargo +nightly
FUZZ_TARGETS ?= scenario_json scenario_overrides
FUZZ_SECONDS ?= 60
FUZZ_SANITIZER ?= none
# A hang: 30 s, where a typical input takes 1 ms and the longest legitimate one (a period of
# an absurdly stiff model within vlm-core's step budget) 5-10 s. Runaway memory: 15x the
# usual 35 MB.
FUZZ_TIMEOUT_S ?= 30
FUZZ_RSS_MB ?= 512
FUZZ_MALLOC_MB ?= 256
FUZZ_MAX_LEN_scenario_json := 8192
FUZZ_MAX_LEN_scenario_overrides := 1024
FUZZ_DIR := $(CURDIR)/fuzz

fuzz: $(addprefix fuzz-run-,$(FUZZ_TARGETS))

fuzz-cmin: $(addprefix fuzz-cmin-,$(FUZZ_TARGETS))

fuzz-tool:
	command -v cargo-fuzz >/dev/null 2>&1 || $(CARGO) install cargo-fuzz --locked

fuzz-run-%: fuzz-tool
	mkdir -p $(FUZZ_DIR)/work/$*
	$(FUZZ_CARGO) fuzz run --sanitizer $(FUZZ_SANITIZER) $* $(FUZZ_DIR)/work/$* $(FUZZ_DIR)/corpus/$* -- \
		-max_total_time=$(FUZZ_SECONDS) -timeout=$(FUZZ_TIMEOUT_S) -rss_limit_mb=$(FUZZ_RSS_MB) \
		-malloc_limit_mb=$(FUZZ_MALLOC_MB) -max_len=$(FUZZ_MAX_LEN_$*) -print_final_stats=1 \
		$(if $(wildcard $(FUZZ_DIR)/$*.dict),-dict=$(FUZZ_DIR)/$*.dict)

fuzz-cmin-%: fuzz-tool
	mkdir -p $(FUZZ_DIR)/work/$*
	$(FUZZ_CARGO) fuzz run --sanitizer $(FUZZ_SANITIZER) $* $(FUZZ_DIR)/corpus/$* $(FUZZ_DIR)/work/$* -- \
		-merge=1 -timeout=$(FUZZ_TIMEOUT_S) -rss_limit_mb=$(FUZZ_RSS_MB) -max_len=$(FUZZ_MAX_LEN_$*)
	$(FUZZ_CARGO) fuzz cmin --sanitizer $(FUZZ_SANITIZER) $* $(FUZZ_DIR)/corpus/$* -- \
		-timeout=$(FUZZ_TIMEOUT_S) -rss_limit_mb=$(FUZZ_RSS_MB)

clean:
	$(CARGO) clean
	rm -rf $(VENV) out $(DIST) .pytest_cache .mypy_cache
	find python -name '*.so' -delete
	find python tests -name __pycache__ -type d -prune -exec rm -rf {} +
