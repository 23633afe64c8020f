"""auvjax: underwater vehicles, their classical controllers and a SAC, as pure JAX functions.

The top-level names (`auvjax.make_env`, `reset`, `step`, `baseline`, `run_episodes`, `summary`,
`train_config`, `train`, `load_vehicle`) are those of `auvjax.api` and `auvjax.vehicles`, imported on
first use, so that `import auvjax.dynamics` does not load the trainer.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {"make_env": "auvjax.api", "reset": "auvjax.api", "step": "auvjax.api", "baseline": "auvjax.api",
            "run_episodes": "auvjax.api", "summary": "auvjax.api", "train_config": "auvjax.api", "train": "auvjax.api",
            "load_vehicle": "auvjax.vehicles"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'auvjax' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
