# The cost of parity by design: train.py's defaults with 128 x 128 hidden layers in every network (a quarter of the 256 x 256 hidden layer's multiply-adds).
# Run by: benchmarks/time_to_parity.py --configs default benchmarks/probes/cost/*.yaml --seeds 4 --stop-at done
# (the cost table in benchmarks/README.md).
sac:
  hidden_sizes: [128, 128]
