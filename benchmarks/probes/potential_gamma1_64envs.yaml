# Probe e1 (shaping_gamma 1 at the previous defaults): one seed, benchmarks/time_to_parity.py (benchmarks/README.md "Probes").
num_envs: 64
updates_per_iteration: 4
env:
  reward: potential
  potential_scale: 50.0
  shaping_gamma: 1.0
  energy_weight: 0.0
sac:
  batch_size: 512
