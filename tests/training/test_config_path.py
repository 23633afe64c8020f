"""The path a TrainConfig takes through the package during one training: short, so a reader follows it.

The trace follows every auvjax function called with the config (or its env or sac part) as an argument,
in call order, and counts the stays: the runs of consecutive such calls in one file (a file left and
entered again counts twice). It also counts the returns to a package (a room: training/, config/, sac/,
...) that the path had already left, and the climbs: the steps from a stay to one in a higher layer
(tests/test_architecture.py's LAYERS), where the config went back up to be handed down again. The
bounds are what the code measures today. A change that spreads the config over more files or more
back-and-forth fails here: pass the value the callee needs (the members' count, the config's dict, the
networks) rather than the whole config.
"""

import dataclasses
import os
import sys
from pathlib import Path

from test_architecture import layer_of

import auvjax
from auvjax.config import TrainConfig, load_yaml
from auvjax.training.loop import run_training

PACKAGE = os.path.dirname(auvjax.__file__)
TINY = Path(__file__).resolve().parents[1] / "tiny_train.yaml"


def config_path(config: TrainConfig) -> list[str]:
    """The files (relative to the package) of the calls holding `config`, consecutive repeats merged."""
    watched = {id(config), id(config.env), id(config.sac)}
    path: list[str] = []

    def profile(frame, event, _):
        if event != "call" or not frame.f_code.co_filename.startswith(PACKAGE):
            return
        code = frame.f_code
        arguments = code.co_varnames[:code.co_argcount + code.co_kwonlyargcount]
        if any(id(frame.f_locals.get(name)) in watched for name in arguments):
            file = os.path.relpath(code.co_filename, PACKAGE)
            if not path or path[-1] != file:
                path.append(file)

    sys.setprofile(profile)
    try:
        run_training(config, progress=False, stop_after_chunks=1, log=lambda line: None)
    finally:
        sys.setprofile(None)
    return path


def returns_to_rooms_left(path: list[str]) -> int:
    rooms = [file.split(os.sep)[0] if os.sep in file else file for file in path]
    left, returns = set(), 0
    for here, there in zip(rooms, rooms[1:], strict=False):
        if here != there:
            left.add(here)
            returns += there in left
    return returns


def climbs(path: list[str]) -> int:
    layers = [layer_of("auvjax." + file.removesuffix(".py").replace(os.sep, ".").removesuffix(".__init__"))
              for file in path]
    return sum(there > here for here, there in zip(layers, layers[1:], strict=False))


def test_config_path__the_counts_see_a_climb():
    assert climbs(["training/loop.py", "config/a.py", "training/b.py", "sac/c.py", "training/d.py"]) == 2
    assert climbs(["training/loop.py", "sac/a.py", "config/b.py"]) == 0


def test_config_path__the_counts_see_a_return_to_a_room():
    assert returns_to_rooms_left(["training/loop.py", "config/a.py", "training/b.py", "config/a.py"]) == 2
    assert returns_to_rooms_left(["training/loop.py", "training/b.py", "config/a.py"]) == 0


def test_config_path__a_training_keeps_its_config_in_few_files_and_rooms(tmp_path):
    config = dataclasses.replace(load_yaml(TrainConfig, str(TINY)), out_dir=str(tmp_path / "run"))
    path = config_path(config)
    assert path[0] == os.path.join("training", "loop.py")
    assert len(path) <= 17 and len(set(path)) <= 11, " -> ".join(path)
    assert returns_to_rooms_left(path) <= 9 and climbs(path) <= 7, " -> ".join(path)
