"""Paired tests of controllers: the controllers a run folder holds (`controllers`: the PID, a run's
SAC), the paired test episodes and their table (`episodes`), the best-model rule and bootstrap
intervals (`selection`), figures (`plots`) and episode animations (`animation`), and `evaluate.py`'s
job (`paired`: records, then the files that hold them)."""
