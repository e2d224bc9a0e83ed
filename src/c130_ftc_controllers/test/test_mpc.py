"""MPC (Algorithm 1) on states whose answer can be checked by hand or by brute force."""
import math

import numpy as np
import pytest

from c130_fuel_sim import metrics, model
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.mpc import MpcConfig, MpcController, plan, sampled_actions
from c130_ftc_controllers.prediction import PredictionModel


def test_horizon_one_picks_the_argmin_of_d_over_all_64_actions():
    # Left-heavy: after pumping [70, 50, 50, 50, 50, 10], D = 3 * 60 = 180 with the valves
    # closed. Opening V1 V2 VLA V4 pulls the conduit to 45 and moves the moment by
    # (3(-25) + 2(-5) + (-5) - 3(35)) / 4 = -48.75: D = 131.25, the best there is.
    levels = np.array([80.0, 50, 50, 50, 50, 20])
    predict = PredictionModel()
    action = plan(levels, predict, MpcConfig(), np.random.default_rng(0))
    distances = model.imbalance(model.step(levels, model.ACTIONS))
    assert distances[0] == pytest.approx(180)
    assert action == int(np.argmin(distances))
    assert distances[action] == pytest.approx(131.25)
    np.testing.assert_array_equal(model.ACTIONS[action], [1, 1, 1, 0, 0, 1])
    assert predict.evaluations == 64


def test_ties_go_to_the_lowest_action_number():
    # Balanced tanks and no leak: every symmetric configuration keeps D = 0.
    assert plan(np.full(6, 100.0), PredictionModel(), MpcConfig(), np.random.default_rng(0)) == 0


@pytest.mark.parametrize("density, per_expansion", [(1.0, 64), (0.5, 32), (0.3, 20),
                                                    (0.2, 13), (0.01, 1)])
def test_density_advances_exactly_ceil_64_rho_actions_per_expansion(density, per_expansion):
    config = MpcConfig(horizon=1, density=density)
    assert config.actions_per_expansion == per_expansion == math.ceil(64 * density)
    predict = PredictionModel()
    plan(np.full(6, 100.0), predict, config, np.random.default_rng(1))
    assert predict.evaluations == per_expansion
    # Two levels from full tanks (none at the goal): each depth-1 child with levels not
    # seen before is expanded by k actions; the repeats (configurations that move no fuel
    # give the same levels) are not.
    predict = PredictionModel()
    plan(np.full(6, 100.0), predict, MpcConfig(horizon=2, density=density),
         np.random.default_rng(1))
    first = sampled_actions(1, config, np.random.default_rng(1))[0]
    distinct = len(np.unique(model.step(np.full(6, 100.0), model.ACTIONS[first]), axis=0))
    assert predict.evaluations == per_expansion + per_expansion * distinct


def test_low_density_chooses_among_the_sampled_actions_only():
    levels = np.array([80.0, 50, 50, 50, 50, 20])
    config = MpcConfig(density=0.2)
    subset = sampled_actions(1, config, np.random.default_rng(5))[0]
    assert len(set(subset)) == 13
    action = plan(levels, PredictionModel(), config, np.random.default_rng(5))
    distances = model.imbalance(model.step(levels, model.ACTIONS[subset]))
    assert action == subset[int(np.argmin(distances))]


def test_horizon_two_chooses_differently_and_ends_better_two_steps_on():
    levels = np.array([70.0, 100, 40, 90, 80, 20])
    leak = model.paper_scenario(2)
    effects = leak.effects()
    first = {h: plan(levels, PredictionModel(leak), MpcConfig(horizon=h),
                     np.random.default_rng(0)) for h in (1, 2)}
    assert first[1] != first[2]

    def after(action):
        one = model.step(levels, model.ACTIONS[action], effects)
        return model.imbalance(one), model.imbalance(model.step(one, model.ACTIONS, effects)).min()

    (one_1, two_1), (one_2, two_2) = after(first[1]), after(first[2])
    assert one_1 < one_2          # horizon 1 is greedier for the next step ...
    assert two_2 < two_1          # ... horizon 2 reaches the better state a step later
    assert two_2 == pytest.approx(0.0, abs=1e-9)


