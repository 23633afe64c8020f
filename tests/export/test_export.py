"""export.py and auvjax.export.to_onnx: the ONNX actor under onnxruntime against the JAX actor, its JSON, bad input.

A run folder here is `auvjax.export.random_run.make_run` (the cheapest one evaluate.py reads:
random weights, and with batch norm running statistics of the recorded observations, as models 4
and 8; model 4 member 0's best, model 8 member 1's) and the reference is its `evaluate_commands`
(evaluate.py's SAC, vmapped). Tolerance: |u_onnx - u_jax| <= 1e-5 x max_command_rad_s on every entry
(`export_check.TOLERANCE`): the normalised actions in [-1, 1] agree to 1e-5. An elementwise ratio
is not the measure near u = 0, where float32 rounding of the pre-tanh mean (in either program)
does not shrink with u; 2.4 mrad/s is a thousandth of the smallest actuator noise the task draws.
"""

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import onnx
import pytest

from auvjax import metrics, rollout, vehicles
from auvjax.config import ConfigError, EnvConfig, EvalConfig, SacConfig
from auvjax.evaluation import controllers
from auvjax.export import check, to_onnx
from auvjax.export.random_run import ENV, evaluate_commands, make_run
from auvjax.files import checkpoints
from auvjax.gym import make_env_config, observation_space
from auvjax.task import env as env_lib
from auvjax.task import observations
from auvjax.task.env import make_env_params
from auvjax.task.observations import Sensors

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def recorded():
    """1000 observations the PID met in real episodes of ENV (4 envs, 1000 steps with auto-reset, every 4th)."""
    return check.baseline_observations(make_env_params(ENV), jax.random.key(7), 4, 1000, every=4)


@pytest.fixture(scope="module")
def default_run(tmp_path_factory, recorded):
    out = tmp_path_factory.mktemp("export") / "run"
    return make_run(out, SacConfig(hidden_sizes=(16, 16), batch_norm=True), recorded)


def test_recorded_observations__come_from_real_episodes(recorded):
    env_params = make_env_params(ENV)
    assert recorded.shape == (1000, env_params.obs_dim) and recorded.dtype == np.float32
    assert np.all(np.isfinite(recorded))
    # Episodes of at most 200 steps over 1000: every env was reset; positions spread over metres.
    position = recorded[:, :3]
    assert np.ptp(position[:, 2]) > 5.0 and np.all(np.std(recorded, axis=0) > 0)
    # The first vector of env 0 is its reset's observation (scan over steps, then envs: row 0).
    key_reset = jax.random.split(jax.random.split(jax.random.key(7))[0], 4)[0]
    first, _ = jax.jit(env_lib.reset)(key_reset, env_params)
    np.testing.assert_array_equal(recorded[0], np.asarray(first.vector))


@pytest.mark.parametrize("hidden_sizes, batch_norm, algorithm", [
    ((), False, "v1"), ((), True, "v1"), ((16,), False, "v1"), ((16,), True, "v1"),
    ((24, 24, 24), False, "v1"), ((24, 24, 24), True, "v1"), ((16, 16), True, "v3")])
def test_export__onnxruntime_matches_the_jax_actor_on_recorded_observations(tmp_path, recorded, hidden_sizes,
                                                                            batch_norm, algorithm):
    run = tmp_path / "run"
    make_run(run, SacConfig(hidden_sizes=hidden_sizes, batch_norm=batch_norm, algorithm=algorithm), recorded)
    model, onnx_path, _ = to_onnx.export_actor(f"{run}:8", 1, str(tmp_path / "actor.onnx"))
    session = check.make_session(onnx_path)
    ours = check.onnx_commands(session, recorded)
    reference = evaluate_commands(f"{run}:8", 1, recorded)
    errors = check.command_errors(ours, reference, ENV.max_command_rad_s)
    assert errors["full_scale"] <= check.TOLERANCE, errors
    # A comparison that means something: commands spread over tens of rad/s, some past half the limit.
    assert np.std(reference) > 20.0 and np.max(np.abs(reference)) > 120.0
    # export.py's reference (a batched call of the same `sac_policy_action`) is another XLA program: it
    # differs from evaluate.py's vmapped one by float32 rounding, of the size the tolerance allows ONNX.
    own = check.command_errors(check.jax_commands(model, recorded), reference, ENV.max_command_rad_s)
    assert own["full_scale"] <= check.TOLERANCE, own


