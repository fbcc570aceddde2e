# navkit: `make demo` runs the main job end to end, `make test` runs the tests.
# Both create .venv and install what is missing (Open3D's system library libusb-1.0-0 included).

VENV    ?= .venv
PYTHON  ?= python3
PY      := $(VENV)/bin/python
# A CPU build of torch 2.13.0 is on disk on the project's machines; an unpinned torch would
# download a CUDA build of several GB, so torch is installed first, pinned.
TORCH   ?= torch==2.13.0
STAMP   := $(VENV)/.navkit-installed
CORES   ?= $(shell nproc 2>/dev/null || echo 2)

.PHONY: setup test demo bench smoke clean-demo

setup: $(STAMP)

$(STAMP): pyproject.toml
	@ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || { \
	  echo "installing libusb-1.0-0 (needed by Open3D)"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0 >/dev/null; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q "$(TORCH)"
	$(PY) -m pip install -q -e '.[test,pipeline]'
	@touch $(STAMP)

test: setup
	$(PY) -m pytest

# The demo configuration of the benchmark pipeline: scenes -> episodes -> label -> train -> eval -> table.
demo: setup
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(VENV)/bin/snakemake -s pipelines/Snakefile --configfile pipelines/config/demo.yaml -c $(CORES) --quiet rules
	@echo "demo results: out/demo/results/table1.md"; cat out/demo/results/table1.md

smoke: setup
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(VENV)/bin/snakemake -s pipelines/Snakefile --configfile pipelines/config/smoke.yaml -c $(CORES) --quiet rules

bench: setup
	@for script in bench/bench_*.py; do echo "== $$script"; $(PY) $$script || exit 1; done

clean-demo:
	rm -rf out/demo
