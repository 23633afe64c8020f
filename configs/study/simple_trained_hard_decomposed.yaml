# Study §6.5: the range the learner handles: obs_full's SAC (trained on the simpler task) on the harder task's episodes, split into legs of at most 20 m.
# Tests obs_full's training (study.py trains it once for both); not a train.py config.
train_from: obs_full
evaluate:
  mission: decompose
  leg_length: 20.0
  env:
    task: hard
