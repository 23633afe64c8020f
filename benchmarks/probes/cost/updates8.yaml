# The cost of parity by design: train.py's defaults with 8 updates per vector step of 256 transitions (1 per 32 env steps; the default: 4, 1 per 64).
# Run by: benchmarks/time_to_parity.py --configs default benchmarks/probes/cost/*.yaml --seeds 4 --stop-at done
# (the cost table in benchmarks/README.md).
updates_per_iteration: 8
