# dmp_learning: the two contract commands are `make demo` and `make test`; both build ./.venv first.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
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
	$(VENV)/bin/dmp-learning bench viapoint --out $(OUT)/viapoint

test: venv
	$(PY) -m pytest -q test

bench: venv
	$(PY) benchmarks/bench_dmp.py --out $(OUT)/bench

clean:
	rm -rf $(VENV) build install log $(OUT) *.egg-info
