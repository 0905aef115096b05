# visarm — see README.md
PYTHON ?= python3.11
VENV   ?= .venv
PY      = $(VENV)/bin/python
STAMP   = $(VENV)/.installed

.PHONY: venv demo test test-unit test-integration test-faults lock clean

# Every node is a process of its own, started anew for each run: with PYTHONDONTWRITEBYTECODE set
# (as on this machine and in many images) each one compiled the project's sources again
# (importing the loop's and the vision's nodes: 0.87 CPU-s, 0.78 from bytecode). compileall
# writes the bytecode whatever that variable says, and refreshes only what changed.
COMPILE = $(PY) -m compileall -q packages bringup tests > /dev/null

$(STAMP): requirements.lock pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -r requirements.lock
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	@touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(COMPILE)
	$(VENV)/bin/visarm run config/scenarios/default.yaml --record bags/demo.mcap --metrics demo_metrics.json --quiet

test: $(STAMP)
	$(COMPILE)
	$(PY) -m pytest tests

test-unit: $(STAMP)
	$(COMPILE)
	$(PY) -m pytest tests/unit

test-integration: $(STAMP)
	$(COMPILE)
	$(PY) -m pytest tests/integration

# The long fault matrix (kill -9 of every node at 5 moments); make test runs three of its cases.
test-faults: $(STAMP)
	$(COMPILE)
	VISARM_FAULTS_FULL=1 $(PY) -m pytest tests/faults/test_kill9.py

# Re-resolve the pinned versions from pyproject.toml (needs the registry).
lock:
	rm -rf /tmp/visarm-lock && $(PYTHON) -m venv /tmp/visarm-lock
	/tmp/visarm-lock/bin/pip install --quiet . pytest
	/tmp/visarm-lock/bin/pip freeze --exclude visarm | grep -E '^(ros-|[A-Za-z][A-Za-z0-9.-]*==)' \
	  | grep -vE '^[a-z]+(_[a-z]+)*_(msgs|interfaces)==|^(rclpy|rcutils|std_srvs|rosidl_[a-z_]+)==' > requirements.lock.new
	@echo "review requirements.lock.new, then move it over requirements.lock"

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
