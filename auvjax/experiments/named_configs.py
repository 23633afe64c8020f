"""The training configurations the benchmarks name (`benchmarks/time_to_parity.py --configs NAME`).

Each is a set of overrides of train.py's defaults, field for field (nested for sac, env): `before` is
the defaults before 256 envs, learning rate 1e-3, tau 0.02, layer-normalised critics and the stop when
done (the baseline the levers were measured against, whose names keep that meaning), and each lever is
`before` with one change. A YAML preset of train.py lays over one of them.
"""

from __future__ import annotations

from auvjax.config import TrainConfig, from_dict, merge_nested, read_yaml, to_dict

BEFORE = {"num_envs": 128, "stop_energy_ratio": None,
          "sac": {"learning_rate": 3e-4, "tau": 0.005, "critic_layer_norm": False}}
NAMED: dict[str, dict] = {
    "default": {},
    "before": BEFORE,
    "unscaled": merge_nested(BEFORE, {"env": {"observation": "full"}, "sac": {"input_length_scale": 1.0}}),
    "narrow": merge_nested(BEFORE, {"sac": {"hidden_sizes": (128, 128)}}),
    "layer_norm": merge_nested(BEFORE, {"sac": {"critic_layer_norm": True}}),
    "actor_average": merge_nested(BEFORE, {"sac": {"actor_average": 1e-3}}),
    "layer_norm_average": merge_nested(BEFORE, {"sac": {"critic_layer_norm": True, "actor_average": 1e-3}}),
    "previous": merge_nested(BEFORE, {"num_envs": 16, "env": {"observation": "full", "reward": "v2"},
                                      "sac": {"input_length_scale": 1.0, "batch_size": 256,
                                              "buffer_size": 1_000_000}}),
}


def named_config(name: str, base: str = "default") -> TrainConfig:
    """A named configuration (NAMED), or a YAML preset of train.py (a path) laid over the named `base`."""
    if name in NAMED:
        return from_dict(TrainConfig, merge_nested(to_dict(TrainConfig()), NAMED[name]), where=name)
    return from_dict(TrainConfig, merge_nested(to_dict(named_config(base)), read_yaml(name)), where=name)
