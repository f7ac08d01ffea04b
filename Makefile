# Two set-up commands: `make demo` and `make test`. Each creates .venv and installs into it.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
# A second venv for Ray: ray[rllib] 2.60 pins gymnasium == 1.2.2, while .venv keeps
# the newest gymnasium; torch stays on the CPU build through constraints.txt in both.
VENV_RAY  := .venv-ray
PY_RAY    := $(VENV_RAY)/bin/python
STAMP_RAY := $(VENV_RAY)/.installed-stamp

.PHONY: install install-ray browser test test-main test-ray fuzz demo lint bench bench-sweep clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[dev,rl,web,interop]"
	touch $(STAMP)

$(STAMP_RAY): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV_RAY)
	$(PY_RAY) -m pip install --quiet --disable-pip-version-check -c constraints.txt -e ".[dev,rl,ray]"
	touch $(STAMP_RAY)

install-ray: $(STAMP_RAY)

# The web page's browser tests drive the system's Chromium (Playwright cannot download its own
# browser here): Debian's package, installed once with apt when it is missing.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  SUDO=""; [ "$$(id -u)" -eq 0 ] || SUDO="sudo"; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq chromium; }

test: test-main test-ray

# The main suite in .venv (no Ray there: tests/ray is left out).
test-main: $(STAMP) browser
	$(PY) -m pytest -q --ignore=tests/ray

# Ray sweeps and RLlib, then the environment and evaluation tests again under RLlib's gymnasium.
test-ray: $(STAMP_RAY)
	$(PY_RAY) -c "import gymnasium, ray; print('.venv-ray: ray', ray.__version__, 'gymnasium', gymnasium.__version__)"
	$(PY_RAY) -m pytest -q tests/ray tests/uavthreat_env

# The property-based bad-input suites with fresh random examples, ten times as many as make
# test's fixed set (tests/fuzzing.py): run it to look for new failures (each one prints its
# reproduce blob).
fuzz: $(STAMP)
	$(PY) -m pytest -q --ignore=tests/ray --hypothesis-profile=explore -k "bad_inputs or properties"

demo: $(STAMP)
	$(VENV)/bin/uavthreat demo --out runs/demo

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

bench: $(STAMP)
	$(PY) benchmarks/bench_planners.py

bench-sweep: $(STAMP_RAY)
	$(PY_RAY) benchmarks/bench_sweep.py

clean:
	rm -rf $(VENV) $(VENV_RAY) runs build *.egg-info
