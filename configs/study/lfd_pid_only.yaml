# Study §6.4.2: learning from demonstrations, the PID drives every training episode (full thrust, 1540 N).
demonstrations: pid_only
out_dir: runs/study/lfd_pid_only
