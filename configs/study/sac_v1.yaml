# Study §6.1.3.2: the study's learner, SAC v1 with a value network (Haarnoja et al. 2018a; docs/task.md §5), at train.py's defaults: the row the variants are measured against.
out_dir: runs/study/sac_v1
