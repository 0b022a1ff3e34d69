# Two commands for a fresh machine: `make demo` and `make test`.
# Both create .venv when it is missing (about 3 minutes: torch is large). The
# requirements are not byte-compiled at install (--no-compile): Python compiles what
# it imports, once, and most of torch's files are never imported here.

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.twomass-installed
PKGS := twomass_common twomass_bags twomass_plant twomass_control twomass_estimators twomass_sim twomass_nodes twomass_bringup twomass_cli twomass_testing
# DDS stays on loopback; each make run gets its own domain unless one is given.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))

.PHONY: demo test lint venv clean-venv models bench

venv: $(STAMP)

$(STAMP): requirements.txt requirements-dev.txt $(foreach p,$(PKGS),src/$(p)/pyproject.toml src/$(p)/setup.py) $(wildcard src/*/*/csrc/*.c)
	@cc --version >/dev/null 2>&1 || { echo "make: no C compiler: the plant and controller kernels are C; install one (Debian/Ubuntu: sudo apt-get install build-essential; Fedora: sudo dnf install gcc make), then run make again" >&2; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-compile -r requirements.txt -r requirements-dev.txt
	$(BIN)/python -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation --config-settings editable_mode=compat $(foreach p,$(PKGS),-e src/$(p))
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/twomass demo

lint: $(STAMP)
	$(BIN)/ruff check src tests bench
	$(BIN)/mypy src

# The `pinned` tests (determinism, pinned values) again, first with numpy's AVX-512 kernels
# off, then with its AVX2 kernels, glibc's FMA and AVX2 variants and OpenBLAS's newer
# kernels off: green here is green on a CPU without AVX-512 or AVX2 (docs/development.md).
PINNED := $(BIN)/python -m pytest -m pinned -p no:cacheprovider --durations=3
NO_AVX512 := NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
NO_AVX2 := NPY_DISABLE_CPU_FEATURES="X86_V3" GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA OPENBLAS_CORETYPE=Nehalem

test: lint
	$(BIN)/python -m pytest
	$(NO_AVX512) $(PINNED)
	$(NO_AVX2) $(PINNED)

models: $(STAMP)
	$(BIN)/twomass train-all

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean-venv:
	rm -rf $(VENV)
