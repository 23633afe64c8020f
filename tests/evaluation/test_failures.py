"""Where and how an episode failed, from its path; the re-rolled test episodes equal the test's own."""

import numpy as np
import pytest

from auvjax import rollout
from auvjax.config import ConfigError, EnvConfig, EvalConfig
from auvjax.evaluation import failures, paired
from auvjax.evaluation.episodes import evaluate_policy, select_episode
from auvjax.policies.pid import PID_POLICY, env_pid_params
from auvjax.rollout import RolloutRecord
from auvjax.task.env import make_env_params

ENV = make_env_params(EnvConfig())  # the simple task: walls at |x|, |y| = 30 m, success radius 3 m


def _episode(path, waypoint, collision=False, timeout=False):
    """A hand-built single-episode record flying `path` (T, 3) [m] to `waypoint`, ending as said."""
    path, waypoint = np.asarray(path, np.float32), np.asarray(waypoint, np.float32)
    steps = path.shape[0]
    last = np.arange(steps) == steps - 1
    return RolloutRecord(
        position=path, euler=np.zeros((steps, 3), np.float32), command=np.zeros((steps, 6), np.float32),
        reward=np.zeros(steps, np.float32), terminated=last & collision, truncated=last & timeout,
        is_success=np.zeros(steps, bool), is_collision=last & collision, is_diverged=np.zeros(steps, bool),
        distance=np.linalg.norm(path - waypoint, axis=-1), valid=np.ones(steps, bool), leg=np.zeros(steps, np.int32),
        waypoint=waypoint, start_position=np.array([0.0, 0.0, -30.0], np.float32), waypoints=waypoint[None],
        num_legs=np.int32(1))


def test_classify__a_path_past_the_sphere_through_the_surface_is_a_surface_overshoot():
    z_max = float(ENV.z_max)
    waypoint = [10.0, 0.0, z_max - 2.0]  # 2 m below the surface: the 3 m sphere crosses it
    path = np.linspace([0.0, 0.0, -30.0], [10.0, 0.0, z_max - 6.0], 40)  # ends 4 m short of the waypoint
    path = np.concatenate([path, [[10.5, 0.0, z_max - 3.0], [11.0, 0.0, z_max + 0.2]]])
    row = failures.classify(_episode(path, waypoint, collision=True), ENV)
    assert (row["outcome"], row["class"], row["overshoot"]) == ("collision", "surface", True)
    assert row["closest_m"] == pytest.approx(np.hypot(0.5, 1.0), abs=1e-5) and row["closest_step"] == 41
    assert row["nearest_bound"] == "surface" and row["waypoint_surface_clearance_m"] == pytest.approx(2.0)
    assert row["start_distance_m"] == pytest.approx(np.linalg.norm(np.subtract(waypoint, [0.0, 0.0, -30.0])))
    assert row["final_speed_m_s"] == pytest.approx(np.hypot(0.5, 3.2) / float(ENV.control_dt), rel=1e-5)


def test_classify__walls_floor_and_timeouts_by_where_the_path_ends():
    wall = np.linspace([0.0, 0.0, -30.0], [30.5, 5.0, -30.0], 30)  # x beyond the 30 m wall, 20 m from the waypoint
    row = failures.classify(_episode(wall, [-10.0, 0.0, -30.0], collision=True), ENV)
    assert (row["class"], row["overshoot"]) == ("wall", False)
    floor = np.linspace([0.0, 0.0, -30.0], [0.0, 0.0, float(ENV.z_min) - 0.1], 30)
    assert failures.classify(_episode(floor, [0.0, 20.0, -30.0], collision=True), ENV)["class"] == "floor"
    near = np.linspace([0.0, 0.0, -30.0], [10.0, 4.0, -30.0], 50)  # 4 m from the waypoint at the time limit
    assert failures.classify(_episode(near, [10.0, 0.0, -30.0], timeout=True), ENV)["class"] == \
        "timeout near the sphere"
    orbit = np.concatenate([near, np.linspace([10.0, 4.0, -30.0], [10.0, 9.0, -30.0], 20)])  # came to 4 m, left
    row = failures.classify(_episode(orbit, [10.0, 0.0, -30.0], timeout=True), ENV)
    assert row["class"] == "timeout near the sphere" and row["final_distance_m"] == pytest.approx(9.0)
    assert failures.classify(_episode(near, [10.0, 20.0, -30.0], timeout=True), ENV)["class"] == \
        "timeout away from the sphere"
    counts = failures.class_counts([{"class": "wall", "overshoot": False}, {"class": "surface", "overshoot": True}])
    assert counts["wall"] == counts["surface"] == counts["overshoot"] == 1 and counts["floor"] == 0


@pytest.mark.slow
def test_rerun_episodes__give_the_test_s_own_records_of_the_chosen_episodes():
    env = make_env_params(EnvConfig(max_steps=30))
    params = env_pid_params(env)
    test = evaluate_policy(env, PID_POLICY, params, rollout.episode_keys(5, 10), 4)  # chunks 0-3, 4-7, 8-9 (padded)
    again = failures.rerun_episodes(env, PID_POLICY, params, 5, 10, 4, [9, 1, 6])
    assert sorted(again) == [1, 6, 9]
    for index, episode in again.items():
        expected = select_episode(test, index)
        np.testing.assert_array_equal(episode.position, expected.position)
        np.testing.assert_array_equal(episode.distance, expected.distance)
    with pytest.raises(ValueError, match="episode indices"):
        failures.rerun_episodes(env, PID_POLICY, params, 5, 10, 4, [10])


@pytest.mark.slow
def test_record_row__counts_a_records_failures_as_its_evaluations_episodes_csv_does(tmp_path):
    # Episodes of 40 steps: the PID reaches near waypoints and times out on far ones (mixed outcomes).
    config = EvalConfig(episodes=6, chunk=3, out_dir=str(tmp_path / "eval"), env=EnvConfig(max_steps=40))
    evaluation = paired.evaluate(config, progress=False)
    paired.write_evaluation(config, evaluation)
    row = failures.record_row("PID", evaluation.records["PID"])
    (written,) = failures.recorded_rows(config.out_dir)
    assert row["timeouts"] > 0 and row["failures"] == row["collisions"] + row["divergences"] + row["timeouts"]
    assert {k: v for k, v in row.items() if k not in ("mean_sum_u", "mean_steps")} == {
        k: v for k, v in written.items() if k not in ("mean_sum_u", "mean_steps")}
    assert row["mean_sum_u"] == pytest.approx(written["mean_sum_u"], rel=1e-6)
    assert row["mean_steps"] == written["mean_steps"] <= 40
    assert row["failure_low_pct"] <= 100 * row["failures"] / 6 <= row["failure_high_pct"]
    table = failures.row_table([row], ("extra", lambda r: "x")).splitlines()
    assert len(table) == 3 and table[0].endswith("| extra |") and table[2].endswith("| x |")
    with pytest.raises(ConfigError, match="no episodes of 'SAC'"):
        failures.recorded_rows(config.out_dir, ("SAC",))
