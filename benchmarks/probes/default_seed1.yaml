# train.py's defaults with seed 1: time_to_parity.py on one seed alone (benchmarks/README.md)
seed: 1
