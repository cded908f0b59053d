# Optional shortcuts (make is not needed): each target is the README's command.
# Every target runs inside the FEniCSx 0.9 environment (set up on first use).
ENV := scripts/in-env

.PHONY: env demo test test-all bench
env:
	$(ENV) --setup-only
demo:
	$(ENV) python3 demos/hollow_disk.py
test:
	$(ENV) python3 -m pytest -q -m "not slow"
test-all:
	$(ENV) python3 -m pytest -q
bench:
	$(ENV) python3 benchmarks/dem_throughput.py --quick
