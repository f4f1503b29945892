# dmp_learning: the two contract commands are `make demo` and `make test`; both build ./.venv first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
BENCH  := .venv-bench
OUT    ?= output

.PHONY: venv demo test bench clean

venv: $(STAMP)

# Re-installs only when the package definition changed; otherwise make sees the stamp and does nothing.
$(STAMP): setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet 'setuptools<80' wheel
	$(PY) -m pip install --quiet --use-pep517 -e '.[all,test]'
	touch $(STAMP)

demo: venv
	$(VENV)/bin/dmp-learning demo

test: venv
	$(PY) -m pytest -q test

# The libraries we compare against are installed only into a separate venv, never as our dependencies.
$(BENCH)/.installed: setup.py setup.cfg package.xml benchmarks/requirements.txt
	test -x $(BENCH)/bin/python || $(PYTHON) -m venv $(BENCH)
	$(BENCH)/bin/python -m pip install --quiet 'setuptools<80' wheel
	$(BENCH)/bin/python -m pip install --quiet --use-pep517 -e . -r benchmarks/requirements.txt
	touch $(BENCH)/.installed

# All speed and load benchmarks (about 8 minutes; tables printed and written to $(OUT)/bench/*.md).
bench: venv $(BENCH)/.installed
	$(BENCH)/bin/python benchmarks/bench_dmp.py --out $(OUT)/bench
	$(PY) benchmarks/bench_sim.py --out $(OUT)/bench
	$(PY) benchmarks/bench_pipeline.py --updates 8 --out $(OUT)/bench
	$(PY) benchmarks/bench_analysis.py --out $(OUT)/bench
	$(PY) benchmarks/bench_soak.py --duration 60 --learner --out $(OUT)/bench

clean:
	rm -rf $(VENV) $(BENCH) build install log $(OUT) *.egg-info
