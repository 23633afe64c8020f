# Study §6.3.1: the final reward, 40 exp(-d/20) per step closer (docs/task.md §3; it pays creeping: docs/rewards.md).
env:
  reward: v2
out_dir: runs/study/reward_v2
