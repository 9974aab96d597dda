# host/acceldrive/gait: biped walking planner and whole-body control (issue 6).
# Its tests (tests/gait) run with every `make test` through pytest; this adds the benchmark.

.PHONY: bench-gait
bench-gait: setup
	@$(PY) tests/bench/bench_gait.py

BENCH_TARGETS += bench-gait

# 20 steps of the 10-DOF biped on the simulator over the emulated CAN bus (about 1 minute).
.PHONY: bench-gait-walk
bench-gait-walk: setup $(BUILD_ALL)
	@$(VENV)/bin/acceldrive gait walk --sim --steps 20

BENCH_TARGETS += bench-gait-walk
