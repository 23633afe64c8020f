# Study §6.4.4: bootstrap, the PID drives the first 600 episodes, then the buffer is emptied and the SAC drives.
demonstrations: bootstrap
demonstration_episodes: 600
out_dir: runs/study/lfd_bootstrap
