"""The SAC v1 networks: policy pi(s), soft Q(s, a) and soft value V(s), as pure init/apply.

Each net is an MLP with leaky-ReLU hidden layers and a linear output; every weight and bias
starts uniform in [-init_scale, init_scale] (docs/task.md §5). With `config.batch_norm` the
input of the net and every hidden pre-activation are batch-normalised (eps 1e-5, scale 1,
offset 0 at start; thesis §6.4.3, docs/task.md §5). Running statistics live in flax's `batch_stats`
collection, kept apart from the trainable params in `SacBatchStats`. With `config.critic_layer_norm`
the Q and V nets layer-normalise every hidden pre-activation (a learnt scale from 1 and offset from 0,
in `params`), the normalisation large-batch off-policy methods credit for stable critics (BRO,
SimBa); the policy net is left as it is.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import flax.linen as nn
import jax
import jax.numpy as jnp
from flax import struct

from auvjax.config import SacConfig
from auvjax.types import Array, Key

BATCH_NORM_EPSILON = 1e-5
BATCH_NORM_MOMENTUM = 0.99  # running average update rate; flax's default
LAYER_NORM_EPSILON = 1e-5


@struct.dataclass
class SacParams:
    """Trainable parameters of the SAC networks (flax `params` collections).

    v1: policy, q, value, target_value. v2 and v3: policy, q (the twin Q nets, stacked on a
    leading axis of 2), target_q (their Polyak averages); v3 also log_alpha. A field a variant
    does not use is an empty dict (no leaves).
    """

    policy: Any  # pi_theta: obs -> (mean, log_std) of the pre-tanh Gaussian
    q: Any  # Q_w: (obs, action) -> soft Q (v2, v3: two nets, leading axis 2)
    value: Any  # V_psi: obs -> soft state value (v1)
    target_value: Any  # V_psi': Polyak average of `value` (v1)
    target_q: Any = dataclasses.field(default_factory=dict)  # Polyak average of the twin `q` (v2, v3)
    log_alpha: Any = dataclasses.field(default_factory=dict)  # () learned log temperature (v3)


@struct.dataclass
class SacBatchStats:
    """Batch-norm running statistics per network; empty dicts when batch norm is off."""

    policy: Any
    q: Any  # v2, v3: the twin nets' statistics, leading axis 2
    value: Any
    target_value: Any  # Polyak average of `value`'s statistics, like its params
    target_q: Any = dataclasses.field(default_factory=dict)  # v2, v3: Polyak average of `q`'s statistics


def symmetric_uniform(scale: float) -> Callable:
    """Initialiser drawing uniformly from [-scale, scale] (flax's `uniform` is [0, scale))."""

    def init(key: Key, shape: tuple[int, ...], dtype: Any = jnp.float32) -> Array:
        return jax.random.uniform(key, shape, dtype, -scale, scale)

    return init


class Mlp(nn.Module):
    """Leaky-ReLU MLP with a linear output, optional batch normalisation and optional layer normalisation."""

    hidden_sizes: tuple[int, ...]
    output_size: int
    leaky_relu_slope: float
    init_scale: float
    batch_norm: bool
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x: Array, is_training: bool) -> Array:
        init = symmetric_uniform(self.init_scale)

        def normalise(h: Array, name: str) -> Array:
            if not self.batch_norm:
                return h
            return nn.BatchNorm(
                use_running_average=not is_training,
                momentum=BATCH_NORM_MOMENTUM,
                epsilon=BATCH_NORM_EPSILON,
                name=name,
            )(h)

        # Normalising the input too matters here: observation channels span metres to radians.
        x = normalise(x, "input_norm")
        for i, width in enumerate(self.hidden_sizes):
            x = nn.Dense(width, kernel_init=init, bias_init=init, name=f"hidden_{i}")(x)
            x = normalise(x, f"hidden_norm_{i}")
            if self.layer_norm:
                x = nn.LayerNorm(epsilon=LAYER_NORM_EPSILON, name=f"hidden_layer_norm_{i}")(x)
            x = nn.leaky_relu(x, self.leaky_relu_slope)
        return nn.Dense(self.output_size, kernel_init=init, bias_init=init, name="output")(x)


