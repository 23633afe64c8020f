"""A trained SAC actor as an ONNX file, u = max_command_rad_s * tanh(mean(observation)), and a JSON of its contract.

`export_actor(model, member, out)` loads model N of a train.py run (`--model RUN_DIR[:N|latest]`
and `--member` as evaluate.py reads them: `controllers.load_sac_model`) and writes `out` (.onnx)
and `out` with `.json` (`sidecar`): the observation variant, each input value's name, unit and
meaning (from `auvjax.task.observations.PARTS`), the output's actuators, unit and limit (described by
the vehicle's actuator model, `Actuators.output_contract`: a thruster vehicle's thrusters, a fin
vehicle's rudder, stern planes and propeller with their full scales and signs), the
control period, the source run and the package versions. Both files are written atomically
(`results.atomic_write`), the ONNX file first. `export_ensemble` writes a run's seeds as one actor, the
mean of their commands (`evaluate.py --ensemble`'s controller).

The graph is the deterministic actor, node for node as `sac/networks.Mlp` and `sac/actor` compute
it: `Mul` by the network's input scale (1 / input_length_scale on the lengths, so it reads the raw
observation in metres), with batch norm its inference form on the input and after each hidden
`Gemm`, `LeakyRelu` with the config's slope, the output `Gemm` cut to the mean's columns (the
log-std is not needed for the mean action), `Tanh`, `Mul` by max_command_rad_s. Batch norm is
written as flax computes it, `Sub` the running mean, `Mul` by rsqrt(running var + 1e-5) x scale,
`Add` the bias, rather than as onnxruntime's `BatchNormalization`, whose CPU kernel computes
x s + (b - m s) (microsoft/onnxruntime, onnxruntime/core/providers/cpu/nn/batch_norm.h): with
running statistics of realistic data that op differed from the JAX actor by up to 8.8e-6 of
max_command_rad_s (256 x 256), flax's order by 1.5e-6, the size of the difference between two XLA
programs of the same actor (benchmarks/onnx_export.py, docs/deploy.md §7). Input `observation` [batch, obs_dim] float32,
output the actuator model's name for it (`CommandLabels.output_name`): a thruster vehicle's
`thruster_command` [batch, n] float32 [rad/s], a fin vehicle's `actuator_command` [batch, 3]
float32 [fraction of full scale]; the batch axis is dynamic. Opset 17 (ONNX
1.12) and IR version 8, the pair `onnx.helper.VERSION_TABLE` gives for it: any runtime that
implements opset 17 or later runs the file (checked with onnxruntime 1.32).

Why the `onnx` package's helper API and not an exporter: the graph is a dozen nodes, so building it
keeps the dependency to `onnx` (and `onnxruntime` to run it); jax2onnx 0.17.1, the JAX exporter,
requires `orbax-checkpoint>=0.11.6,<0.11.37` (its wheel's METADATA) where this package needs
`orbax-checkpoint>=0.12`, and brings equinox, huggingface-hub, netron and eight more packages.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import os
from collections.abc import Sequence
from typing import Any

import numpy as np

from auvjax.config import ConfigError, to_dict
from auvjax.evaluation.controllers import SacModel, ensemble_members, ensemble_spec, load_sac_model
from auvjax.files import provenance, results
from auvjax.files.checkpoints import CheckpointError
from auvjax.sac.networks import BATCH_NORM_EPSILON
from auvjax.task import observations
from auvjax.task.env import make_env_params
from auvjax.vehicles import load_vehicle

FORMAT = "auvjax-onnx-actor/1"  # the sidecar's format tag
INPUT_NAME = "observation"
OPSET = 17
IR_VERSION = 8
EXTRA = 'pip install -e ".[export]"'  # the extra that installs onnx and onnxruntime


def require(package: str) -> Any:
    """Import `package` (onnx, onnxruntime), or raise ConfigError naming the extra that installs it."""
    try:
        return importlib.import_module(package)
    except ImportError as error:
        raise ConfigError(f"the ONNX export needs the {package} package, which is not installed: {EXTRA}") from error


def default_out(model: SacModel | Sequence[SacModel]) -> str:
    """RUN_DIR/export/model_<N>_member_<I>.onnx: the export of a run's model N of member I, beside its checkpoints;
    an ensemble's RUN_DIR/export/ensemble_models_<N0>_<N1>_....onnx (member i's model N_i)."""
    models = as_members(model)
    source = models[0].source
    name = (f"model_{source['model']}_member_{source['seed_index']}" if len(models) == 1 else
            "ensemble_models_" + "_".join(str(m.source["model"]) for m in models))
    return os.path.join(source["run_dir"], "export", f"{name}.onnx")


def output_name(model: SacModel) -> str:
    """The ONNX output's name: the one the model's vehicle's actuators give it ("thruster_command")."""
    return load_vehicle(model.config.env.vehicle).actuators.command_labels.output_name


