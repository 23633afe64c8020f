# Study §6.3.1: the first reward, 200 x progress - 10 ||omega|| (docs/task.md §3), on the simpler task.
env:
  reward: v1
out_dir: runs/study/reward_v1
