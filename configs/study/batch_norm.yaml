# Study §6.4.3: does batch normalisation in all three networks (eps 1e-5, scale 1, offset 0) help the SAC?
sac:
  batch_norm: true
out_dir: runs/study/batch_norm