@dataclasses.dataclass(frozen=True)
class SacNetworks:
    """Pure functions of the three SAC nets; sizes are closed over (not a pytree).

    Every apply takes `(params, batch_stats, inputs..., is_training)` and returns
    `(output, batch_stats)`. `is_training` is a static bool: True normalises with the batch's
    statistics and returns updated running averages; False uses the running averages and
    returns `batch_stats` unchanged.
    """

    obs_dim: int
    action_dim: int
    batch_norm: bool
    num_q: int  # 1 (v1) or 2 (v2, v3: twin Q nets, params stacked on a leading axis)
    log_std_min: float  # clamp of the policy's log std, applied when sampling
    log_std_max: float
    policy_module: Mlp
    q_module: Mlp
    value_module: Mlp
    input_scale: tuple[float, ...] | None = None  # (obs_dim,) factor on the observation before every net; None: 1

    def _scaled(self, obs: Array) -> Array:
        return obs if self.input_scale is None else obs * jnp.asarray(self.input_scale, obs.dtype)

    def policy_apply(
        self, params: Any, batch_stats: Any, obs: Array, is_training: bool
    ) -> tuple[tuple[Array, Array], Any]:
        """(mean, log_std) of the pre-tanh Gaussian, each (..., action_dim); log_std unclamped."""
        out, batch_stats = self._apply(self.policy_module, params, batch_stats, self._scaled(obs), is_training)
        mean, log_std = jnp.split(out, 2, axis=-1)
        return (mean, log_std), batch_stats

    def q_apply(self, params: Any, batch_stats: Any, obs: Array, action: Array, is_training: bool) -> tuple[Array, Any]:
        """Soft Q(s, a): obs (..., obs_dim), action (..., action_dim) in [-1, 1] -> (...)."""
        inputs = jnp.concatenate([self._scaled(obs), action], axis=-1)
        out, batch_stats = self._apply(self.q_module, params, batch_stats, inputs, is_training)
        return out[..., 0], batch_stats

    def twin_q_apply(self, params: Any, batch_stats: Any, obs: Array, action: Array,
                     is_training: bool) -> tuple[Array, Any]:
        """Both soft Qs of v2/v3, (2, ...): params and statistics stacked on a leading axis of 2."""
        apply = lambda p, b: self.q_apply(p, b, obs, action, is_training)
        return jax.vmap(apply)(params, batch_stats)

    def value_apply(self, params: Any, batch_stats: Any, obs: Array, is_training: bool) -> tuple[Array, Any]:
        """Soft state value V(s): obs (..., obs_dim) -> (...)."""
        out, batch_stats = self._apply(self.value_module, params, batch_stats, self._scaled(obs), is_training)
        return out[..., 0], batch_stats

    def _apply(self, module: Mlp, params: Any, batch_stats: Any, inputs: Array, is_training: bool) -> tuple[Array, Any]:
        if not self.batch_norm:
            return module.apply({"params": params}, inputs, is_training), batch_stats  # type: ignore[return-value]
        variables = {"params": params, "batch_stats": batch_stats}
        if not is_training:
            return module.apply(variables, inputs, False), batch_stats  # type: ignore[return-value]
        out, updates = module.apply(variables, inputs, True, mutable=["batch_stats"])
        return out, updates["batch_stats"]


def make_networks(config: SacConfig, obs_dim: int, action_dim: int,
                  input_scale: tuple[float, ...] | None = None) -> SacNetworks:
    """Build the policy (2 * action_dim outputs), Q and V networks described by `config` (v2, v3: twin Q, no V).

    `input_scale` (obs_dim,) multiplies the observation before every net (the trainer's:
    `observations.input_scale`, from config.input_length_scale); None leaves it as it is.
    """
    if obs_dim < 1 or action_dim < 1:
        raise ValueError(f"obs_dim and action_dim must be >= 1, got {obs_dim} and {action_dim}")
    if input_scale is not None and len(input_scale) != obs_dim:
        raise ValueError(f"input_scale has {len(input_scale)} entries, the observation {obs_dim}")

    def mlp(output_size: int, layer_norm: bool = False) -> Mlp:
        return Mlp(
            hidden_sizes=tuple(config.hidden_sizes),
            output_size=output_size,
            leaky_relu_slope=config.leaky_relu_slope,
            init_scale=config.init_scale,
            batch_norm=config.batch_norm,
            layer_norm=layer_norm,
        )

    return SacNetworks(
        obs_dim=obs_dim,
        action_dim=action_dim,
        batch_norm=config.batch_norm,
        num_q=1 if config.algorithm == "v1" else 2,
        log_std_min=config.log_std_min,
        log_std_max=config.log_std_max,
        policy_module=mlp(2 * action_dim),
        q_module=mlp(1, config.critic_layer_norm),
        value_module=mlp(1, config.critic_layer_norm),
        input_scale=None if input_scale is None else tuple(float(v) for v in input_scale),
    )


def init_variables(key: Key, networks: SacNetworks) -> tuple[SacParams, SacBatchStats]:
    """Initial params and batch-norm statistics; every target net is an exact copy of its net.

    v1 draws its keys as it always has (policy, Q, V); v2/v3 split Q's key in two for the twins.
    """
    key_policy, key_q, key_value = jax.random.split(key, 3)
    obs = jnp.zeros((1, networks.obs_dim), jnp.float32)
    action = jnp.zeros((1, networks.action_dim), jnp.float32)
    policy = networks.policy_module.init(key_policy, obs, False)
    q_init = lambda k: networks.q_module.init(k, jnp.concatenate([obs, action], axis=-1), False)
    if networks.num_q == 2:
        q = jax.vmap(q_init)(jax.random.split(key_q))
        params = SacParams(policy=policy["params"], q=q["params"], value={}, target_value={}, target_q=q["params"])
        stats = SacBatchStats(policy=policy.get("batch_stats", {}), q=q.get("batch_stats", {}), value={},
                              target_value={}, target_q=q.get("batch_stats", {}))
        return params, stats
    q = q_init(key_q)
    value = networks.value_module.init(key_value, obs, False)
    params = SacParams(policy=policy["params"], q=q["params"], value=value["params"], target_value=value["params"])
    stats = SacBatchStats(
        policy=policy.get("batch_stats", {}),
        q=q.get("batch_stats", {}),
        value=value.get("batch_stats", {}),
        target_value=value.get("batch_stats", {}),
    )
    return params, stats


def init_params(key: Key, networks: SacNetworks) -> SacParams:
    """Initial trainable params of all four networks (see `init_variables`)."""
    return init_variables(key, networks)[0]