def test_same_seed_same_actions():
    def actions(seed):
        controller = MpcController(MpcConfig(density=0.3), seed=seed)
        controller.diagnose(model.paper_scenario(4))
        levels, chosen = model.initial_levels(), []
        while not model.is_terminal(levels):
            decision = controller.act(levels, len(chosen))
            chosen.append(decision.action)
            levels = model.step(levels, decision.valves, model.paper_scenario(4).effects())
        return chosen

    assert actions(3) == actions(3)
    assert actions(3) != actions(4)


def test_invalid_configurations_are_refused():
    with pytest.raises(ValueError, match="horizon"):
        MpcConfig(horizon=0)
    with pytest.raises(ValueError, match="density"):
        MpcConfig(density=0.0)


def brute_force(levels, scenario, horizon):
    """Every action sequence, no state dropped: each first action costs the lowest D on
    any path that starts with it (a state at the goal is not expanded), and the lowest
    cost wins, equal ones (within 1e-9 max(1, |D|)) going to the lowest action number."""
    effects, costs = scenario.effects(), []
    for first in range(64):
        frontier = model.step(np.asarray(levels), model.ACTIONS[first], effects)[None]
        best = float(model.imbalance(frontier)[0])
        for _ in range(horizon - 1):
            frontier = frontier[~model.is_terminal(frontier, effects)]
            frontier = model.step(frontier[:, None, :], model.ACTIONS[None],
                                  effects).reshape(-1, 6)
            best = min([best, *model.imbalance(frontier)])
        costs.append(best)
    lowest = min(costs)
    return next(a for a, cost in enumerate(costs) if cost <= lowest + 1e-9 * max(1.0, lowest))


def _pump_failure_states():
    """The states one-step MPC meets on a T1 pump failure, where exact ties abound."""
    return simulate(MpcController(), "pump_failure T1").true_levels[:-1]


@pytest.mark.parametrize("horizon", [2, 3])
def test_dropping_repeated_levels_changes_no_decision(horizon):
    rng = np.random.default_rng(horizon)
    cases = [(rng.uniform(30, 100, 6), model.paper_scenario(int(rng.integers(7))))
             for _ in range(4 if horizon == 2 else 2)]
    cases += [(rng.uniform(2, 6, 6), model.paper_scenario(2))]  # the goal within reach
    pump_failure = model.parse("pump_failure T1")
    cases += [(levels, pump_failure) for levels in _pump_failure_states()[::4 if horizon == 2
                                                                          else 9]]
    for levels, scenario in cases:
        assert plan(levels, PredictionModel(scenario), MpcConfig(horizon=horizon),
                    np.random.default_rng(0)) == brute_force(levels, scenario, horizon), \
            (levels, scenario)


class TableModel:
    """A made-up model whose states say what they cost: a child of (parent, action)
    is named ``parent * 64 + action + 1`` (in TLA and TRA, which cancel in D) and has
    ``D = COSTS.get((parent, action), 100 + name / 1e3)`` (in T3, whose arm is -2)."""

    period = 1.0  # a level's period starts (depth - 1) periods ahead: the same table

    def __init__(self, costs):
        self.costs = costs

    def __call__(self, levels, valves, start=0.0):
        parents = np.broadcast_to(levels, valves.shape)[..., 2]
        actions = model.action_index(valves)
        names = parents * 64 + actions + 1
        cost = np.vectorize(lambda p, a, n: self.costs.get((int(p), int(a)), 100 + n / 1e3))(
            parents, actions, names)
        children = np.zeros(valves.shape)
        children[..., 2] = children[..., 3] = names
        children[..., 4] = -cost / 2
        return children

    def ended(self, levels, start=0.0):
        return np.zeros(len(levels), dtype=bool)


