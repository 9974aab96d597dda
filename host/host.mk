# host/: drive interface, function-based control framework, experiments (issue 5).
# Tests live in tests/host (pytest); `make bench` prints the host-cycle table.
.PHONY: bench-host host-tests
bench-host: setup
	@$(PY) tests/bench/bench_host.py --cycles 3000
BENCH_TARGETS += bench-host

host-tests: setup
	@$(PY) -m pytest tests/host

.PHONY: bench-experiments
bench-experiments: setup
	@$(PY) tests/bench/bench_experiments.py
BENCH_TARGETS += bench-experiments

# Start-up of the 10-DOF biped through the DriveInterface (held / free base) and the host's CPU cost
# against the simulator's MiniHost on the same law and rig.
.PHONY: bench-drive
bench-drive: setup $(BUILD_ALL)
	@$(PY) tests/bench/bench_drive_sim.py
BENCH_TARGETS += bench-drive
