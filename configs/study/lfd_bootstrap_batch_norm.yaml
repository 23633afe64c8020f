# Study §6.4.3-6.4.4: bootstrap from the PID with batch normalisation in all networks.
demonstrations: bootstrap
demonstration_episodes: 600
sac:
  batch_norm: true
out_dir: runs/study/lfd_bootstrap_batch_norm
