"""SAC v1 (Haarnoja et al., 2018) with a soft value network: networks, losses and one update step.

`distributions` holds the tanh-squashed Gaussian, `networks` the flax MLPs and `SacParams`,
`losses` the three named objectives and the Polyak average, `update` the jittable gradient
step over `SacState`, `actor` the trained actor as a `Policy` for the one rollout. Actions here
are normalised to [-1, 1]; the environment scales them. The trainer that feeds them the task's
transitions is `auvjax.learning.trainer`.
"""

from auvjax.sac.networks import SacBatchStats, SacNetworks, SacParams, init_params, make_networks
from auvjax.sac.update import (
    SacHyperparams,
    SacMetrics,
    SacState,
    default_hyperparams,
    init_sac_state,
    make_update,
    sac_policy_action,
)

__all__ = [
    "SacBatchStats",
    "SacHyperparams",
    "SacMetrics",
    "SacNetworks",
    "SacParams",
    "SacState",
    "default_hyperparams",
    "init_params",
    "init_sac_state",
    "make_networks",
    "make_update",
    "sac_policy_action",
]
