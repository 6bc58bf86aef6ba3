# The two commands: `make demo` and `make test`. Each creates .venv when it is missing.
# `make docs` builds the documentation site into docs/_build/html; `make figures` regenerates the
# demo's figures the README and the pages show (docs/figures); `make notebooks` executes the
# notebooks into out/notebooks/*.html (the stored notebooks stay without outputs); `make lint`
# checks unused names and import order with ruff (installed by that target alone).
# Installs take the versions the suite last passed with from .ci/constraints.txt (pyproject.toml
# keeps the bounds the code supports); `make constraints` records the current .venv's after a
# passing run. The install takes about a minute on a fresh machine: `python benchmarks/install.py`
# times `make .venv/.installed` in a fresh clone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CONSTRAINTS := .ci/constraints.txt

# The small dense solves here gain nothing from OpenBLAS's threads, whose spinning takes a
# core from CasADi's evaluation on a 2-core machine.
export OPENBLAS_NUM_THREADS ?= 1

.PHONY: demo test bench docs figures notebooks clean constraints lint

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml $(CONSTRAINTS)
	$(BIN)/python -m pip install --quiet --upgrade pip
	@echo "installing lfjc-opt with its test extras into $(VENV), versions from $(CONSTRAINTS) (a minute on a fresh machine)"
	$(BIN)/python -m pip install --quiet -c $(CONSTRAINTS) -e ".[dev,dask,control]"
	@echo "fetching DAQP's C sources (the daqp sdist, a file: nothing is built) for the C export into its cache"
	@$(BIN)/python -m mpc.export || echo "the install goes on without them: only the C export needs them"
	touch $(STAMP)

constraints: $(STAMP)
	@{ sed -n '1,/^# after/p' $(CONSTRAINTS); $(BIN)/python -m pip freeze --exclude-editable | grep -v '^ruff=='; } > $(CONSTRAINTS).new
	mv $(CONSTRAINTS).new $(CONSTRAINTS)

demo: $(STAMP)
	$(BIN)/lfjc-opt demo --out out

figures: $(STAMP)
	$(BIN)/lfjc-opt demo --out out --figures docs/figures

# The docs extra goes into .venv for this target alone. Warnings are errors (nitpicky references);
# the notebooks are rendered as stored, without running them (docs/conf.py); linkcheck then checks
# every link of the pages (they link within the site alone, so it runs offline).
DOCS_STAMP := $(VENV)/.docs-installed

$(DOCS_STAMP): $(STAMP) pyproject.toml $(CONSTRAINTS)
	$(BIN)/python -m pip install --quiet -c $(CONSTRAINTS) -e ".[docs]"
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/python -m sphinx -b html -W --keep-going -q docs docs/_build/html
	$(BIN)/python -m sphinx -b linkcheck -W --keep-going -q docs docs/_build/linkcheck
	@echo "the site: docs/_build/html/index.html"

# The kernels draw inline (their default): an MPLBACKEND from the caller's environment would keep
# the figures out of the HTML, so it is unset for them.
notebooks: $(STAMP)
	@mkdir -p out/notebooks
	env -u MPLBACKEND $(BIN)/python -m jupyter nbconvert --to html --execute --ExecutePreprocessor.timeout=600 \
		--output-dir out/notebooks notebooks/*.ipynb

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -c $(CONSTRAINTS) -e ".[dev,bench,dask,control]"
	$(BIN)/python benchmarks/fit.py
	$(BIN)/python benchmarks/mpc_step.py
	$(BIN)/python benchmarks/nmpc.py
	$(BIN)/python benchmarks/design.py
	$(BIN)/python benchmarks/robustness.py
	$(BIN)/python benchmarks/interval_coverage.py
	$(BIN)/python benchmarks/export.py
	$(BIN)/python benchmarks/blocking.py
	$(BIN)/python benchmarks/realrig.py
	$(BIN)/python benchmarks/realrig.py --extended
	$(BIN)/python benchmarks/realrig.py --sines
	$(BIN)/python benchmarks/realrig.py --prior
	$(BIN)/python benchmarks/any_rig.py
	$(BIN)/python benchmarks/unseen_rig.py
	$(BIN)/python benchmarks/startup.py

lint: $(BIN)/python
	$(BIN)/python -m pip install --quiet ruff
	$(BIN)/python -m ruff check .

clean:
	rm -rf $(VENV) out .pytest_cache