def test_export__an_ensemble_is_one_graph_sending_the_mean_of_its_members_commands(tmp_path, default_run, recorded):
    run = default_run.out_dir
    models, onnx_path, json_path = to_onnx.export_ensemble(f"{run}:8")
    assert onnx_path == os.path.join(run, "export", "ensemble_models_8_8.onnx")
    ours = check.onnx_commands(check.make_session(onnx_path), recorded)
    reference = evaluate_commands(f"{run}:8", 0, recorded, ensemble=True)  # evaluate.py --ensemble's controller
    errors = check.command_errors(ours, reference, ENV.max_command_rad_s)
    assert errors["full_scale"] <= check.TOLERANCE, errors
    members = [evaluate_commands(f"{run}:8", member, recorded) for member in (0, 1)]
    assert check.command_errors(members[0], members[1], ENV.max_command_rad_s)["full_scale"] > 0.01  # two actors
    np.testing.assert_allclose(ours, (members[0] + members[1]) / 2, atol=check.TOLERANCE * ENV.max_command_rad_s)
    own = check.command_errors(check.jax_commands(models, recorded), reference, ENV.max_command_rad_s)
    assert own["full_scale"] <= check.TOLERANCE, own
    contract = json.loads(Path(json_path).read_text())
    assert contract["ensemble"]["members"] == 2 and [m["model"] for m in contract["source"]["members"]] == [8, 8]
    assert [m["seed_index"] for m in contract["source"]["members"]] == [0, 1]
    graph = onnx.load(onnx_path).graph
    assert [node.op_type for node in graph.node][-1] == "Mean" and len(graph.output) == 1


def test_export__an_eight_thruster_actor_of_the_bluerov2_heavy_matches_too(tmp_path):
    """The BlueROV2 Heavy's actor: 8 commands, its limit and thrusters in the contract, ONNX = JAX."""
    env = EnvConfig(vehicle="bluerov2_heavy", max_steps=200, success_radius=0.5, max_command_rad_s=370.0,
                    current_speed_max=0.3, substeps=5)
    obs = check.baseline_observations(make_env_params(env), jax.random.key(3), 4, 400, every=4)
    run = tmp_path / "run"
    make_run(run, SacConfig(hidden_sizes=(16, 16), input_length_scale=5.0), obs, env=env)
    _, onnx_path, json_path = to_onnx.export_actor(f"{run}:8", 0, str(tmp_path / "actor.onnx"))
    contract = json.loads(Path(json_path).read_text())
    reference = evaluate_commands(f"{run}:8", 0, obs, env)
    assert reference.shape == (400, 8) and np.max(np.abs(reference)) > 100.0
    ours = check.onnx_commands(check.make_session(onnx_path), obs)
    assert check.command_errors(ours, reference, 370.0)["full_scale"] <= check.TOLERANCE
    output = contract["output"]
    assert output["shape"] == ["batch", 8] and len(output["thrusters"]) == 8 and output["vehicle"] == "bluerov2_heavy"
    assert output["thruster_limit_rad_s"] == pytest.approx(372.19, abs=0.01)
    assert [entry["name"] for entry in contract["input"]["entries"]][-8:] == [f"prev_action.thruster_{i}"
                                                                               for i in range(8)]


def test_export__a_fin_vehicles_actor_names_its_rudder_stern_planes_and_propeller(tmp_path, load_script, capsys):
    """The REMUS 100's actor: three commands, fractions of full scales read from its file, ONNX = JAX; export.py's
    check flies its autopilot for the baseline half."""
    env = make_env_config(None, {"vehicle": "remus100", "max_steps": 200})  # its file's defaults: action scale 1
    obs = check.baseline_observations(make_env_params(env), jax.random.key(3), 4, 400, every=4)
    run = tmp_path / "run"
    make_run(run, SacConfig(hidden_sizes=(16, 16), batch_norm=True, input_length_scale=50.0), obs, env=env)
    _, onnx_path, json_path = to_onnx.export_actor(f"{run}:8", 0, str(tmp_path / "actor.onnx"))
    assert [o.name for o in onnx.load(onnx_path).graph.output] == ["actuator_command"]
    reference = evaluate_commands(f"{run}:8", 0, obs, env)
    assert reference.shape == (400, 3) and np.std(reference) > 0.2 and np.max(np.abs(reference)) > 0.5
    ours = check.onnx_commands(check.make_session(onnx_path), obs)
    assert check.command_errors(ours, reference, 1.0)["full_scale"] <= check.TOLERANCE
    contract = json.loads(Path(json_path).read_text())
    output, fins = contract["output"], vehicles.load("remus100")["fins"]
    assert output["name"] == "actuator_command" and output["shape"] == ["batch", 3]
    assert output["unit"] == "fraction of full scale" and output["command_limit"] == output["max_command_rad_s"] == 1.0
    assert [(a["name"], a["unit"], a["full_scale"], a["full_scale_readable"]) for a in output["actuators"]] == [
        ("rudder", "rad", fins["rudder_max"]["value"], "15 deg"),
        ("stern_planes", "rad", fins["stern_max"]["value"], "15 deg"),
        ("propeller", "rad/s", fins["propeller_max"]["value"], "1525 rpm")]
    assert all(a["sign"].startswith("positive") for a in output["actuators"]) and "thrusters" not in output
    assert [e["name"] for e in contract["input"]["entries"]][-3:] == [
        "prev_action.rudder", "prev_action.stern_planes", "prev_action.propeller"]
    assert "clipped to command_limit" in contract["control"]["note"]
    code = load_script("export.py").main(["--model", f"{run}:8", "--out", str(tmp_path / "cli.onnx"),
                                          "--check-observations", "200", "--timing-calls", "20"])
    out = capsys.readouterr().out
    assert code == 0 and re.search(r"fraction of full scale = [0-9.e+-]+ of max_command_rad_s 1 \(ok", out), out


