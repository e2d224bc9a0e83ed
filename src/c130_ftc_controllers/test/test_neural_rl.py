"""The neural Q-network controller: its training, its weights file and its decisions."""
import json

import numpy as np
import pytest

from c130_fuel_sim import model
from c130_ftc_controllers import neural_rl, registry
from c130_ftc_controllers.closed_loop import simulate

SMALL = neural_rl.TrainingConfig(iterations=2, seed_episodes=15, episodes_per_iteration=5,
                                 validation_trials=2, epochs=2)


def test_a_small_training_run_is_seeded_and_deterministic():
    first, stats = neural_rl.train(SMALL, seed=5)
    again, same = neural_rl.train(SMALL, seed=5)
    other, _ = neural_rl.train(SMALL, seed=6)
    assert all(np.array_equal(a, b) for a, b in zip(first.params, again.params))
    assert stats == same
    assert not np.array_equal(first.params[0], other.params[0])
    assert [row["iteration"] for row in stats["history"]] == [0, 1]
    assert stats["validation_max_imbalance"] == min(r["validation"] for r in stats["history"])
    assert stats["model_evaluations"] > 64 * stats["transitions"]


def test_weights_survive_the_file_and_a_wrong_file_is_refused(tmp_path):
    network, stats = neural_rl.train(SMALL, seed=1)
    network.save(tmp_path / "w.npz", stats)
    loaded, meta = neural_rl.QNetwork.load(tmp_path / "w.npz")
    assert all(np.array_equal(a, b) for a, b in zip(network.params, loaded.params))
    assert meta == json.loads(json.dumps(stats))  # the statistics, as JSON keeps them
    narrow = neural_rl.QNetwork(params=[p[:3] if i == 0 else p
                                        for i, p in enumerate(network.params)])
    narrow.save(tmp_path / "old.npz", {})
    with pytest.raises(ValueError, match="takes 3 features.*train it again"):
        neural_rl.QNetwork.load(tmp_path / "old.npz")


def test_the_packaged_network_is_small_and_says_how_it_was_made():
    assert neural_rl.PACKAGED_WEIGHTS.stat().st_size < 100_000
    _, meta = neural_rl.QNetwork.load(neural_rl.PACKAGED_WEIGHTS)
    assert meta["command"].startswith("train_neural_rl --seed 0")
    assert meta["config"]["gamma"] == 0.75 and meta["seed"] == 0


def recorded_config(meta: dict, **changes) -> neural_rl.TrainingConfig:
    """The training configuration a weights file's metadata records (JSON made its tuple a
    list), with ``changes``."""
    return neural_rl.TrainingConfig(**{**meta["config"], **changes, "noise_sigmas": tuple(
        meta["config"]["noise_sigmas"])})


def test_the_packaged_weights_are_what_their_command_trains_on_this_version():
    """The packaged file's first iteration as its metadata recorded it, against a fresh
    one-iteration run of the same configuration and seed (a few seconds; the iterations
    after it only add to the same stream): a change to the model, the plant or the
    trainer since the file was made shows as other transitions or another validation
    score. Retrain with the command in its metadata (docs/beyond.md, "neural_rl")."""
    _, meta = neural_rl.QNetwork.load(neural_rl.PACKAGED_WEIGHTS)
    recorded = meta["history"][0]
    _, fresh = neural_rl.train(recorded_config(meta, iterations=1), seed=meta["seed"])
    (first,) = fresh["history"]
    assert (first["transitions"], first["validation"], first["loss"]) == \
        (recorded["transitions"], recorded["validation"], recorded["loss"]), \
        "the packaged neural_rl weights are stale: retrain them"


def test_the_packaged_network_plays_the_validation_trials_to_its_recorded_score():
    """The weights themselves, not only the training's first iteration: the packaged net
    on its configuration's validation trials scores what its metadata says the kept
    iteration scored (a file whose weights and metadata were written apart, or a change to
    the greedy policy or the plant since, shows here)."""
    network, meta = neural_rl.QNetwork.load(neural_rl.PACKAGED_WEIGHTS)
    kept = meta["history"][meta["best_iteration"]]
    assert kept["validation"] == meta["validation_max_imbalance"]
    assert neural_rl.validation_score(network, recorded_config(meta)) == \
        meta["validation_max_imbalance"], \
        "the packaged neural_rl weights are stale: retrain them"


def test_its_value_depends_on_the_state():
    """Two states of one trial, the same fault: different actions (the paper's linear Q
    would choose the same configuration for both)."""
    controller = registry.build("neural_rl")
    controller.reset([0, 0])
    controller.diagnose(model.paper_scenario(1))
    full = controller.act(model.initial_levels(), 0).action
    lopsided = controller.act(np.array([20.0, 30.0, 60.0, 90.0, 90.0, 90.0]), 8).action
    assert full != lopsided


def test_each_decision_costs_the_64_look_aheads_it_evaluates():
    run = simulate(registry.build("neural_rl"), model.paper_scenario(2), plant_seed=4)
    assert {d.model_evaluations for d in run.decisions} == {64}
    assert len({d.action for d in run.decisions}) > 1


class FixedValues:
    """A stand-in network whose 64 action values are given."""

    def __init__(self, q):
        self.q = np.asarray(q, dtype=float)

    def __call__(self, x):
        return np.broadcast_to(self.q, x.shape[:2])


def _values(apart):
    """Action 10 worth 9 - apart, action 40 worth 9 (the tolerance at 9 is 9e-9)."""
    q = np.full(64, 5.0)
    q[10], q[40] = 9.0 - apart, 9.0
    return q


@pytest.mark.parametrize("apart, chosen", [(0.0, 10), (5e-10, 10), (2e-8, 40)])
def test_the_greedy_decision_and_policy_decide_ties_by_the_rule(apart, chosen):
    network = FixedValues(_values(apart))
    controller = neural_rl.NeuralRL(network)
    controller.diagnose(model.paper_scenario(1))
    assert controller.act(model.initial_levels(), 0).action == chosen
    assert neural_rl._greedy(network)(model.initial_levels(), 1, 0.0, 0, None) == chosen


def test_the_imbalance_minimiser_decides_a_tie_rounding_would_give_the_higher_action():
    # A leak in T2: actions 19 and 23 give D = 10 exactly, but the fixed-order sums say
    # 10.000000000000028 for 19, so a float argmin would take 23
    shown = np.array([90.0, 60, 90, 60, 80, 90])
    distances = model.imbalance(neural_rl.look_ahead(shown[None], [2])[0])
    assert int(np.argmin(distances)) == 23 and distances[19] - distances[23] < 1e-13
    assert neural_rl._imbalance_minimiser(None)(shown, 2, 0.0, 0, None) == 19
