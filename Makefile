# scout: `make demo` runs the main job on the built-in dataset, `make test` runs the tests.
# Both set everything up first; a second `make setup` takes seconds (stamp file below).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.scout-installed
export PYOPENGL_PLATFORM := egl
export DO_NOT_TRACK := 1
export PREFECT_SERVER_ANALYTICS_ENABLED := false
export OMP_WAIT_POLICY := PASSIVE

.PHONY: setup system-deps demo test bench benchmark benchmark-results clean

setup: system-deps $(STAMP)

# pyrender renders offscreen through EGL; Mesa provides it on the CPU (and a GPU driver where there is one).
system-deps:
	@if ! ldconfig -p | grep -q 'libEGL.so.1' || ! ldconfig -p | grep -q 'libEGL_mesa.so.0'; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing EGL/Mesa (libegl1 libegl-mesa0 libgl1-mesa-dri libgles2) with apt-get"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 >/dev/null; \
	  else \
	    echo "scout needs EGL (Mesa) for offscreen rendering: install libegl1 libegl-mesa0 libgl1-mesa-dri (as root) and rerun"; exit 1; \
	  fi; \
	fi

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -U pip
	$(BIN)/python -m pip install -q -e .
	@touch $(STAMP)

demo: setup
	$(BIN)/scout demo

test: setup
	$(BIN)/python -m pytest -n 2 --dist loadfile

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(BIN)/python $$b --quick || exit 1; done

# The published benchmark (README "The benchmark"): its warehouse in $(BENCH_DATA) (both datasets evaluated together
# by benchmark-data, then each apart), then the tables and the .npz data under benchmarks/results/benchmark/.
# About 2.3 h on 2 cores; stop and rerun to resume.
BENCH_DATA ?= scout-bench
BENCH_ARGS ?= --builtin-objects 48 --ycb-limit 12
BENCH_OUT := benchmarks/results/benchmark

BENCH_SEEDS ?= 50-89

benchmark: setup
	$(BIN)/scout --data-dir $(BENCH_DATA) benchmark-data $(BENCH_ARGS) --seeds $(BENCH_SEEDS)
	@for ds in builtin ycb-pip; do for m in dcd cd_l1 iou; do \
	  $(BIN)/scout --data-dir $(BENCH_DATA) evaluate --dataset $$ds --metric $$m --seeds $(BENCH_SEEDS) || exit 1; \
	done; done
	$(MAKE) benchmark-results

benchmark-results: setup
	$(BIN)/scout --data-dir $(BENCH_DATA) tables --out $(BENCH_OUT)
	@mkdir -p $(BENCH_OUT)/data
	@for ds in builtin ycb-pip; do for m in dcd cd_l1 iou; do \
	  $(BIN)/scout --data-dir $(BENCH_DATA) export npz $(BENCH_OUT)/data/$$ds-$$m.npz --dataset $$ds --metric $$m \
	    --categories $(BENCH_OUT)/data/$$ds-categories.csv || exit 1; \
	done; done

clean:
	rm -rf scout-data .pytest_cache
