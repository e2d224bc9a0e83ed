"""The neural Q-network controller: its training, its weights file and its decisions."""
import json

import numpy as np
import pytest

from c130_fuel_sim import faults, model
from c130_fuel_sim.plant import NoiseSpec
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


class Keeping:
    """The network it wraps, keeping the values it gives."""

    def __init__(self, network):
        self.network, self.values = network, []

    def __call__(self, x):
        self.values.append(self.network(x))
        return self.values[-1]


def test_a_batch_of_states_is_valued_as_each_state_alone_to_the_bit():
    """The prognoser's twin asks for the decisions of its eight members at once (one matrix
    product a layer for members x actions): each member's 64 values, and so its decision,
    are those the running controller computes for that state alone, bit for bit (a
    diagnosis growing beside a sensor fault, sensor noise told)."""
    controller = registry.build("neural_rl", noise_sigma=0.02)
    controller.reset([0, 0])
    controller.diagnose(model.parse("pump_degraded T2 c=0.2 onset=1 ramp=10 + sensor_bias T4 b=5"))
    controller.act(np.full(6, 90.0), 0)
    controller.network = Keeping(controller.network)
    states = np.random.default_rng(3).uniform(5.0, 95.0, (8, 6))
    actions = controller.policy(states, 4, np.random.default_rng(0))
    alone = [controller.policy(state[None], 4, np.random.default_rng(0))[0] for state in states]
    assert list(actions) == alone
    batched, *each = controller.network.values
    assert batched.shape == (8, 64)
    np.testing.assert_array_equal(batched, np.concatenate(each))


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
    told, effects = neural_rl.told_at(model.paper_scenario(1), 0.0)
    assert neural_rl._greedy(network)(model.initial_levels(), told, effects, 0.0, 0, None) \
        == chosen


def test_the_imbalance_minimiser_decides_a_tie_rounding_would_give_the_higher_action():
    # A leak in T2: actions 19 and 23 give D = 10 exactly, but the fixed-order sums say
    # 10.000000000000028 for 19, so a float argmin would take 23
    shown = np.array([90.0, 60, 90, 60, 80, 90])
    told, effects = neural_rl.told_at(model.paper_scenario(2), 0.0)
    distances = model.imbalance(neural_rl.look_ahead(shown[None], effects[None])[0])
    assert int(np.argmin(distances)) == 23 and distances[19] - distances[23] < 1e-13
    assert neural_rl._imbalance_minimiser(None)(shown, told, effects, 0.0, 0, None) == 19


def told(position, column, value, rate=0.0):
    """The expected ``told_features``: ``value`` at a position's column of
    ``faults.FEATURES_PER_COMPONENT``, ``rate`` at its growing column."""
    expected = np.zeros(neural_rl.N_TOLD)
    expected[position * 7 + faults.FEATURES_PER_COMPONENT.index(column)] = value
    if rate:
        expected[42 + position * 4 + neural_rl.GROWING_COLUMNS.index(
            faults.FEATURES_PER_COMPONENT.index(column))] = rate
    return expected


@pytest.mark.parametrize("scenario, time, expected", [
    ("none", 0.0, told(0, "leak", 0.0)),
    ("leak T2", 3.0, told(1, "leak", 1.0)),                       # 8 / F, F = 8
    ("leak T2 F=16 ramp=10", 5.0, told(1, "leak", 0.25, 0.5)),    # half of 8/16; 0.5 * 10/10
    ("leak T2 ramp=5", 7.0, told(1, "leak", 1.0)),                # grown: no rate
    ("leak T1 onset=4", 2.0, told(0, "leak", 0.0)),               # not yet
    ("pump_failure T1", 0.0, told(0, "pump_failure", 1.0)),
    ("pump_degraded TLA c=0.25 ramp=20", 5.0,
     told(2, "pump_failure", 0.1875, 0.375)),                     # 0.25 * 0.75; 0.75 * 10/20
    ("valve_stuck_closed V3", 0.0, told(4, "valve_stuck_closed", 1.0)),
    ("valve_stuck_open V4 onset=2", 2.0, told(5, "valve_stuck_open", 1.0)),
    ("valve_degraded V1 k=0.25", 0.0, told(0, "valve_degraded", 0.75)),
    ("sensor_bias T3 b=-8 onset=1 ramp=4", 2.0,
     told(4, "sensor_bias", -0.02, -0.2)),                        # 0.25 * -8/100; -0.08 * 10/4
    ("sensor_stuck T4", 0.0, told(5, "sensor_stuck", 1.0))])
def test_the_diagnosis_is_told_by_class_component_size_and_growth(scenario, time, expected):
    np.testing.assert_allclose(
        neural_rl.told_features(model.parse(scenario).known_at(time)), expected,
        rtol=0, atol=1e-15)


def test_a_double_fault_is_told_both():
    both = neural_rl.told_features(model.parse("leak T1 F=4 + valve_stuck_open V4"))
    np.testing.assert_array_equal(both, told(0, "leak", 2.0) + told(5, "valve_stuck_open", 1.0))


class Recording:
    """A stand-in network that keeps the features it is shown and values every action 0."""

    def __call__(self, x):
        self.x = x
        return np.zeros(x.shape[:2])


def test_the_controller_is_told_what_training_told_and_looks_ahead_alike():
    """Its features at a decision (the diagnosis growing, a sensor fault beside it) are
    the trainer's for the same state and scenario, to the bit."""
    scenario = model.parse("pump_degraded T2 c=0.2 onset=1 ramp=10 + sensor_bias T4 b=5")
    network = Recording()
    controller = neural_rl.NeuralRL(network, noise=NoiseSpec(0.05))
    controller.reset([0, 0])
    controller.diagnose(scenario)
    shown = np.array([70.0, 60, 80, 80, 90, 95])
    controller.act(shown, 6)
    told, effects = neural_rl.told_at(scenario, 6.0)
    expected = neural_rl.features(shown[None], neural_rl.look_ahead(shown[None], effects[None]),
                                  model.ACTIONS[None], told[None], [0.05], [6])
    np.testing.assert_array_equal(network.x, expected)
    assert told[42 + 1 * 4 + 1] == pytest.approx(0.8)  # T2's pump losing 0.8 in 10


def test_every_family_is_drawn_in_training_and_in_validation():
    rng = np.random.default_rng(3)
    drawn = [neural_rl.training_scenario(rng, family) for family in neural_rl.FAMILIES]
    assert [s.kinds for s in drawn[:-1]] == [(), *[(f,) for f in neural_rl.FAMILIES[1:-1]]]
    assert drawn[-1].kinds[0] == "leak" and len(drawn[-1].faults) == 2
    validation = neural_rl.validation_scenarios(neural_rl.TrainingConfig())
    assert {s.kinds[0] if s else "none" for s in validation} == \
        set(neural_rl.FAMILIES[:-1])
    assert sum(len(s.faults) == 2 for s in validation) == 2
    assert any(s.grows for s in validation)


@pytest.mark.parametrize("scenario", [
    "pump_failure T1", "pump_degraded T2 c=0.3 ramp=10", "leak T1 + valve_stuck_open V4",
    "valve_degraded V1 k=0.25 ramp=5", "sensor_bias T3 b=-8", "leak T2 F=4 onset=3 ramp=5",
    "leak T1 + sensor_stuck T4"])
def test_it_acts_on_every_fault_class(scenario):
    """Trained on every class, it refuses none (it refused all but the paper's leaks)."""
    run = simulate(registry.build("neural_rl"), scenario, plant_seed=2)
    assert not run.refused and len(run.decisions) > 10
