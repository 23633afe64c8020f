"""auvjax.training.validation: held-out episode keys, per-seed scores, the best-model rule, bootstrap intervals."""

import jax
import numpy as np
import pytest

from auvjax import metrics, rollout
from auvjax.config import EnvConfig, PidConfig, SacConfig
from auvjax.evaluation import selection
from auvjax.policies.pid import PID_POLICY, make_pid_params
from auvjax.sac.actor import make_sac_actor_params, make_sac_policy
from auvjax.sac.networks import init_variables, make_networks
from auvjax.task.env import make_env_params
from auvjax.training import validation

SHORT_ENV = EnvConfig(max_steps=30)


def key_set(keys):
    return {tuple(row) for row in np.asarray(jax.random.key_data(keys)).tolist()}


def test_validation_keys__never_equal_a_test_key_and_do_not_depend_on_the_count():
    held_out = key_set(validation.validation_keys(500))
    assert len(held_out) == 500
    for seed in (0, 1):
        assert not held_out & key_set(rollout.episode_keys(seed, 10_000)), seed
    assert key_set(validation.validation_keys(500, seed=1)) != held_out
    first = jax.random.key_data(validation.validation_keys(3))
    np.testing.assert_array_equal(first, jax.random.key_data(validation.validation_keys(500))[:3])
    np.testing.assert_array_equal(first[0], jax.random.key_data(jax.random.fold_in(jax.random.key(0), 2**32 - 1)))


@pytest.mark.slow
def test_validation_keys__give_other_waypoints_than_the_test_episodes():
    # the text box's continuous draws: two episodes share a waypoint only if they share the draw (the code box's
    # integer grid of 40,672 points lets independent draws coincide)
    env_params = make_env_params(EnvConfig(max_steps=30, waypoint_box="text"))
    pid = make_pid_params(PidConfig(), env_params.vehicle, env_params.control_dt)
    start = jax.jit(rollout.rollout_batch, static_argnums=(1, 4))
    test = np.asarray(start(env_params, PID_POLICY, pid, rollout.episode_keys(0, 500), 1).waypoint)
    held_out = np.asarray(start(env_params, PID_POLICY, pid, validation.validation_keys(200), 1).waypoint)
    assert np.unique(held_out, axis=0).shape[0] == 200
    distances = np.linalg.norm(held_out[:, None] - test[None], axis=-1)
    assert distances.min() > 1e-3  # [m]: no validation waypoint is a test waypoint


@pytest.mark.slow
def test_validate_policy__per_seed_stats_equal_the_metrics_of_each_seed_alone():
    env_params = make_env_params(SHORT_ENV)
    networks = make_networks(SacConfig(hidden_sizes=(8, 8)), env_params.obs_dim, env_params.num_thrusters)
    params, stats = jax.vmap(lambda key: init_variables(key, networks))(jax.random.split(jax.random.key(3), 2))
    keys = validation.validation_keys(4)
    rows = validation.stats_rows(jax.jit(validation.make_sac_validate(env_params, networks, keys))(params, stats))
    assert len(rows) == 2 and rows[0]["mean_sum_u"] != rows[1]["mean_sum_u"]
    for s in range(2):
        one = jax.tree.map(lambda leaf, s=s: leaf[s], (params, stats))
        actor = make_sac_actor_params(*one, env_params.max_command_rad_s, deterministic=True)
        record = rollout.rollout_batch(env_params, make_sac_policy(networks), actor, keys, 30)
        table = metrics.summary(record)
        for name in ("success", "collision", "diverged", "timeout"):
            assert rows[s][name] == pytest.approx(table[f"{name} rate (%)"]), name
        assert rows[s]["mean_steps"] == pytest.approx(table["mean steps"])
        outcomes = jax.device_get(metrics.episode_outcomes(record))
        for name, column in selection.FAILURE_KINDS.items():
            assert rows[s][column] == int(np.sum(outcomes[name])), column
        assert rows[s]["failures"] == 4 - int(np.sum(outcomes["success"])) and rows[s]["episodes"] == 4
        assert rows[s]["mean_sum_u"] == pytest.approx(1e5 * table["mean sum ||u|| (1e5 rad/s)"], abs=1e-3)


