# The README's two commands: `make demo` and `make test`.
PYTHON ?= python3.11
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
DEMO_DIR ?= demo_out

.PHONY: demo test install install-test benchmark clean

# `pip check` guards numpy < 2 (bpy breaks on numpy 2). Newer pips also list bpy as "not supported
# on this platform" (its wheel tag), which is not a conflict: that line alone is ignored.
PIP_CHECK = out="$$($(PIP) check 2>&1)"; \
	if echo "$$out" | grep -v -e "is not supported on this platform" -e "No broken requirements" | grep -q .; \
	then echo "$$out"; exit 1; fi

$(PY):
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(PY)
	$(PIP) install -e .
	@$(PIP_CHECK)
	touch $@

$(TEST_STAMP): pyproject.toml | $(PY)
	$(PIP) install -e ".[test]"
	@$(PIP_CHECK)
	touch $@ $(STAMP)

install: $(STAMP)
install-test: $(TEST_STAMP)

demo: $(STAMP)
	$(PY) -m hcm_demo --out $(DEMO_DIR)

test: $(TEST_STAMP)
	$(PY) -m pytest -q

benchmark: $(STAMP)
	$(PY) benchmarks/eval_speed.py

clean:
	rm -rf $(VENV) $(DEMO_DIR) .pytest_cache
