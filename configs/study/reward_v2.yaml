# Study §6.3.1: the final reward, 40 exp(-d/20) per step closer (task-spec §3; it pays creeping: README "Rewards").
env:
  reward: v2
out_dir: runs/study/reward_v2
