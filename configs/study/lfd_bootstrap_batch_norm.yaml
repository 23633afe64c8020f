# Study §6.4.3-6.4.4: bootstrap from the PID with batch normalisation in all networks.
demonstrations: bootstrap
demonstration_episodes: 600
sac:
  batch_norm: true
  critic_layer_norm: false   # batch normalisation instead of the default's layer norm, not on top of it
out_dir: runs/study/lfd_bootstrap_batch_norm
