# Probe e2 (e1 at 16 envs, batch 256): one seed, benchmarks/time_to_parity.py (benchmarks/README.md "Probes").
num_envs: 16
updates_per_iteration: 4
env:
  reward: potential
  potential_scale: 50.0
  shaping_gamma: 1.0
  energy_weight: 0.0
sac:
  batch_size: 256
