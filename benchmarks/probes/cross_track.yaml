# Lever: what the SAC sees about the guidance line: train.py's default with the observation
# full_sin_cos_cross_track (full_sin_cos plus the measured offset from the start-to-waypoint line, in
# metres scaled as every length). benchmarks/time_to_parity.py --configs <this> --seeds 4.
env:
  observation: full_sin_cos_cross_track
