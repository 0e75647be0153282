# tether_sim: `make demo` and `make test` work on a fresh machine (Python 3.11 + network to PyPI).
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

# Loopback-only DDS discovery (Humble reads ROS_LOCALHOST_ONLY, later distros the range) and a domain of
# this run's own, for every ROS run started from here.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
ifneq ($(filter foxy galactic humble iron,$(ROS_DISTRO)),)
export ROS_LOCALHOST_ONLY := 1
endif
export ROS_DOMAIN_ID ?= $(shell echo $$(( $$$$ % 90 + 10 )))
export PYTHONDONTWRITEBYTECODE :=

.PHONY: venv demo lint docs warm-up test test-fast test-fuzz bench clean reference-bag

venv: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt setup.py
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "need $(PYTHON) (the ROS 2 Kilted wheels are built for Python 3.11)"; exit 2; }
	@echo "== first run: installing ROS 2 Kilted wheels and the dependencies into $(VENV)/ (about 4 minutes, once) =="
	@test -x $(BIN)/python || { echo "-- creating $(VENV) with $(PYTHON)"; $(PYTHON) -m venv $(VENV); }
	@echo "-- [1/2] pip install -r requirements-test.txt (one line per package as pip collects it)"
	@# --no-compile: the modules a run imports are byte-compiled on first import; compiling every file of
	@# scipy, numba and the ROS wheels up front costs about 40 s of the first install
	$(BIN)/python -m pip install --progress-bar off --no-compile -r requirements-test.txt
	@echo "-- [2/2] pip install -e . (tether_sim itself)"
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .
	@# setup.cfg puts console scripts in lib/tether_sim (where `ros2 run` looks); link them onto the venv's PATH too
	for s in $(VENV)/lib/tether_sim/*; do ln -sf ../lib/tether_sim/$$(basename $$s) $(BIN)/$$(basename $$s); done
	touch $(STAMP)

demo: venv
	@echo "== make demo: the paper's Fig. 4 run through the ROS 2 nodes, recorded to bags/ (about a minute) =="
	$(BIN)/python -m tether_sim.cli.demo

# Gates: ruff on the whole tree, mypy (strict on the whole package, the @njit kernels relaxed; see setup.cfg),
# import-linter: the layers of setup.cfg (nodes, cli > protocol, bag, plots > control, studies > core > config)
# and no static ROS import outside tether_sim.nodes;
# vermin: nothing newer than Python 3.10 (Humble's Python; Jazzy has 3.12, the Kilted wheels 3.11);
# and the documentation built strictly (a missing page, a broken link or an unknown table marker fails).
lint: venv
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/lint-imports setup.cfg
	$(BIN)/vermin -t=3.10- --no-tips --violations tether_sim
	$(BIN)/mkdocs build --strict -d build/site

# The documentation alone, into build/site (open build/site/index.html).
docs: venv
	$(BIN)/mkdocs build --strict -d build/site

# Everything: lint, then every test (DDS, subprocess and fuzz tiers included). Lint runs beside the numba
# warm-up (test/warm_up.py: a cold compile of every kernel, a minute on a fresh clone), which pytest then skips.
# Three xdist workers on 2 cores: the DDS tests wait on discovery and paced runs, which a third worker fills.
test: venv
	$(MAKE) --no-print-directory -j2 lint warm-up
	TETHER_SIM_TEST_NO_WARM_UP=1 $(BIN)/python -m pytest -ra -n 3

warm-up: venv
	$(BIN)/python test/warm_up.py

# The inner loop: no DDS, no child process per case, the fuzz tier at its small profile (well under a minute).
test-fast: venv
	HYPOTHESIS_PROFILE=fast $(BIN)/python -m pytest -ra -q -n 2 -m "not ros and not subprocess and not slow"

# A longer hostile-input run for release checks (minutes): many more examples per property.
test-fuzz: venv
	HYPOTHESIS_PROFILE=release $(BIN)/python -m pytest -ra -q -m fuzz

# Benchmarks: heyoka (bench_peers.py's peer) is installed here only, never by the package or `make test`.
bench: venv
	$(BIN)/python -m pip install --quiet -r requirements-bench.txt
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

# The committed reference bag (bags/reference/paper_fig4): the Fig. 4 run of the real nodes.
reference-bag: venv
	rm -rf bags/reference/paper_fig4
	$(BIN)/python -m tether_sim.nodes.bringup --record bags/reference/paper_fig4 --exit-when-done \
	  --ros-args --params-file msg_configs/paper_fig4.yaml -p realtime_factor:=0.0
	$(BIN)/tether-sim bag info bags/reference/paper_fig4

clean:
	rm -rf $(VENV) build install log .pytest_cache .mypy_cache .ruff_cache .hypothesis
