# Study §6.3.2: which observations does the SAC need? The simpler task with the 'pitch_instead_of_position' observation (docs/task.md §4).
# Over train.py's defaults; python train.py --config configs/study/obs_pitch_instead_of_position.yaml --seeds 4
env:
  observation: pitch_instead_of_position
out_dir: runs/study/obs_pitch_instead_of_position
