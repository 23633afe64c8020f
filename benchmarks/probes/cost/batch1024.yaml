# The cost of parity by design: train.py's defaults with minibatches of 1024 (the default: 512).
# Run by: benchmarks/time_to_parity.py --configs default benchmarks/probes/cost/*.yaml --seeds 4 --stop-at done
# (the cost table in benchmarks/README.md).
sac:
  batch_size: 1024
