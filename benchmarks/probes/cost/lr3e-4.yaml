# The cost of parity by design: train.py's defaults with Adam's learning rate at 3e-4 (the default: 1e-3).
# Run by: benchmarks/time_to_parity.py --configs default benchmarks/probes/cost/*.yaml --seeds 4 --stop-at done
# (the cost table in benchmarks/README.md).
sac:
  learning_rate: 3.0e-4