def test_the_table_models_states_cost_what_it_says_to_the_bit():
    children = TableModel({(0, 5): 1.0 + 3e-10})(np.zeros((1, 1, 6)), model.ACTIONS[None])[0]
    assert model.imbalance(children)[5] == 1.0 + 3e-10
    assert model.imbalance(children)[6] == 100 + 7 / 1e3


@pytest.mark.parametrize("apart, chosen", [(0.5e-9, 10), (-0.5e-9, 10), (2e-9, 40)])
def test_horizon_one_decides_near_ties_by_the_rule(apart, chosen):
    # action 10 costs 1 + apart, action 40 costs 1: equal within 1e-9, the lower number
    costs = {(0, a): 5.0 for a in range(64)} | {(0, 10): 1.0 + apart, (0, 40): 1.0}
    assert plan(np.zeros(6), TableModel(costs), MpcConfig(), np.random.default_rng(0)) == chosen


@pytest.mark.parametrize("apart, chosen", [(3e-10, 7), (0.0, 7), (3e-9, 40)])
def test_deeper_equal_best_states_go_to_the_lowest_first_action(apart, chosen):
    # First actions 5, 7 and 40 cost 1.5, 2 and 3 a step ahead; two steps ahead 7 reaches
    # D = 1 (through 3) and 40 reaches 1 - apart (through 0): the tree's lowest D is what
    # counts, not the first step's, and of equal ones the lower first action wins.
    costs = {(0, 5): 1.5, (0, 7): 2.0, (0, 40): 3.0, (8, 3): 1.0, (41, 0): 1.0 - apart}
    assert plan(np.zeros(6), TableModel(costs), MpcConfig(horizon=2),
                np.random.default_rng(0)) == chosen


def test_horizon_one_decides_a_tie_rounding_would_give_the_higher_action():
    # A leak in T2: actions 19 and 23 lead to different states with D = 10 exactly, but
    # the fixed-order sums say 10.000000000000028 for 19
    levels, leak = np.array([90.0, 60, 90, 60, 80, 90]), model.paper_scenario(2)
    distances = model.imbalance(model.step(levels, model.ACTIONS, leak.effects()))
    assert int(np.argmin(distances)) == 23 and 0 < distances[19] - distances[23] < 1e-13
    assert plan(levels, PredictionModel(leak), MpcConfig(), np.random.default_rng(0)) == 19


def test_mpc_knowing_a_pump_failure_in_t1_meets_the_specifications_worked_value():
    # model.md: noiseless, N = 1 MPC told the scenario, ends after 29 steps with 20.0
    # units stranded and a maximum imbalance of 39.39 by the tie rule (anything from 32 to
    # 41 by others: rounding made it 37.55 here before the rule)
    found = metrics.trial_metrics(simulate(MpcController(), "pump_failure T1").true_levels)
    assert found["steps"] == 29
    assert round(found["stranded_fuel"], 2) == 20.0
    assert round(found["max_imbalance"], 2) == 39.39


def test_horizon_is_bounded_where_the_search_still_runs():
    from c130_ftc_controllers import registry
    from c130_ftc_controllers.mpc import MAX_HORIZON
    assert registry.param("mpc", "horizon").bounds == (1, MAX_HORIZON) == (1, 3)
    with pytest.raises(ValueError, match="horizon"):
        registry.param("mpc", "horizon").check(4)


@pytest.mark.parametrize("horizon", [2, 3])
def test_a_state_no_action_changes_gets_an_answer_at_every_horizon(horizon):
    # Every tank empty (an estimator's estimate of a trial's final state): each action
    # leads back to the same levels, which the search has seen; it answers all closed.
    assert plan(np.zeros(6), PredictionModel(), MpcConfig(horizon=horizon),
                np.random.default_rng(0)) == 0


