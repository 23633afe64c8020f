"""evaluate.py's models: one read of a checkpoint for all the members that fly it, a new one once it is saved again."""

import jax
import numpy as np

from auvjax.config import SacConfig
from auvjax.evaluation import controllers
from auvjax.export.random_run import make_run
from auvjax.files import checkpoints


def test_load_sac_model__reads_a_model_once_for_its_members_and_again_once_it_is_saved_again(tmp_path, monkeypatch):
    run = tmp_path / "run"
    make_run(run, SacConfig(hidden_sizes=(8,)))
    reads, restore_part = [], checkpoints.restore_part

    def counted(run_dir, number, *args, **kwargs):
        reads.append(number)
        return restore_part(run_dir, number, *args, **kwargs)

    monkeypatch.setattr(checkpoints, "restore_part", counted)
    policy = lambda model: jax.tree.leaves(model.params.policy)  # noqa: E731
    first, second = (controllers.load_sac_model(f"{run}:8", member) for member in (0, 1))
    assert reads == [8]  # the ensemble's and --all-seeds' members share the read
    assert first.source["seed_index"] == 0 and second.source["seed_index"] == 1
    assert not all(np.array_equal(a, b) for a, b in zip(policy(first), policy(second), strict=True))
    make_run(run, SacConfig(hidden_sizes=(8,)), seed=1)  # model 8 saved again, with other weights
    again = controllers.load_sac_model(f"{run}:8", 0)
    assert reads == [8, 8]
    assert not all(np.array_equal(a, b) for a, b in zip(policy(first), policy(again), strict=True))
