# Study §3.2.3.3 (a variant it names as future work, docs/task.md §8): SAC v3, v2 with the temperature learned towards entropy -6 (Haarnoja et al. 2018b).
sac:
  algorithm: v3
  target_entropy: -6.0
out_dir: runs/study/sac_v3
