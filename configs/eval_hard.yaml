# The harder task of the study (docs/task.md §2): waypoints x,y in [-50, 50] m, z in [-60, -1] m.
# Only the differences from the EvalConfig defaults (configs/eval.yaml) are listed.
out_dir: runs/eval_hard
env:
  task: hard