def sidecar_path(onnx_path: str) -> str:
    """The JSON beside an ONNX file: the same name with `.json` for `.onnx`."""
    return os.path.splitext(onnx_path)[0] + ".json"


def _expected_layers(model: SacModel) -> set[str]:
    mlp = model.networks.policy_module
    layers = {f"hidden_{i}" for i in range(len(mlp.hidden_sizes))} | {"output"}
    if mlp.batch_norm:
        layers |= {"input_norm"} | {f"hidden_norm_{i}" for i in range(len(mlp.hidden_sizes))}
    return layers


def check_exportable(model: SacModel) -> None:
    """Raise CheckpointError unless the policy network is the Mlp this exporter writes (layers, shapes, statistics)."""
    where = f"model {model.source['model']} of {model.source['run_dir']}"
    found, expected = set(model.params.policy), _expected_layers(model)
    if found != expected:
        raise CheckpointError(f"cannot export {where}: its policy network has layers {sorted(found)}, the exporter "
                              f"writes the auvjax Mlp's {sorted(expected)}")
    stats = set(model.batch_stats.policy or {})
    if stats != {layer for layer in expected if "norm" in layer}:
        raise CheckpointError(f"cannot export {where}: its batch-norm statistics cover {sorted(stats)}, the network's "
                              f"batch-norm layers are {sorted(layer for layer in expected if 'norm' in layer)}")
    width = model.networks.obs_dim
    for i, size in enumerate((*model.networks.policy_module.hidden_sizes, 2 * model.networks.action_dim)):
        layer = f"hidden_{i}" if i < len(model.networks.policy_module.hidden_sizes) else "output"
        if np.shape(model.params.policy[layer]["kernel"]) != (width, size):
            raise CheckpointError(f"cannot export {where}: {layer}'s kernel is "
                                  f"{np.shape(model.params.policy[layer]['kernel'])}, expected {(width, size)}")
        width = size


def actor_graph(model: SacModel | Sequence[SacModel]) -> Any:
    """The deterministic actor of `model` as an `onnx.ModelProto` (module docstring); CheckpointError if not one.

    A sequence of models (an ensemble's members, the same network shapes) gives one graph of all
    of them, each member's nodes and weights prefixed `member_<i>.`, and their commands' `Mean` as the output:
    the ensemble `evaluate.py --ensemble` flies."""
    onnx = require("onnx")
    from onnx import TensorProto, helper

    models = as_members(model)
    for member in models:
        check_exportable(member)
    first = models[0]
    if any(m.networks != first.networks for m in models[1:]):
        raise CheckpointError("cannot export an ensemble of networks of different shapes")
    initializers: list[Any] = []
    nodes: list[Any] = []
    name = output_name(first)
    if len(models) == 1:
        _member_nodes(first, "", name, initializers, nodes)
    else:
        commands = [_member_nodes(m, f"member_{i}.", f"member_{i}.command", initializers, nodes)
                    for i, m in enumerate(models)]
        nodes.append(helper.make_node("Mean", commands, [name], name=f"Mean_{len(nodes)}"))
    networks = first.networks
    graph = helper.make_graph(
        nodes, "auvjax_sac_actor",
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, ["batch", networks.obs_dim])],
        [helper.make_tensor_value_info(name, TensorProto.FLOAT, ["batch", networks.action_dim])],
        initializers)
    described = ", ".join(f"model {m.source['model']} of member {m.source['seed_index']}" for m in models)
    proto = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], ir_version=IR_VERSION,
                              producer_name="auvjax", doc_string=f"SAC actor{' ensemble' if len(models) > 1 else ''}: "
                              f"{described} of {first.source['run_dir']}")
    onnx.checker.check_model(proto, full_check=True)
    return proto


def as_members(model: SacModel | Sequence[SacModel]) -> list[SacModel]:
    """A model as the one-member list of an actor, or an ensemble's members; ValueError for none."""
    models = [model] if isinstance(model, SacModel) else list(model)
    if not models:
        raise ValueError("an ensemble needs at least one model")
    return models