# --- the path cost ---------------------------------------------------------------------

@pytest.mark.parametrize("leak, lowest, path", [("leak T1", 39.88, 31.09),
                                                ("leak T2", 37.15, 24.06),
                                                ("leak TLA", 34.78, 5.00)])
def test_the_path_cost_keeps_horizon_two_from_doing_worse_than_one_on_leaks(leak, lowest, path):
    # Noiseless, told the truth: the paper's cost steers N = 2 for a balanced state two
    # periods out at the cost of the next one; scoring paths by their worst D does not.
    def max_imbalance(**params):
        run = simulate(registry.build("mpc", **params), leak)
        return round(metrics.trial_metrics(run.true_levels)["max_imbalance"], 2)
    assert max_imbalance(horizon=2) == lowest
    assert max_imbalance(horizon=2, mpc_cost="path") == path == max_imbalance(horizon=1)


def test_the_path_cost_takes_the_best_path_of_each_first_action_by_its_worst_state():
    # First actions 5, 7 and 40 lead to D = 1.5, 2 and 3 (every other to 5); below them
    # the best children have D = 4, 1 and 0.5 (every other child about 100). Worst along
    # the best path: 4, 2 and 3, so 7; the paper's cost takes 40, the lowest D anywhere.
    costs = {(0, a): 5.0 for a in range(64)} | {(0, 5): 1.5, (0, 7): 2.0, (0, 40): 3.0,
                                                (6, 0): 4.0, (8, 3): 1.0, (41, 0): 0.5}
    def chosen(cost):
        return plan(np.zeros(6), TableModel(costs), MpcConfig(horizon=2, cost=cost),
                    np.random.default_rng(0))
    assert (chosen("path"), chosen("lowest")) == (7, 40)


def brute_force_path(levels, scenario, horizon):
    """Every action sequence, no state dropped: a path's cost is the worst D of the states
    it leads to (it ends at the goal or at the horizon), a first action's the lowest of
    its paths' costs; the tie rule picks among those."""
    effects = scenario.effects()

    def best(state, depth):
        d = float(model.imbalance(state))
        if depth == horizon or model.is_terminal(state, effects):
            return d
        children = model.step(state, model.ACTIONS, effects)
        return max(d, min(best(child, depth + 1) for child in children))
    costs = [best(model.step(np.asarray(levels), model.ACTIONS[a], effects), 1)
             for a in range(64)]
    lowest = min(costs)
    return next(a for a, cost in enumerate(costs) if cost <= lowest + 1e-9 * max(1.0, lowest))


@pytest.mark.parametrize("horizon", [2, 3])
def test_the_path_cost_drops_repeated_states_without_changing_a_decision(horizon):
    # a repeat keeps its own path to the kept twin's subtree, whose best worst D it shares
    rng = np.random.default_rng(10 + horizon)
    cases = [(rng.uniform(30, 100, 6), model.paper_scenario(int(rng.integers(1, 7))))
             for _ in range(2)]
    cases += [(rng.uniform(2, 6, 6), model.paper_scenario(2))]  # the goal within reach
    pump_failure = model.parse("pump_failure T1")
    cases += [(levels, pump_failure) for levels in _pump_failure_states()[2::9 if horizon == 2
                                                                          else 14]]
    for levels, scenario in cases:
        assert plan(levels, PredictionModel(scenario), MpcConfig(horizon=horizon, cost="path"),
                    np.random.default_rng(0)) == brute_force_path(levels, scenario, horizon), \
            (levels, scenario)


# --- the evaluation budget: anytime MPC ------------------------------------------------

@pytest.mark.parametrize("cost", ["lowest", "path"])
@pytest.mark.parametrize("scenario", ["leak T1", "leak T2", "leak TLA", "pump_failure T1",
                                      "valve_stuck_open V2 + leak T3"])