def test_export__a_small_change_of_the_graph_exceeds_the_tolerance(tmp_path, default_run, recorded):
    """The check resolves a gain error of 2e-5 (the output's Mul constant), so it is no check that cannot fail."""
    model = controllers.load_sac_model(f"{default_run.out_dir}:8", 1)
    proto = to_onnx.actor_graph(model)
    constant = next(t for t in proto.graph.initializer if t.name == "max_command_rad_s")
    constant.CopyFrom(onnx.numpy_helper.from_array(np.float32(240.0 * (1 + 2e-5)), "max_command_rad_s"))
    path = tmp_path / "tampered.onnx"
    path.write_bytes(proto.SerializeToString())
    errors = check.command_errors(check.onnx_commands(check.make_session(str(path)), recorded),
                                         check.jax_commands(model, recorded), 240.0)
    assert errors["full_scale"] > check.TOLERANCE


def test_export__the_file_is_valid_onnx_with_a_dynamic_batch(tmp_path, default_run, recorded):
    _, onnx_path, json_path = to_onnx.export_actor(default_run.out_dir, 0, str(tmp_path / "sub" / "actor.onnx"))
    proto = onnx.load(onnx_path)
    onnx.checker.check_model(proto, full_check=True)
    assert [i.name for i in proto.graph.input] == ["observation"]
    assert [o.name for o in proto.graph.output] == ["thruster_command"]
    assert proto.opset_import[0].version == to_onnx.OPSET
    assert [node.op_type for node in proto.graph.node] == [  # (16, 16) with batch norm, flax's order of its ops
        "Mul", *["Sub", "Mul", "Add"], *2 * ["Gemm", "Sub", "Mul", "Add", "LeakyRelu"], "Gemm", "Tanh", "Mul"]
    session = check.make_session(onnx_path)
    for batch in (1, 7):
        assert check.onnx_commands(session, recorded[:batch]).shape == (batch, 6)
    assert json_path == str(tmp_path / "sub" / "actor.json") and os.path.isfile(json_path)
    assert not [name for name in os.listdir(tmp_path / "sub") if name not in ("actor.onnx", "actor.json")]


def test_export__best_model_per_member_and_the_default_out(default_run):
    for member, best in ((0, 4), (1, 8)):
        model, onnx_path, json_path = to_onnx.export_actor(default_run.out_dir, member)
        assert model.source["model"] == best and model.source["seed_index"] == member
        assert onnx_path == os.path.join(default_run.out_dir, "export", f"model_{best}_member_{member}.onnx")
        written = json.loads(open(json_path).read())["source"]
        assert written["model"] == best and written["seed"] == member and "best validation" in written["selected_by"]


