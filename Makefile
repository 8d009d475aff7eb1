# The two commands of the README. Each sets up what is missing first (venv,
# pinned packages, colcon build), then runs in a private network namespace.
PYTHON ?= python3

.PHONY: demo test setup bench clean
demo:
	$(PYTHON) scripts/atlantis.py demo

test:
	$(PYTHON) scripts/atlantis.py test

setup:
	$(PYTHON) scripts/atlantis.py setup

bench:
	$(PYTHON) scripts/atlantis.py bench

clean:
	rm -rf build install log out
