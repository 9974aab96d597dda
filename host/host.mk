# host/: drive interface, function-based control framework, experiments (issue 5).
# Tests live in tests/host (pytest); `make bench` prints the host-cycle table.
.PHONY: bench-host host-tests
bench-host: setup
	@$(PY) tests/bench/bench_host.py --cycles 3000
BENCH_TARGETS += bench-host

host-tests: setup
	@$(PY) -m pytest tests/host
