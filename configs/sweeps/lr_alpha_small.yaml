# Search space of benchmarks/sweep_throughput.py: learning rate and temperature only (traced: no trial recompiles).
sac.learning_rate: {type: float, low: 1.0e-4, high: 1.0e-3, log: true}
sac.alpha: {type: float, low: 0.005, high: 0.1, log: true}
