# Study §6.5: the harder task, waypoints with x, y in [-50, 50] (up to about 70 m away), where the study's SAC never matched the PID.
env:
  task: hard
out_dir: runs/study/hard_task