def test_anytime_mpc_at_64_is_horizon_one_and_at_64_plus_64_squared_horizon_two(scenario, cost):
    def trial(**params):
        run = simulate(registry.build("mpc", mpc_cost=cost, **params), scenario)
        return [(d.action, d.model_evaluations) for d in run.decisions]
    assert trial(evaluation_budget=64) == trial(horizon=1)
    assert trial(evaluation_budget=64 + 64 * 64) == trial(horizon=2)


class EndingTableModel(TableModel):
    """The table model whose states end (are at the goal) but those named in ``going``."""

    def __init__(self, costs, going):
        super().__init__(costs)
        self.going = going
        self.evaluations = 0

    def __call__(self, levels, valves, start=0.0):
        children = super().__call__(levels, valves)
        self.evaluations += children.size // 6
        return children

    def ended(self, levels, start=0.0):
        return ~np.isin(levels[:, 2], list(self.going))


@pytest.mark.parametrize("budget, depth", [(191, 2), (192, 3), (5000, 3)])
def test_a_budget_deepens_the_search_by_whole_levels_that_fit(budget, depth):
    # Only the state of action 0 goes on (name 1), and below it only that of its action 0
    # (name 65): each level is 64 evaluations. The third level reaches D = 0.5 from first
    # action 0; without it, first action 9 is best (D = 1). 191 leaves 63 for the third
    # level: none of it is searched.
    costs = {(0, a): 5.0 for a in range(64)} | {(0, 9): 1.0, (65, 12): 0.5}
    predict = EndingTableModel(costs, going={1, 65})
    action = plan(np.zeros(6), predict, MpcConfig(horizon=1), np.random.default_rng(0), budget)
    assert predict.evaluations == 64 * depth
    assert action == (0 if depth == 3 else 9)



class GraphModel:
    """A made-up model of named states: ``moves[(state, action)]`` names the state a move
    leads to (any other move: a state of its own, D = 100) and ``d[state]`` its D. A name
    is in TLA and TRA (which cancel in D), its D in T3: two moves to one name lead to equal
    levels, as two paths to one state do."""

    period = 1.0

    def __init__(self, moves, d):
        self.moves, self.d = moves, d

    def __call__(self, levels, valves, start=0.0):
        parents = np.broadcast_to(levels, valves.shape)[..., 2]
        names = np.vectorize(lambda p, a: self.moves.get((int(p), int(a)), 1000 + p * 64 + a))(
            parents, model.action_index(valves))
        children = np.zeros(valves.shape)
        children[..., 2] = children[..., 3] = names
        children[..., 4] = -np.vectorize(lambda n: self.d.get(int(n), 100.0))(names) / 2
        return children

    def ended(self, levels, start=0.0):
        return np.zeros(len(levels), dtype=bool)


def test_a_repeated_state_keeps_its_own_path_under_the_path_cost():
    # Actions 3 and 10 lead to A (D = 2) and B (D = 1), both then to C (D = 1), whose best
    # child has D = 1.5; action 5 goes through three states of D = 1.2. Worst along the
    # best paths: 3 -> 2, 10 -> 1.5, 5 -> 1.2. C is searched once, below A (the lower
    # first action); B's path to it still counts, and with C's own D in place of what lies
    # below it, 10 would cost 1 and win.
    moves = {(0, 3): 1, (0, 10): 2, (0, 5): 5, (1, 0): 3, (2, 0): 3, (3, 0): 4,
             (5, 0): 6, (6, 0): 7}
    d = {1: 2.0, 2: 1.0, 3: 1.0, 4: 1.5, 5: 1.2, 6: 1.2, 7: 1.2}

    def chosen(cost):
        return plan(np.zeros(6), GraphModel(moves, d), MpcConfig(horizon=3, cost=cost),
                    np.random.default_rng(0))
    assert chosen("path") == 5
    assert chosen("lowest") == 3  # D = 1 below both 3 and 10: the lower action
