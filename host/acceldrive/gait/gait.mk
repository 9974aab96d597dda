# host/acceldrive/gait: biped walking planner and whole-body control (issue 6).
# Its tests (tests/gait) run with every `make test` through pytest; this adds the benchmark.

.PHONY: bench-gait
bench-gait: setup
	@$(PY) tests/bench/bench_gait.py

BENCH_TARGETS += bench-gait