@pytest.mark.parametrize("variant", ["full_sin_cos", "full", "distance_only", "no_prev_action"])
def test_sidecar__describes_the_envs_observation(tmp_path, variant):
    env = dataclasses.replace(ENV, observation=variant)
    run = tmp_path / "run"
    make_run(run, SacConfig(hidden_sizes=(8,), input_length_scale=5.0), env=env)  # no batch norm: no observations
    _, _, json_path = to_onnx.export_actor(f"{run}:4", 0, str(tmp_path / "a.onnx"))
    contract = json.loads(open(json_path).read())
    env_params = make_env_params(env)
    entries = contract["input"]["entries"]
    assert contract["input"]["observation"] == variant
    space = observation_space(env, env_params.vehicle)
    assert contract["input"]["obs_dim"] == env_params.obs_dim == len(entries) == space.shape[0]
    assert [e["index"] for e in entries] == list(range(len(entries)))
    assert len({e["name"] for e in entries}) == len(entries)
    lengths = {e["name"] for e in entries if e["unit"] == "m"}
    assert all(e["scale_in_graph"] == (0.2 if e["name"] in lengths else 1.0) for e in entries)
    assert contract["output"]["max_command_rad_s"] == 240.0 and len(contract["output"]["thrusters"]) == 6
    assert contract["output"]["thruster_limit_rad_s"] == pytest.approx(240.85, abs=0.01)
    assert contract["control"]["control_dt_s"] == 0.1 and contract["control"]["rate_hz"] == pytest.approx(10.0)
    assert contract["versions"]["onnxruntime"] and contract["versions"]["jax"]


@pytest.mark.parametrize("variant", observations.VARIANTS)
def test_sidecar__every_entry_name_says_which_value_it_is(variant):
    """Each name maps to a value computed here from the sensors, and the observation vector holds it there."""
    rng = np.random.default_rng(3)
    sensors = Sensors(position=jnp.asarray(rng.normal(0, 10, 3), jnp.float32),
                      euler=jnp.asarray(rng.uniform(-3, 3, 3), jnp.float32),
                      linear_velocity=jnp.asarray(rng.normal(0, 1, 3), jnp.float32),
                      angular_velocity=jnp.asarray(rng.normal(0, 1, 3), jnp.float32))
    waypoint = jnp.asarray(rng.normal(0, 10, 3), jnp.float32)
    prev = jnp.asarray(rng.uniform(-1, 1, 6), jnp.float32)
    start = jnp.asarray(rng.normal(0, 10, 3), jnp.float32)
    p, e, error = np.asarray(sensors.position), np.asarray(sensors.euler), np.asarray(waypoint - sensors.position)
    line = np.asarray(waypoint - start) / np.linalg.norm(np.asarray(waypoint - start))
    off_line = p - np.asarray(start) - np.dot(p - np.asarray(start), line) * line
    pitch_error, yaw_error = (np.asarray(v) for v in observations.pointing_errors(sensors.position, sensors.euler,
                                                                                  waypoint))
    expected = {"position.x": p[0], "position.y": p[1], "position.z": p[2], "euler.roll": e[0], "euler.pitch": e[1],
                "euler.yaw": e[2], "position_error.x": error[0], "position_error.y": error[1],
                "position_error.z": error[2], "distance.distance": np.linalg.norm(error),
                "pitch_error.pitch_error": pitch_error, "yaw_error.yaw_error": yaw_error,
                "cross_track.x": off_line[0], "cross_track.y": off_line[1], "cross_track.z": off_line[2]}
    for axis, name in enumerate(("roll", "pitch", "yaw")):
        expected[f"euler_sin_cos.sin_{name}"], expected[f"euler_sin_cos.cos_{name}"] = np.sin(e[axis]), np.cos(e[axis])
    for axis, name in enumerate("uvw"):
        expected[f"linear_velocity.{name}"] = np.asarray(sensors.linear_velocity)[axis]
    for axis, name in enumerate("pqr"):
        expected[f"angular_velocity.{name}"] = np.asarray(sensors.angular_velocity)[axis]
    for i in range(6):
        expected[f"prev_action.thruster_{i}"] = np.asarray(prev)[i]
    vector = np.asarray(observations.observation_vector(variant, sensors, waypoint, prev, start=start))
    names = observations.entry_names(variant, 6)
    assert len(names) == vector.shape[0] == observations.observation_size(variant, 6)
    np.testing.assert_allclose(vector, [expected[name] for name in names], rtol=1e-6, atol=1e-6)


def test_export__a_network_it_does_not_know_is_one_clear_error(default_run):
    model = controllers.load_sac_model(f"{default_run.out_dir}:4", 0)
    extra = {**model.params.policy, "hidden_9": model.params.policy["hidden_0"]}
    with pytest.raises(checkpoints.CheckpointError, match="cannot export .* layers"):
        to_onnx.actor_graph(dataclasses.replace(model, params=model.params.replace(policy=extra)))
    no_stats = dataclasses.replace(model, batch_stats=model.batch_stats.replace(policy={}))
    with pytest.raises(checkpoints.CheckpointError, match="batch-norm statistics"):
        to_onnx.actor_graph(no_stats)


