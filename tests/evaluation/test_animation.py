"""evaluate.py --animate: the frames an episode becomes, and the GIF of a real paired episode."""

import os

import numpy as np
import pytest
from PIL import Image

from auvjax.config import EnvConfig, EvalConfig
from auvjax.evaluation import animation, paired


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
