# Two commands do all set-up on a fresh clone: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test install gate bench mutate clean docs

EXAMPLE_LAW := examples/pd_feedforward

# an editable install of a package whose folders are mapped (mocosim.controllers = controllers/, ...) goes through
# setuptools' meta-path finder, which always prints an information-only notice ("Editable installation ... be
# careful with folders named like your package"): not a problem of ours to fix, so not shown
EDITABLE := PYTHONWARNINGS="ignore:Editable installation" $(BIN)/python -m pip install --quiet -e

$(STAMP): pyproject.toml $(EXAMPLE_LAW)/pyproject.toml $(EXAMPLE_LAW)/mocosim_pd_feedforward/__init__.py
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(EDITABLE) '.[dev]'
	# the example law package (a law from a user's own package, found by its entry points)
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation $(EXAMPLE_LAW)
	touch $(STAMP)

install: $(STAMP)

# the package's bytecode, written even where PYTHONDONTWRITEBYTECODE is set: every mocosim process then starts
# without compiling its modules (about 0.3 s; an edited module is compiled again in memory, never stale)
BYTECODE := PYTHONDONTWRITEBYTECODE= $(BIN)/python -m compileall -q controllers fmus pipeline mocosim

## demo: install, build the native units (progress and time on stderr), run the computed-torque scenario
demo: $(STAMP)
	$(BYTECODE)
	$(BIN)/mocosim build
	$(BIN)/mocosim run scenarios/panda_computed_torque.yaml

## test: install (with dev extras), lint (ruff, the import layers, mypy, complexity) and run the test suite
test: $(STAMP)
	$(BIN)/python scripts/layout.py build/layout
	$(BIN)/ruff check --quiet .
	cd build/layout && PYTHONPATH=. $(CURDIR)/$(BIN)/lint-imports $(CURDIR)/pyproject.toml
	cd build/layout && $(CURDIR)/$(BIN)/mypy --config-file $(CURDIR)/pyproject.toml --cache-dir $(CURDIR)/build/mypy-cache mocosim
	$(BIN)/python scripts/complexity.py
	$(BIN)/python -m pytest -q

## docs: the reference site (mkdocs, strict: a broken link or a missing page fails), into site/
DOCS_STAMP := $(VENV)/.docs-installed
$(DOCS_STAMP): $(STAMP)
	$(EDITABLE) '.[docs]'
	touch $(DOCS_STAMP)

docs: $(DOCS_STAMP)
	$(BIN)/python scripts/docs_index.py
	$(BIN)/python scripts/layout.py build/layout
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

## bench: the closed-loop benchmark (the reference FMU loop vs Drake and the bare loop), the sweep rate, the resumed Dask sweep; then the README's table
bench: $(STAMP)
	$(BYTECODE)
	$(BIN)/python -m pip install --quiet "drake>=1.30"  # the [bench] extra of pyproject.toml
	$(BIN)/python benchmarks/closed_loop.py
	$(BIN)/python benchmarks/sweep_rate.py
	$(BIN)/python benchmarks/validate_memory.py
	$(BIN)/python benchmarks/dask_resume.py
	$(BIN)/python benchmarks/update_readme.py

## mutate: mutation testing of the core, area by area, then the named mutations (not part of CI's time); report in docs/mutation.md
# AREAS="cosim laws" some areas only; MUTANTS="mocosim.pipeline.cosim.plan.* ..." some mutant names only
mutate: $(STAMP)
	$(BIN)/python -m pip install --quiet "mutmut>=3.3,<4"
	$(BIN)/python scripts/mutate.py $(AREAS) $(if $(MUTANTS),-- $(MUTANTS))
	$(if $(AREAS)$(MUTANTS),,$(BIN)/python scripts/named_mutations.py && $(BIN)/python scripts/mutation_report.py benchmarks/mutation/*.json > docs/mutation.md)

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
