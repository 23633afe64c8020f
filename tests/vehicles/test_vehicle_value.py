"""The `Vehicle` value: built once from a name or a path, every part of the file typed, carried by EnvParams."""

from __future__ import annotations

import dataclasses
import json

import chex
import jax
import numpy as np
import pytest

from auvjax import vehicles
from auvjax.cli import parse_config
from auvjax.config import EnvConfig, EvalConfig, TrainConfig, vehicle_pid_config
from auvjax.task import env as env_lib
from auvjax.vehicles import load_vehicle


def written(tmp_path, data, name="my.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data))
    return str(path)


THRUSTER_VEHICLES = tuple(name for name in vehicles.names() if "fins" not in vehicles.load(name))


@pytest.mark.parametrize("name", THRUSTER_VEHICLES)
def test_vehicle__its_parts_are_the_files_numbers(name):
    data, vehicle = vehicles.load(name), load_vehicle(name)
    thrusters = data["thrusters"]["value"]
    assert vehicle.name == name and vehicle.actuators.kind == "thrusters"
    assert vehicle.actuators.count == len(thrusters) == vehicle.physics.tam.shape[1]
    assert vehicle.actuators.positions == tuple(tuple(t["position"]) for t in thrusters)
    assert vehicle.actuators.command_limit == pytest.approx(
        np.sqrt(data["max_thrust"]["value"] / data["rotor_constant"]["value"]), rel=1e-12)
    assert float(vehicle.physics.max_propeller_command) == np.float32(vehicle.actuators.command_limit)
    assert list(vehicle.pid_gains.kp) == data["pid"]["kp"] and list(vehicle.pid_gains.kd) == data["pid"]["kd"]
    assert vehicle.task.start_position == tuple(data["task"]["start_position"])
    assert vehicle.task.half_width("hard") == data["task"]["half_width"]["hard"]
    assert vehicle.config_defaults.section("env") == data["config_defaults"]["env"]
    assert dict(vehicle.sources)["mass"] == data["mass"]["source"]
    assert (vehicle.power_curve is None) == ("power_curve_16V" not in data)
    numbers = vehicle.numbers()
    assert numbers == data
    numbers["mass"]["value"] = -1.0  # a fresh copy: the value is untouched
    assert vehicle.numbers() == data


def test_vehicle__a_fin_vehicle_has_three_commands_of_full_scale_fractions():
    """The REMUS 100: rudder, stern planes, propeller, each command a fraction of its limit; no PID, an autopilot."""
    data, vehicle = vehicles.load("remus100"), load_vehicle("remus100")
    fins = vehicle.actuators
    assert (fins.kind, fins.count, fins.command_limit, fins.names) == ("fins", 3, 1.0,
                                                                       ("rudder", "stern_planes", "propeller"))
    assert fins.full_scale == pytest.approx((np.radians(15), np.radians(15), 1525 * 2 * np.pi / 60))
    assert fins.time_constants == (data["fins"]["fin_time_constant"]["value"],) * 2 + (
        data["fins"]["propeller_time_constant"]["value"],)
    assert float(vehicle.physics.max_propeller_command) == 1.0 and vehicle.physics.fins is not None
    assert vehicle.pid_gains is None and dict(vehicle.autopilot_gains)["kp_theta"] == 5.0
    assert load_vehicle("rexrov2").physics.fins is None and load_vehicle("rexrov2").autopilot_gains is None


def test_vehicle__each_actuator_model_names_and_describes_its_own_commands():
    """Labels and the ONNX contract's output come from the model: a fin vehicle's from its file's full scales."""
    fins, thrusters = load_vehicle("remus100").actuators, load_vehicle("rexrov2").actuators
    assert fins.command_names == ("rudder", "stern_planes", "propeller")
    assert fins.command_labels.ticks == ("rudder", "stern planes", "propeller")
    assert thrusters.command_names == tuple(f"thruster_{i}" for i in range(6))
    assert (thrusters.command_labels.ticks, thrusters.command_labels.unit) == (tuple("012345"), "rad/s")
    contract = fins.output_contract("remus100", 1.0)
    assert contract[fins.command_labels.limit_key] == 1.0 and contract["unit"] == "fraction of full scale"
    fin_data = vehicles.load("remus100")["fins"]
    rows = contract["actuators"]
    assert [(row["name"], row["unit"]) for row in rows] == [("rudder", "rad"), ("stern_planes", "rad"),
                                                             ("propeller", "rad/s")]
    assert [row["full_scale"] for row in rows] == [fin_data[key]["value"]
                                                   for key in ("rudder_max", "stern_max", "propeller_max")]
    assert [row["full_scale_readable"] for row in rows] == ["15 deg", "15 deg", "1525 rpm"]
    assert "starboard" in rows[0]["sign"] and "nose down" in rows[1]["sign"]
    assert thrusters.output_contract("rexrov2", 240.0)[thrusters.command_labels.limit_key] == pytest.approx(240.85,
                                                                                                           abs=0.01)


def test_vehicle__a_shipped_vehicle_is_built_once_and_a_file_once_per_version(tmp_path):
    assert load_vehicle("rexrov2") is load_vehicle("rexrov2")
    data = vehicles.load("rexrov2")
    path = written(tmp_path, data)
    first = load_vehicle(path)
    assert load_vehicle(path) is first and first.name == path
    assert first.physics.mass == load_vehicle("rexrov2").physics.mass
    data["mass"]["value"] *= 1.1
    data["task"]["start_position"] = [0.0, 0.0, -25.0]  # a longer file: a new version whatever the clock says
    written(tmp_path, data)
    again = load_vehicle(path)
    assert again != first and again.task.start_position == (0.0, 0.0, -25.0)
    assert float(again.physics.mass) == pytest.approx(1.1 * float(first.physics.mass), rel=1e-6)


def test_vehicle__equal_files_give_equal_values_that_share_one_compiled_program(tmp_path):
    data = vehicles.load("bluerov2_heavy")
    one, two = (load_vehicle(written(tmp_path, data, name)) for name in ("a.json", "b.json"))
    assert one.physics.mass == two.physics.mass and one.actuators == two.actuators and one.task == two.task
    same = dataclasses.replace(two, name=one.name)  # the same file under one name
    assert jax.tree_util.tree_structure(same) == jax.tree_util.tree_structure(one)
    assert hash(jax.tree_util.tree_structure(one)) == hash(jax.tree_util.tree_structure(same))

    @jax.jit
    @chex.assert_max_traces(n=1)
    def heave_mass(vehicle):
        return vehicle.physics.mass * vehicle.actuators.count

    assert float(heave_mass(one)) == float(heave_mass(same)) == pytest.approx(13.5 * 8)


def test_vehicle__a_power_curve_with_two_powers_at_one_force_is_refused(tmp_path):
    data = vehicles.load("bluerov2_heavy")
    rows, columns = data["power_curve_16V"]["value"], data["power_curve_16V"]["columns"]
    zero = [i for i, row in enumerate(rows) if row[columns.index("force_N")] == 0.0]
    rows[zero[0]][columns.index("power_W")] += 1.0
    with pytest.raises(ValueError, match="equal force_N with different power_W"):
        load_vehicle(written(tmp_path, data))


def test_vehicle__the_rexrov2s_defaults_are_written_out_and_equal_the_dataclasses():
    """rexrov2.json gives the same fields as the BlueROV2 Heavy's; each is the config's own default."""
    rexrov, blue = load_vehicle("rexrov2").config_defaults, load_vehicle("bluerov2_heavy").config_defaults
    train, evaluation = TrainConfig(), EvalConfig()
    for section, config in (("env", train.env), ("sac", train.sac), ("pid", evaluation.pid), ("train", train)):
        given = rexrov.section(section)
        assert set(given) == set(blue.section(section)), section
        for key, value in given.items():
            assert getattr(config, key) == value and type(getattr(config, key)) is type(value), (section, key)
    assert parse_config(TrainConfig, ["--vehicle", "rexrov2"]) == parse_config(TrainConfig, []) == train
    assert parse_config(EvalConfig, ["--vehicle", "rexrov2"]) == evaluation
    assert vehicle_pid_config(load_vehicle("rexrov2")) == evaluation.pid


@dataclasses.dataclass(frozen=True)
class Fins:
    """A stand-in for another actuator model: four control surfaces, deflections in rad."""

    kind: str = "fins"
    count: int = 4
    command_limit: float = 0.4


def test_vehicle__another_actuator_model_sets_the_action_dimension():
    """The layers above read the actuators' count and limit, not their kind: another model plugs in there."""
    params = env_lib.make_env_params(EnvConfig(observation="full"))
    finned = params.replace(vehicle=params.vehicle.replace(actuators=Fins()))
    assert (params.num_thrusters, finned.num_thrusters) == (6, 4)
    assert params.obs_dim - finned.obs_dim == 2  # prev_action: one entry per actuator
    assert jax.tree_util.tree_structure(finned) != jax.tree_util.tree_structure(params)  # static: another program
