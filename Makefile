# navkit: `make demo` runs the main job end to end, `make test` runs the tests.
# Both create .venv and install what is missing (Open3D's system library libusb-1.0-0 included).

VENV    ?= .venv
PYTHON  ?= python3
PY      := $(VENV)/bin/python
# Installs never drift: torch, navkit and its extras are resolved in one pip call under
# requirements/constraints.txt, which pins every package CI tested. torch is pinned there
# (2.13.0, whose CPU build lies on disk on the project's machines); an unpinned torch would
# download a CUDA build of several GB.
TORCH       ?= torch==2.13.0
CONSTRAINTS := requirements/constraints.txt
STAMP       := $(VENV)/.navkit-installed
CORES       ?= $(shell nproc 2>/dev/null || echo 2)

.PHONY: setup test demo bench smoke clean-demo constraints

setup: $(STAMP)

$(STAMP): pyproject.toml $(CONSTRAINTS)
	@ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || { \
	  echo "installing libusb-1.0-0 (needed by Open3D)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -c $(CONSTRAINTS) "$(TORCH)" -e '.[test,pipeline]'
	@touch $(STAMP)

# After a deliberate upgrade: rebuild the pins from a fresh resolve of pyproject.toml.
constraints:
	rm -rf .venv-constraints && $(PYTHON) -m venv .venv-constraints
	.venv-constraints/bin/pip install -q "$(TORCH)" -e '.[test,pipeline]'
	{ sed -n '/^#/p' $(CONSTRAINTS); .venv-constraints/bin/pip freeze --all --exclude-editable \
	  | grep -v -e '^pip==' -e '^-e' | sed 's/+cpu$$//' | sort -f; } > $(CONSTRAINTS).new
	mv $(CONSTRAINTS).new $(CONSTRAINTS) && rm -rf .venv-constraints

test: setup
	$(PY) -m pytest

# The demo configuration of the benchmark pipeline: scenes -> episodes -> label -> train -> eval -> table.
demo: setup
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(VENV)/bin/snakemake -s pipelines/Snakefile --configfile pipelines/config/demo.yaml -c $(CORES) --quiet rules
	@echo "demo results: out/demo/results/table1.md"; cat out/demo/results/table1.md
	@printf '%s\n' "" \
	  "What the demo shows: the whole pipeline on 8 small scenes, with 12 test episodes a row, so the" \
	  "intervals are wide. Its own LSP-UNet rows use a model trained on about a thousand samples, far" \
	  "too few to beat optimism; the 'shipped model' rows run navkit's default model (38,300 generated" \
	  "samples, then 14,001 from real floors and generated homes and campus floors) on the same" \
	  "episodes. The full benchmark is results/table1.md (README, Results)."

smoke: setup
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(VENV)/bin/snakemake -s pipelines/Snakefile --configfile pipelines/config/smoke.yaml -c $(CORES) --quiet rules

bench: setup
	@for script in bench/bench_*.py; do echo "== $$script"; $(PY) $$script || exit 1; done

clean-demo:
	rm -rf out/demo