def _member_nodes(model: SacModel, prefix: str, output: str, initializers: list[Any], nodes: list[Any]) -> str:
    """Append one actor's nodes and weights (names prefixed `prefix`), its command named `output`; returns it."""
    from onnx import helper, numpy_helper

    networks, policy, stats = model.networks, model.params.policy, model.batch_stats.policy

    def constant(name: str, value: Any) -> str:
        initializers.append(numpy_helper.from_array(np.asarray(value, np.float32), prefix + name))
        return prefix + name

    def node(op: str, inputs: list[str], out: str | None = None, **attributes: Any) -> str:
        out = out or f"{prefix}{op.lower()}_{len(nodes)}"
        nodes.append(helper.make_node(op, inputs, [out], name=f"{prefix}{op}_{len(nodes)}", **attributes))
        return out

    def normalise(x: str, layer: str) -> str:
        if not networks.batch_norm:
            return x
        # flax's order: (x - mean) * (rsqrt(var + eps) * scale) + bias, with the factor in float32.
        var = np.asarray(stats[layer]["var"], np.float32)
        factor = np.float32(1.0) / np.sqrt(var + np.float32(BATCH_NORM_EPSILON)) * np.asarray(policy[layer]["scale"])
        centred = node("Sub", [x, constant(f"{layer}.mean", stats[layer]["mean"])])
        scaled = node("Mul", [centred, constant(f"{layer}.factor", factor)])
        return node("Add", [scaled, constant(f"{layer}.bias", policy[layer]["bias"])])

    x = INPUT_NAME
    if networks.input_scale is not None:
        x = node("Mul", [x, constant("input_scale", networks.input_scale)])
    x = normalise(x, "input_norm")
    for i in range(len(networks.policy_module.hidden_sizes)):
        dense = policy[f"hidden_{i}"]
        weights = [constant(f"hidden_{i}.kernel", dense["kernel"]), constant(f"hidden_{i}.bias", dense["bias"])]
        x = node("Gemm", [x, *weights])
        x = normalise(x, f"hidden_norm_{i}")
        x = node("LeakyRelu", [x], alpha=float(networks.policy_module.leaky_relu_slope))
    final = policy["output"]
    actions = networks.action_dim  # the output's first half is the mean (SacNetworks.policy_apply)
    mean = node("Gemm", [x, constant("output.kernel_mean", np.asarray(final["kernel"])[:, :actions]),
                         constant("output.bias_mean", np.asarray(final["bias"])[:actions])])
    action = node("Tanh", [mean])  # the normalised action in [-1, 1], sac.distributions.mode
    return node("Mul", [action, constant("max_command_rad_s", model.config.env.max_command_rad_s)], output)


def input_entries(model: SacModel) -> list[dict[str, Any]]:
    """One dict per input value, in order: index, name, part, unit, meaning and the factor the graph applies.

    The previous action's entries are named by the actuators' commands (`prev_action.thruster_0`,
    `prev_action.rudder`)."""
    variant = model.config.env.observation
    commands = load_vehicle(model.config.env.vehicle).actuators.command_names
    parts = observations.entry_parts(variant, len(commands))
    names = [f"{part}.{entry}" for part in observations.VARIANTS[variant]
             for entry in (commands if part == "prev_action" else observations.PARTS[part][0])]
    scale = model.networks.input_scale or (1.0,) * len(names)
    return [{"index": i, "name": name, "part": part, "unit": observations.PARTS[part][1],
             "meaning": observations.PARTS[part][2], "scale_in_graph": scale[i]}
            for i, (name, part) in enumerate(zip(names, parts, strict=True))]


def export_versions() -> dict[str, Any]:
    """`provenance.package_versions()` plus the exporter's packages (onnx, onnxruntime)."""
    versions = provenance.package_versions()
    for name in ("onnx", "onnxruntime"):
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    return versions


