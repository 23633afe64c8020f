# Study §6.5: the harder task's long paths split into intermediate waypoints every 25 m ("reach 2 x 25 m instead of 50 m"): hard_task's SAC on its test episodes as missions.
# Tests hard_task's training (study.py trains it once for both); not a train.py config.
train_from: hard_task
evaluate:
  mission: decompose
  leg_length: 25.0
