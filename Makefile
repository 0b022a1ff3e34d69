# Two commands for a fresh machine: `make demo` and `make test`.
# Both create .venv when it is missing. uv (pinned, installed by pip) installs the pinned
# wheels in parallel. `make demo` installs only what the demo imports (requirements.txt,
# no torch: the shipped networks run on numpy); `make test` and `make venv` add torch and
# the tools. Every step byte-compiles what it installed, so no run compiles a module,
# whatever PYTHONDONTWRITEBYTECODE says (Python still reads the .pyc files it finds).

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
UV_PIN := uv==0.13.8
UV := $(BIN)/uv
INSTALL := $(UV) pip install -q --python $(BIN)/python
# Stamps: runtime requirements, all requirements, the editable packages, everything.
RUNTIME := $(VENV)/.twomass-runtime
DEPS := $(VENV)/.twomass-deps
PACKAGES := $(VENV)/.twomass-packages
STAMP := $(VENV)/.twomass-installed
PKGS := twomass_common twomass_bags twomass_plant twomass_control twomass_estimators twomass_sim twomass_nodes twomass_bringup twomass_cli twomass_testing
# compileall writes .pyc whatever PYTHONDONTWRITEBYTECODE says. The demo's venv gets only
# what the project imports (tools/compile_imports.py), the whole venv everything but the
# parts of torch and its dependencies that nothing here imports (a third of its files).
NOT_IMPORTED := /torch/(_inductor|_dynamo|onnx|testing/_internal)/|/site-packages/(sympy|networkx|pip)/
PURELIB = $$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_path("purelib"))')
COMPILE_SITE = $(BIN)/python -m compileall -q -j 0 -x '$(NOT_IMPORTED)' $(PURELIB)
# setuptools, which each of the ten parallel package builds would compile again.
COMPILE_BUILD = site=$(PURELIB) && $(BIN)/python -m compileall -q -j 0 $$site/setuptools $$site/pkg_resources $$site/_distutils_hack
# The editable sources (__pycache__ is gitignored); cheap when nothing changed, so
# `make demo` and `make test` run it again after edits.
COMPILE_SRC = $(BIN)/python -m compileall -q -j 0 $(foreach p,$(PKGS),src/$(p)/$(p))
# DDS stays on loopback; each make run gets its own domain unless one is given.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 100 + 100 )))

.PHONY: demo test lint venv deps clean-venv models bench

venv: $(STAMP)
deps: $(DEPS)

$(UV):
	@cc --version >/dev/null 2>&1 || { echo "make: no C compiler: the plant and controller kernels are C; install one (Debian/Ubuntu: sudo apt-get install build-essential; Fedora: sudo dnf install gcc make), then run make again" >&2; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --disable-pip-version-check $(UV_PIN)

$(RUNTIME): requirements.txt | $(UV)
	$(INSTALL) -r requirements.txt
	$(COMPILE_BUILD)
	touch $@

$(DEPS): requirements.txt requirements-torch.txt requirements-dev.txt $(RUNTIME)
	$(INSTALL) -r requirements.txt -r requirements-torch.txt -r requirements-dev.txt
	$(COMPILE_SITE)
	touch $@

$(PACKAGES): $(foreach p,$(PKGS),src/$(p)/pyproject.toml src/$(p)/setup.py) $(wildcard src/*/*/csrc/*.c) $(RUNTIME)
	$(INSTALL) --no-deps --no-build-isolation -C editable_mode=compat $(foreach p,$(PKGS),-e src/$(p))
	$(COMPILE_SRC)
	$(BIN)/python tools/compile_imports.py $(PKGS)
	touch $@

$(STAMP): $(DEPS) $(PACKAGES)
	touch $@

demo: $(PACKAGES)
	@$(COMPILE_SRC)
	$(BIN)/twomass demo

lint: $(STAMP)
	$(BIN)/ruff check src tests bench tools
	$(BIN)/mypy src

# The suite in three phases (tests/conftest.py): the modules without graphs on two
# workers, one per core; the README's run and the modules that start graphs, on two
# workers too (two graph tests at once each take about 10 % longer than alone); then the
# real-time modules that must have the machine to themselves, one at a time.
WORKERS ?= -n 2 --dist loadfile
# The `pinned` tests (determinism, pinned values) again, first with numpy's AVX-512 kernels
# off, then with its AVX2 kernels, glibc's FMA and AVX2 variants and OpenBLAS's newer
# kernels off: green here is green on a CPU without AVX-512 or AVX2 (docs/development.md).
# No `pinned` test selected (pytest's exit code 5) is no failure. Only the files that mark
# tests `pinned` are collected (collecting the whole suite takes longer than these tests).
PINNED_FILES = $(shell grep -rlE 'mark\.pinned' tests examples --include='*.py')
PINNED = $(BIN)/python -m pytest -m pinned -p no:cacheprovider --durations=3 $(PINNED_FILES)
NO_AVX512 := NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL AVX512_SPR"
NO_AVX2 := NPY_DISABLE_CPU_FEATURES="X86_V3" GLIBC_TUNABLES=glibc.cpu.hwcaps=-AVX2,-FMA OPENBLAS_CORETYPE=Nehalem

# mypy takes one core for about 25 s from cold: in `make test` it runs beside the
# parallel phase instead of before it, and its report follows the phase's; either
# failing fails the run.
test: $(STAMP)
	$(BIN)/ruff check src tests bench tools
	@$(COMPILE_SRC)
	@$(BIN)/mypy src > $(VENV)/mypy.log 2>&1 & typing=$$!; \
	echo "TWOMASS_TEST_PHASE=parallel $(BIN)/python -m pytest $(WORKERS)  (and $(BIN)/mypy src beside it)"; \
	TWOMASS_TEST_PHASE=parallel $(BIN)/python -m pytest $(WORKERS); tests=$$?; \
	wait $$typing; typed=$$?; echo "$(BIN)/mypy src"; cat $(VENV)/mypy.log; \
	[ $$tests -eq 0 ] && [ $$typed -eq 0 ]
	TWOMASS_TEST_PHASE=graphs $(BIN)/python -m pytest $(WORKERS)
	TWOMASS_TEST_PHASE=alone $(BIN)/python -m pytest || [ $$? -eq 5 ]
	$(NO_AVX512) $(PINNED) || [ $$? -eq 5 ]
	$(NO_AVX2) $(PINNED) || [ $$? -eq 5 ]

models: $(STAMP)
	$(BIN)/twomass train-all

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean-venv:
	rm -rf $(VENV)
