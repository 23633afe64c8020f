# Search space for sweep.py: the SAC's learning rate and temperature, and the updates per vector step.
sac.learning_rate: {type: float, low: 1.0e-4, high: 1.0e-3, log: true}
sac.alpha: {type: float, low: 0.005, high: 0.1, log: true}
updates_per_iteration: {type: int, low: 2, high: 8}
