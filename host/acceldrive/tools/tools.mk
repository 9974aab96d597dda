# host/acceldrive/tools/: CAN log inspector and drive flasher (issue 7).
# Tests live in tests/tools (run by pytest); the log benchmark prints the
# comparison against python-can + cantools (make bench).
.PHONY: bench-log
bench-log: setup
	@$(PY) tests/bench/bench_log.py --seconds 60
BENCH_TARGETS += bench-log