def sidecar(model: SacModel | Sequence[SacModel], onnx_path: str) -> dict[str, Any]:
    """What the ONNX file's input and output are, the control period and where the actor came from (JSON-able).

    An ensemble's (`actor_graph` of several models) adds "ensemble": how many members and how they combine;
    its "source" lists each member's source."""
    models = as_members(model)
    model = models[0]
    env, sac = model.config.env, model.config.sac
    env_params = make_env_params(env)
    vehicle = env_params.vehicle
    actuators = vehicle.actuators
    labels = actuators.command_labels
    return {
        "format": FORMAT,
        "onnx_file": os.path.basename(onnx_path),
        "opset": OPSET,
        "input": {
            "name": INPUT_NAME, "shape": ["batch", model.networks.obs_dim], "dtype": "float32",
            "observation": env.observation, "obs_dim": model.networks.obs_dim,
            "built_by": "auvjax.task.observations.observation_vector (docs/task.md §4), from the noisy channel "
                        "sensors",
            "scaling": "feed the raw values in the units listed; the graph multiplies each by its scale_in_graph "
                       f"(1 / sac.input_length_scale = 1 / {sac.input_length_scale} m on the lengths) as the "
                       "trained network did"
                       + (", then batch-normalises with the running statistics" if sac.batch_norm else ""),
            "entries": input_entries(model),
        },
        "output": {
            "name": labels.output_name, "shape": ["batch", model.networks.action_dim], "dtype": "float32",
            **actuators.output_contract(vehicle.name, env.max_command_rad_s),
        },
        "control": {"control_dt_s": env.control_dt, "rate_hz": 1.0 / env.control_dt,
                    "note": "one inference per control step; the next observation's prev_action entries are this "
                            f"step's command (clipped to {labels.limit_key}) / max_command_rad_s"},
        "training_domain": {
            "note": "the actor knows only the episodes it trained on: the world ENU frame of the task, this start, "
                    "waypoints in this box (the observation's position entries are absolute)",
            "start_position_m": env_params.start_position, "waypoint_low_m": env_params.waypoint_low,
            "waypoint_high_m": env_params.waypoint_high, "success_radius_m": env.success_radius, "task": env.task,
            "waypoint_box": env.waypoint_box},
        "network": {"hidden_sizes": list(sac.hidden_sizes), "activation": "leaky_relu",
                    "leaky_relu_slope": sac.leaky_relu_slope, "batch_norm": sac.batch_norm,
                    "batch_norm_epsilon": BATCH_NORM_EPSILON if sac.batch_norm else None,
                    "input_length_scale": sac.input_length_scale, "algorithm": sac.algorithm},
        **({} if len(models) == 1 else {"ensemble": {
            "members": len(models), "combine": "the mean of the members' commands (ONNX Mean), each member's "
            "max_command_rad_s * tanh(mean(observation))"}}),
        "source": ({**model.source, "env": to_dict(env)} if len(models) == 1 else
                   {"run_dir": model.source["run_dir"], "members": [m.source for m in models], "env": to_dict(env)}),
        "versions": export_versions(),
    }


def write_export(model: SacModel | Sequence[SacModel], out: str) -> tuple[str, str]:
    """Write the ONNX file `out` and its sidecar JSON atomically; returns both paths. ConfigError for a bad `out`."""
    if not out.endswith(".onnx"):
        raise ConfigError(f"--out must name an .onnx file, got {out!r}")
    if os.path.isdir(out):
        raise ConfigError(f"--out {out!r} is a folder; name the .onnx file to write")
    proto = actor_graph(model)
    json_path = sidecar_path(out)
    try:
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        with results.atomic_write(out, binary=True) as f:
            f.write(proto.SerializeToString())
        results.write_json_atomic(json_path, sidecar(model, out))
    except OSError as error:
        raise ConfigError(f"cannot write {out!r}: {error.strerror or error}") from error
    return out, json_path


def export_actor(model_spec: str, member: int, out: str | None = None) -> tuple[SacModel, str, str]:
    """Load `model_spec` of member `member` and write its ONNX actor (default `default_out`) and sidecar.

    Returns (the loaded model, the ONNX path, the JSON path). Raises CheckpointError (no run, no such
    model, not an exportable network) or ConfigError (member out of range, bad `out`, onnx missing).
    """
    require("onnx")
    model = load_sac_model(model_spec, member)
    onnx_path, json_path = write_export(model, default_out(model) if out is None else out)
    return model, onnx_path, json_path


def export_ensemble(model_spec: str, out: str | None = None) -> tuple[list[SacModel], str, str]:
    """Every seed of run `model_spec` as one ONNX actor (`actor_graph` of all members, `ensemble_members`), each
    at the model `model_spec` selects for it, and its sidecar; returns (the members' models, ONNX path, JSON path).

    Raises as `export_actor`, and ConfigError for a run with a grid.
    """
    require("onnx")
    spec = ensemble_spec(model_spec)  # a run validated as an ensemble: its best model there, for every member
    models = [load_sac_model(spec, member) for member in ensemble_members(spec)]
    onnx_path, json_path = write_export(models, default_out(models) if out is None else out)
    return models, onnx_path, json_path
