# Study §3.2.3.3 (a variant it names as future work, docs/task.md §8): SAC v2, twin soft Q and no value network (Haarnoja et al. 2018b), on the simpler task.
sac:
  algorithm: v2
out_dir: runs/study/sac_v2
