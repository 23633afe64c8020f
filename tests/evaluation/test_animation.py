"""evaluate.py --animate: the frames an episode becomes, and the GIF of a real paired episode."""

import os

import jax
import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from auvjax import api
from auvjax.config import EnvConfig, EvalConfig
from auvjax.evaluation import animation, paired
from auvjax.gym import make_env_config
from auvjax.task.env import make_env_params
from auvjax.vehicles import load_vehicle


@pytest.mark.parametrize("num_steps, max_frames", [(0, 5), (7, 10), (10, 5), (1000, 150), (761, 150)])
def test_frame_steps__start_to_end_in_even_strides_within_the_budget(num_steps, max_frames):
    steps = animation.frame_steps(num_steps, max_frames)
    assert steps[0] == 0 and steps[-1] == num_steps and len(steps) <= max_frames + 2
    strides = np.diff(steps)
    if len(strides):
        assert np.all(strides[:-1] == strides[0]) and 0 < strides[-1] <= strides[0]


def test_frame_steps__bad_arguments_are_refused():
    with pytest.raises(ValueError, match="max_frames"):
        animation.frame_steps(10, 0)


def test_evaluate__animate_writes_one_gif_per_episode_whose_frames_follow_the_vehicle(tmp_path):
    # Two paired PID episodes of 40 steps; the GIFs of episodes 1 and 2 (from --example-episode 1).
    config = EvalConfig(episodes=3, chunk=3, example_episode=1, animate=2, out_dir=str(tmp_path / "eval"),
                        env=EnvConfig(max_steps=40))
    result = paired.run_evaluation(config, progress=False)
    gifs = sorted(f for f in result["files"] if f.endswith(".gif"))
    assert [os.path.basename(f) for f in gifs] == ["episode_1.gif", "episode_2.gif"]
    assert not [name for name in os.listdir(tmp_path / "eval") if name.endswith(".tmp")]
    steps = animation.frame_steps(40)
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames == len(steps) and gif.info["loop"] == 0
        assert gif.info["duration"] == 1000 // animation.FRAMES_PER_SECOND
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=np.int32)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=np.int32)
    # The path grows and the bars change: the last frame differs from the first in many pixels.
    assert np.count_nonzero(np.any(first != last, axis=-1)) > 1000


@pytest.mark.parametrize("vehicle, ticks, group, unit", [
    ("remus100", ["rudder", "stern planes", "propeller"], "actuator", "fraction of full scale"),
    ("rexrov2", ["0", "1", "2", "3", "4", "5"], "thruster", "rad/s")])
def test_command_panel__names_the_commands_as_the_actuator_model_does(vehicle, ticks, group, unit):
    ax = Figure().add_subplot()
    bars = animation.command_panel(ax, load_vehicle(vehicle).actuators.command_labels, {"A": "C0", "B": "C1"}, 2.0)
    assert [label.get_text() for label in ax.get_xticklabels()] == ticks
    assert (ax.get_xlabel(), ax.get_ylabel()) == (group, f"command [{unit}]")
    assert ax.get_ylim() == pytest.approx((-2.1, 2.1))
    assert [len(bars[label]) for label in ("A", "B")] == [len(ticks)] * 2


def test_evaluate__animate_draws_a_fin_vehicles_episode(tmp_path):
    # One autopilot episode of the REMUS 100, 40 steps: its three commands (rudder, stern planes, propeller).
    config = EvalConfig(policy="autopilot", episodes=1, chunk=1, example_episode=0, animate=1,
                        out_dir=str(tmp_path / "eval"), env=make_env_config(None, {"vehicle": "remus100",
                                                                                   "max_steps": 40}))
    result = paired.run_evaluation(config, progress=False)
    gifs = [f for f in result["files"] if f.endswith(".gif")]
    assert [os.path.basename(f) for f in gifs] == ["episode_0.gif"]
    with Image.open(gifs[0]) as gif:
        assert gif.n_frames == len(animation.frame_steps(40))
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), dtype=np.int32)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=np.int32)
    assert np.count_nonzero(np.any(first != last, axis=-1)) > 1000  # the path grows, the bars move


def test_animate_episode__commands_that_the_labels_do_not_name_are_refused(tmp_path):
    labels = load_vehicle("remus100").actuators.command_labels
    params = make_env_params(EnvConfig(max_steps=3))
    record = jax.device_get(api.run_episodes(params, *api.baseline(params), episodes=1))  # a RexROV 2's six commands
    with pytest.raises(ValueError, match=r"\[6\] entries, the labels name 3 \(rudder, stern planes, propeller\)"):
        animation.animate_episode(paired.labelled_episode({"PID": record}, 0), tmp_path / "a.gif", 0.1, 1.0, labels)
