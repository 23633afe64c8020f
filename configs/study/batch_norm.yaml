# Study §6.4.3: does batch normalisation in all three networks (eps 1e-5, scale 1, offset 0) help the SAC?
sac:
  batch_norm: true
  critic_layer_norm: false   # batch normalisation instead of the default's layer norm, not on top of it
out_dir: runs/study/batch_norm
