# Two commands for a newcomer: `make run` and `make test`. Both install what is missing first.
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl
# an episode is single-threaded by design; idle BLAS workers would only spin
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: install run test test-slow bench system-deps clean

# Mesa's EGL renders offscreen on the CPU; install it where it is missing (needs root, as on CI).
system-deps:
	@bash scripts/install_system_deps.sh

$(STAMP): pyproject.toml constraints.txt
	@$(MAKE) --no-print-directory system-deps
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[test,ray]'
	@touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/hsb run

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) scripts/bench_all.py
	$(PY) scripts/profile_episode.py --streams left,depth --sim-seconds 10
	$(PY) scripts/bench_eval.py

clean:
	rm -rf $(VENV) build *.egg-info
