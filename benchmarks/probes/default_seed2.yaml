# train.py's defaults with seed 2: time_to_parity.py on one seed alone (benchmarks/README.md)
seed: 2