def test_best_model__most_successes_then_least_sum_u_then_earliest():
    row = lambda model, success, sum_u: {"model": model, "member": 1, "seed": 3, "success": success,
                                         "mean_sum_u": sum_u}
    rows = [row(100, 90.0, 1.0e5), row(200, 97.5, 1.6e5), row(300, 97.5, 1.4e5), row(400, 95.0, 0.9e5),
            row(500, 97.5, 1.4e5)]
    assert selection.best_model(rows)["model"] == 300  # 200/300/500 tie on success; 300 and 500 on sum ||u||
    assert selection.best_model(rows[:2])["model"] == 200
    assert selection.best_model([rows[0], rows[3]])["model"] == 400
    with pytest.raises(ValueError, match="one member"):
        selection.best_model(rows + [{**rows[0], "member": 2}])
    with pytest.raises(ValueError, match="at least one"):
        selection.best_model([])


def test_bootstrap_interval__constant_values_give_a_zero_width_interval():
    assert selection.bootstrap_interval([2.5, 2.5, 2.5, 2.5]) == (2.5, 2.5, 2.5)
    assert selection.bootstrap_interval([7.0]) == (7.0, 7.0, 7.0)


def test_bootstrap_interval__matches_the_binomial_percentiles_of_a_known_sample():
    # Resample means of [0, 0, 0, 0, 1] are k / 5 with k ~ Binomial(5, 0.2): P(k = 0) = 0.33 > 2.5 %, so the
    # low bound is 0; P(k <= 2) = 0.942 < 97.5 % <= P(k <= 3) = 0.993, so the high bound is 3 / 5.
    mean, low, high = selection.bootstrap_interval([0.0, 0.0, 0.0, 0.0, 1.0], num_resamples=10_000, seed=1)
    assert (mean, low, high) == (pytest.approx(0.2), 0.0, pytest.approx(0.6))
    values = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0])
    mean, low, high = selection.bootstrap_interval(values, confidence=0.9, num_resamples=2000, seed=7)
    draws = values[np.random.default_rng(7).integers(0, 6, size=(2000, 6))].mean(axis=1)
    assert low < mean < high and mean == pytest.approx(values.mean())
    assert (low, high) == pytest.approx(tuple(np.percentile(draws, [5, 95])))
    assert selection.bootstrap_interval(values, seed=7) == selection.bootstrap_interval(values, seed=7)
    with pytest.raises(ValueError, match="finite"):
        selection.bootstrap_interval([1.0, float("nan")])


def test_clopper_pearson__matches_the_closed_forms_and_a_table_value():
    for n in (1, 200, 2000):  # 0 of n: the upper end solves (1 - p)^n = alpha / 2; n of n mirrors it
        assert selection.clopper_pearson(0, n) == (0.0, pytest.approx(1.0 - 0.025 ** (1.0 / n), rel=1e-9))
        assert selection.clopper_pearson(n, n) == (pytest.approx(0.025 ** (1.0 / n), rel=1e-9), 1.0)
    assert selection.clopper_pearson(0, 2000, confidence=0.9)[1] == pytest.approx(1.0 - 0.05 ** (1 / 2000))
    # 1 of 10 at 95 %: [0.0025, 0.4450] (Clopper and Pearson's charts; e.g. the binom.test of R)
    assert selection.clopper_pearson(1, 10) == (pytest.approx(0.002529, abs=1e-6), pytest.approx(0.445016, abs=1e-6))
    low, high = selection.clopper_pearson(5, 500)
    assert low < 5 / 500 < high
    # The interval of k failures is one minus that of k successes (the beta quantiles are symmetric).
    mirror_low, mirror_high = selection.clopper_pearson(495, 500)
    assert (low, high) == pytest.approx((1 - mirror_high, 1 - mirror_low), rel=1e-9)
    with pytest.raises(ValueError, match="failures <= episodes"):
        selection.clopper_pearson(3, 2)


def test_failure_columns__count_each_kind_and_bound_the_rate():
    columns = selection.failure_columns({"success": 1993, "collision": 5, "diverged": 0, "timeout": 2}, 2000)
    assert {k: columns[k] for k in ("episodes", "failures", "collisions", "divergences", "timeouts")} == {
        "episodes": 2000, "failures": 7, "collisions": 5, "divergences": 0, "timeouts": 2}
    low, high = selection.clopper_pearson(7, 2000)
    assert columns["failure_low_pct"] == round(100 * low, 4) < 0.35
    assert columns["failure_high_pct"] == round(100 * high, 4) > 0.35
    assert selection.format_failures(columns) == "7 failures (collision 5, timeout 2) of 2000"
