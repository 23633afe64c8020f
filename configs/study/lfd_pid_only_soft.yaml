# Study §6.4.2.3: the PID drives every training episode, as the softer PID (1000 N: commands inside the SAC's range).
demonstrations: pid_only
demonstration_max_thrust: 1000.0
out_dir: runs/study/lfd_pid_only_soft
