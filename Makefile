# One-command set-up on a fresh Debian machine (as root): `make demo`, `make test`.
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.manylights-installed
# Debian packages the project needs: Debian's PoCL (the fast CPU OpenCL driver) and the
# Mesa EGL/GL libraries VTK renders offscreen with.
LINT   := src tests $(wildcard benchmarks)
APT_PACKAGES := pocl-opencl-icd ocl-icd-libopencl1 libegl1 libegl-mesa0 libgl1 libgl1-mesa-dri libglx-mesa0

# The suite on two pytest-xdist workers, a test file per worker at a time (its module
# fixtures built once): a cold PoCL kernel build keeps one core busy, so one process
# leaves the other idle. `make test PYTEST_WORKERS=` runs it in one process.
PYTEST_WORKERS ?= -n 2 --dist loadfile

.PHONY: setup demo test lint format bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	@missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "apt-get install$$missing"; apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; \
	  else echo "warning: missing Debian packages:$$missing (run as root, or: sudo apt-get install$$missing)"; fi; \
	fi
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test,distributed]'
	touch $(STAMP)

demo: setup
	$(VENV)/bin/manylights render --demo

test: setup
	$(VENV)/bin/ruff check $(LINT)
	$(VENV)/bin/ruff format --check $(LINT)
	$(VENV)/bin/pytest $(PYTEST_WORKERS)

format: setup
	$(VENV)/bin/ruff format $(LINT)
	$(VENV)/bin/ruff check --fix $(LINT)

bench: setup
	$(VENV)/bin/manylights bench --out out/bench

clean:
	rm -rf $(VENV) out .pytest_cache .ruff_cache
