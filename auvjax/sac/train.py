"""Old name of `auvjax.sac.trainer`, kept only while `auvjax/training.py` and `auvjax/evaluation.py` import it."""

from auvjax.sac.trainer import IterationMetrics, Trainer, TrainerState, make_trainer

__all__ = ["IterationMetrics", "Trainer", "TrainerState", "make_trainer"]
