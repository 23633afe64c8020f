# Study §6.4.4: bootstrap with the softer PID (1000 N) driving the first 600 episodes.
demonstrations: bootstrap
demonstration_episodes: 600
demonstration_max_thrust: 1000.0
out_dir: runs/study/lfd_bootstrap_soft