def test_export__a_missing_package_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # `import onnxruntime` raises ImportError
    with pytest.raises(ConfigError, match=re.escape('pip install -e ".[export]"')):
        to_onnx.require("onnxruntime")


def run_cli(load_script, capsys, *argv):
    with pytest.raises(SystemExit) as exited:
        load_script("export.py").main(list(argv))
    err = capsys.readouterr().err
    return exited.value.code, err


@pytest.mark.parametrize("argv, message", [
    (["--model", "{missing}"], "does not exist"),
    (["--model", "{run}:99"], "has no model 99; available models: 4, 8"),
    (["--model", "{run}", "--member", "2"], "--member 2 is out of range"),
    (["--model", "{run}:4", "--out", "{tmp}/actor.txt"], "must name an .onnx file"),
    (["--model", "{run}:4", "--check-observations", "3"], "even number"),
])
def test_cli__bad_input_is_one_line_and_exit_2(load_script, capsys, tmp_path, default_run, argv, message):
    argv = [a.format(missing=tmp_path / "nowhere", run=default_run.out_dir, tmp=tmp_path) for a in argv]
    code, err = run_cli(load_script, capsys, *argv)
    assert code == 2 and err.startswith("error: ") and message in err and err.count("\n") == 1


def test_cli__exports_checks_and_times(load_script, capsys, default_run):
    code = load_script("export.py").main(["--model", default_run.out_dir, "--member", "1", "--check-observations",
                                          "200", "--timing-calls", "50"])
    out = capsys.readouterr().out
    assert code == 0
    assert f"exported model 8 of {default_run.out_dir} (member 1, seed 1" in out
    assert re.search(r"on 200 observations .* = [0-9.e+-]+ of max_command_rad_s 240 \(ok, tolerance 1e-05\)", out)
    median = float(re.search(r"median ([0-9.]+) us", out).group(1))
    assert 0 < median < 100_000  # below the 100 ms control period (measured: about 20 us)
    assert os.path.isfile(os.path.join(default_run.out_dir, "export", "model_8_member_1.onnx"))


def test_cli__exports_checks_and_times_an_ensemble(load_script, capsys, default_run, tmp_path):
    code = load_script("export.py").main(["--model", f"{default_run.out_dir}:4", "--ensemble", "--out",
                                          str(tmp_path / "both.onnx"), "--check-observations", "200",
                                          "--timing-calls", "20"])
    out = capsys.readouterr().out
    assert code == 0
    assert (f"exported an ensemble of model 4 (member 0, seed 0, 4 episodes); model 4 (member 1, seed 1, 4 episodes) "
            f"of {default_run.out_dir}") in out
    assert re.search(r"on 200 observations .* \(ok, tolerance 1e-05\)", out) and (tmp_path / "both.json").is_file()


def test_example__an_onnx_episode_flies_as_the_jax_actor_does(tmp_path, default_run):
    """examples/onnx_episode.py flies one episode: its outcome, steps and sum ||u|| are evaluate.py's rollout's."""
    _, onnx_path, _ = to_onnx.export_actor(f"{default_run.out_dir}:8", 1, str(tmp_path / "actor.onnx"))
    steps = 40
    done = subprocess.run([sys.executable, str(REPO / "examples" / "onnx_episode.py"), onnx_path, "--seed", "3",
                           "--max-steps", str(steps)], capture_output=True, text=True, timeout=600, cwd=REPO)
    assert done.returncode == 0, done.stderr
    found = re.search(r"outcome: (arrived|collision|diverged|timeout) after (\d+) steps .* sum \|\|u\|\| = "
                      r"([0-9.e+-]+) rad/s", done.stdout)
    assert found, done.stdout
    env = dataclasses.replace(ENV, max_steps=steps)
    env_params = make_env_params(env)
    sac, _ = controllers.load_sac_controller(EvalConfig(model=f"{default_run.out_dir}:8", member=1, env=env),
                                             env_params)
    record = rollout.rollout_batch(env_params, sac.policy, sac.params, rollout.episode_keys(3, 1), steps)
    outcomes = {name: bool(flag[0]) for name, flag in metrics.episode_outcomes(record).items()}
    names = {"success": "arrived", "collision": "collision", "diverged": "diverged", "timeout": "timeout"}
    assert names[next(name for name, flag in outcomes.items() if flag)] == found.group(1)
    assert int(found.group(2)) == int(metrics.episode_length(record)[0])
    sum_u = float(jnp.sum(jnp.where(record.valid, metrics.command_norm(record), 0.0)))
    assert float(found.group(3)) == pytest.approx(sum_u, rel=1e-4)
