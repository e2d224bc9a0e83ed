"""A learning controller whose value depends on the state: a small neural Q-network trained
ahead by fitted Q iteration with experience replay (the paper's future work), on every
fault class, told the diagnosis.

The paper's linear Q, ``w . phi(s, a)`` with ``phi_i = T_i (1 + a_i) / 200``, opens valve i
iff ``w_i > 0`` whatever the state, so its greedy policy is one fixed valve setting. Here

    Q(s, a) = net(x(s, a)),  x = [f(z, a) / 100, z / 100, a, told(d),
                                   D(f(z, a)) / 50, R(z, f(z, a)), sigma * 10, k / 30]

where ``z`` are the levels the controller is shown, ``f`` the diagnosed model's next state
(the 64 look-aheads it evaluates per decision, as MPC at N = 1 does; the model core's for
every fault class), ``told(d)`` the diagnosis ``d`` it is told (``told_features``: each
fault's class, component and size as grown now, and the rate of those that grow, sensor
faults included), ``sigma`` the sensor noise it is told and ``k`` the trial's time (its
step at the paper's period): a two-layer tanh network that can represent values depending
on the levels, the faults, the noise and the time left. It was trained at the paper's
period; at another its look-ahead is one control period and its inputs are ones it was
not trained on. It spends its 64 evaluations a decision whatever the budget: it cannot use
more. It refuses no scenario: every kind the fault parser reads is among its training
draws (three faults at once, or a magnitude outside the drawn ranges, it meets untrained).

Training (``train``), offline and seeded: episodes on the plant's own model (``FuelPlant``)
with a scenario of a fault class drawn from ``FAMILIES`` (``training_scenario``: component,
magnitude, onset and ramp drawn too), told the truth, and the sensor noise from
``noise_sigmas``; rewards are the paper's R on the true next state (what the environment
pays, as in ``gym_env``); every transition goes to a replay buffer; each iteration fits the
network to the targets ``r + gamma * max_a' Q_prev(s', a')`` (0 after the trial's end)
over the whole buffer in mini-batches (Adam), then adds episodes played epsilon-greedily
by the new network. The first episodes are played by a random policy, by the one-step
imbalance minimiser and by all_open (off-policy data: the learner is told nothing but the
transitions). After each iteration the greedy policy plays validation trials whose
scenarios and plant seeds (from 10^6; training's from 2 x 10^6) no campaign uses; the
network with the best validation score is kept. The weights are a small ``.npz``
(``train_neural_rl`` writes it; the packaged file's command and statistics are in its
metadata and in docs/beyond.md).
"""
from __future__ import annotations

import functools
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from c130_fuel_sim import faults, metrics, model, ties
from c130_fuel_sim.plant import FuelPlant, NoiseSpec

from .controller import Controller, Decision

PACKAGED_WEIGHTS = Path(__file__).parent / "data" / "neural_rl.npz"
#: Trial times are scaled by this in the features (a trial lasts 25-31 time units).
STEP_SCALE = 30.0
#: Growth rates are scaled by this in the features: a fault that grows to its full size in
#: this time (the wear campaign's middle ramp) has rate 1 times its full size.
RAMP_SCALE = 10.0
#: Plant seeds: validation trials from here, training episodes from twice it; campaigns
#: use their seed plus the trial number (small numbers), so no trial is seen in training.
VALIDATION_SEED = 1_000_000
TRAINING_SEEDS = (2 * VALIDATION_SEED, 2**31 - 1)
#: The columns of ``faults.FEATURES_PER_COMPONENT`` whose faults can grow (a degraded
#: pump shares the pump failure's column): the growth rates of the diagnosis.
GROWING_COLUMNS = tuple(i for i, kind in enumerate(faults.FEATURES_PER_COMPONENT)
                        if kind in faults.GROWING_KINDS or kind == "pump_failure")
N_TOLD = faults.N_FEATURES + model.N_TANKS * len(GROWING_COLUMNS)


@functools.lru_cache(maxsize=1024)
def told_features(known: model.Scenario) -> np.ndarray:
    """The diagnosis a decision is told, as a vector (``N_TOLD``): ``known`` are the faults
    present now, sensor faults included, as ``Scenario.known_at`` gives them (time 0 is
    now). First ``faults.features`` of each fault grown as it is now (``phi`` times its
    full size: a leak in T2 with F = 8 half grown is 0.5 in T2's leak column), then, for
    each component and kind that can grow, the rate it is growing at (its full size times
    ``RAMP_SCALE / ramp`` while it grows, 0 once grown or for an abrupt fault).

    Read-only and remembered by scenario: a prognosis asks it at every control period
    ahead, for the same few diagnoses in every prognosis of a trial (7% of a prognosis's
    time under this controller when it was worked out anew each time)."""
    now = np.zeros(faults.N_FEATURES)
    rate = np.zeros(faults.N_FEATURES)
    for fault in known.faults:
        full = faults.features(model.Scenario((fault,)))
        grown = faults.growth(fault, 0.0)
        now += grown * full
        if grown < 1.0:
            rate += full * (RAMP_SCALE / fault.ramp)
    growing = rate.reshape(model.N_TANKS, -1)[:, list(GROWING_COLUMNS)]
    told = np.concatenate([now, growing.ravel()])
    told.flags.writeable = False
    return told


N_FEATURES = 3 * model.N_TANKS + N_TOLD + 4


def features(shown, after, actions, told, sigma, step) -> np.ndarray:
    """x(s, a) for a batch: ``shown`` (B, 6), ``after`` (B, A, 6) the model's next states
    under ``actions`` (broadcast to ``after``: the valves of each), ``told`` (B, N_TOLD),
    ``sigma``, ``step`` (B,). Returns (B, A, N_FEATURES), each part written in its place
    (no broadcast copies to join: a forward simulation builds these at every control
    period)."""
    n = model.N_TANKS
    x = np.empty(after.shape[:2] + (N_FEATURES,))
    x[..., :n] = after / model.FULL_LEVEL
    x[..., n:2 * n] = shown[:, None, :] / model.FULL_LEVEL
    x[..., 2 * n:3 * n] = actions
    x[..., 3 * n:3 * n + N_TOLD] = np.asarray(told, dtype=float)[:, None, :]
    x[..., -4] = model.imbalance(after) / 50.0
    x[..., -3] = model.reward(after)
    x[..., -2] = (np.asarray(sigma, dtype=float) * 10.0)[:, None]
    x[..., -1] = (np.asarray(step, dtype=float) / STEP_SCALE)[:, None]
    return x


def look_ahead(shown, effects, tally: list[int] | None = None) -> np.ndarray:
    """The diagnosed model's next state for each of the 64 actions: (B, 64, 6), from the
    effects (B, 5, 6) of the faults known at each state; adds the single-state model steps
    it took to ``tally[0]``."""
    if tally is not None:
        tally[0] += len(shown) * len(model.ACTIONS)
    return model.step(shown[:, None, :], model.ACTIONS[None], np.asarray(effects)[:, None])


def told_at(scenario: model.Scenario, time: float) -> tuple[np.ndarray, np.ndarray]:
    """What a controller told ``scenario`` (the truth) knows at ``time``: its features
    (``told_features``) and the effects its look-ahead predicts with."""
    known = scenario.known_at(time)
    return told_features(known), known.actuation().effects(0)


class QNetwork:
    """Two tanh layers and a linear output, with Adam; float64 throughout, so a seed and
    the same data give the same weights on every machine numpy runs on."""

    def __init__(self, hidden: int = 64, rng: np.random.Generator | None = None,
                 params: list[np.ndarray] | None = None):
        if params is None:
            rng = rng or np.random.default_rng(0)
            sizes = (N_FEATURES, hidden, hidden, 1)
            params = []
            for n_in, n_out in zip(sizes[:-1], sizes[1:]):
                params += [rng.normal(0.0, 1.0 / np.sqrt(n_in), (n_in, n_out)), np.zeros(n_out)]
        self.params = params
        self._moments = [(np.zeros_like(p), np.zeros_like(p)) for p in params]
        self._updates = 0

    def copy(self) -> QNetwork:
        return QNetwork(params=[p.copy() for p in self.params])

    def _layers(self, x):
        # x keeps its leading axes: numpy multiplies each (64, N_FEATURES) block of a batch
        # of states apart. One product for all of them (x as (B * 64, N_FEATURES)) gives
        # the same bits but runs OpenBLAS on both cores: on this shared 2-core machine it
        # cost 12 times the CPU of a batch of eight (docs/performance.md, "The prognoser").
        w0, b0, w1, b1, w2, b2 = self.params
        h0 = x @ w0
        h0 += b0
        h1 = np.tanh(h0, out=h0) @ w1
        h1 += b1
        np.tanh(h1, out=h1)
        return h0, h1, (h1 @ w2 + b2)[..., 0]

    def __call__(self, x) -> np.ndarray:
        return self._layers(x)[2]

    def fit_batch(self, x, target, learning_rate: float) -> float:
        """One Adam step on the mean squared error; returns the loss before it."""
        h0, h1, out = self._layers(x)
        w0, b0, w1, b1, w2, b2 = self.params
        g_out = 2.0 * (out - target)[:, None] / len(target)
        g_h1 = (g_out @ w2.T) * (1.0 - h1 ** 2)
        g_h0 = (g_h1 @ w1.T) * (1.0 - h0 ** 2)
        grads = [x.T @ g_h0, g_h0.sum(0), h0.T @ g_h1, g_h1.sum(0), h1.T @ g_out, g_out.sum(0)]
        self._updates += 1
        for param, grad, (m, v) in zip(self.params, grads, self._moments):
            m *= 0.9
            m += 0.1 * grad
            v *= 0.999
            v += 0.001 * grad ** 2
            m_hat = m / (1.0 - 0.9 ** self._updates)
            v_hat = v / (1.0 - 0.999 ** self._updates)
            param -= learning_rate * m_hat / (np.sqrt(v_hat) + 1e-8)
        return float(np.mean((out - target) ** 2))

    def save(self, path, meta: dict) -> None:
        np.savez(path, *self.params, meta=json.dumps(meta, sort_keys=True))

    @classmethod
    def load(cls, path) -> tuple[QNetwork, dict]:
        with np.load(path, allow_pickle=False) as data:
            params = [data[f"arr_{i}"] for i in range(6)]
            meta = json.loads(str(data["meta"]))
        if params[0].shape[0] != N_FEATURES:
            raise ValueError(f"{path}: the network takes {params[0].shape[0]} features, this "
                             f"version computes {N_FEATURES}; train it again")
        return cls(params=params), meta


class NeuralRL(Controller):
    """Greedy on the trained Q-network, told the diagnosis (every fault class, sensor
    faults included) and the sensor noise."""

    name = "neural_rl"

    def __init__(self, network: QNetwork, **kwargs):
        self.network = network
        super().__init__(**kwargs)

    def least_decision(self) -> tuple[int, str]:
        return len(model.ACTIONS), "the 64 look-aheads its features hold"

    def act(self, measured, step_index: int) -> Decision:
        self.now = self.time(step_index)
        return super().act(measured, step_index)

    def choose(self, measured):
        return int(self._greedy(measured[None, :], self.predict, self.now)[0])

    def policy(self, levels, step_index, rng):
        predict = self.prediction_model(self.known_fault(step_index), rng)
        return self._greedy(np.asarray(levels, dtype=float), predict, self.time(step_index))

    def _greedy(self, shown, predict, now: float) -> np.ndarray:
        """The greedy action of each state (B, 6): 64 evaluations a state."""
        after = predict(shown[:, None, :], model.ACTIONS[None])
        sigma = self.noise.sigma if self.noise.mode == "sensor" else 0.0
        batch = len(shown)
        told = np.broadcast_to(told_features(self.diagnosis.known_at(now)), (batch, N_TOLD))
        x = features(shown, after, model.ACTIONS[None], told, [sigma] * batch, [now] * batch)
        return ties.lowest_each(-self.network(x))


@dataclass(frozen=True)
class TrainingConfig:
    gamma: float = 0.75
    """Table 1's discount."""
    hidden: int = 64
    learning_rate: float = 1e-3
    iterations: int = 40
    seed_episodes: int = 300
    """Episodes of each seeding policy (random; the imbalance minimiser and all_open, each
    with 30% random actions)."""
    episodes_per_iteration: int = 100
    epochs: int = 4
    batch: int = 256
    epsilon: float = 0.2
    noise_sigmas: tuple[float, ...] = (0.0, 0.05, 0.1)
    validation_trials: int = 20
    """Per noise level, the ``FAMILIES`` in turn."""


#: The fault classes training episodes draw from (``training_scenario``), and how often:
#: leaks twice as often as the rest (the paper's faults, and the first fault of every
#: double), a double fault being a leak beside one of the single classes but none.
FAMILIES = ("none", "leak", "pump_failure", "pump_degraded", "valve_stuck_closed",
            "valve_stuck_open", "valve_degraded", "sensor_bias", "sensor_stuck", "double")
FAMILY_WEIGHTS = np.array([1, 2, 1, 1, 1, 1, 1, 1, 1, 1]) / 11.0
#: Ramps of a kind that grows (0: abrupt; the wear campaign's), and onsets (time).
RAMPS = (0.0, 5.0, 10.0, 20.0)
ONSETS = (0.0, 0.0, 4.0, 8.0)


def _single(kind: str, rng: np.random.Generator) -> str:
    spec = faults.KIND_BY_NAME[kind]
    words = [kind, spec.components[int(rng.integers(model.N_TANKS))]]
    magnitude = {"leak": lambda: 8.0 * 2.0 ** rng.uniform(-1.0, 1.0),
                 "pump_degraded": lambda: rng.uniform(0.0, 1.0),
                 "valve_degraded": lambda: rng.uniform(0.05, 0.95),
                 "sensor_bias": lambda: rng.choice((-1.0, 1.0)) * rng.uniform(2.0, 20.0)}
    if kind in magnitude:
        words.append(f"{spec.magnitude}={round(float(magnitude[kind]()), 2)}")
    onset = float(rng.choice(ONSETS))
    if onset:
        words.append(f"onset={onset:g}")
    ramp = float(rng.choice(RAMPS)) if spec.grows else 0.0
    if ramp:
        words.append(f"ramp={ramp:g}")
    return " ".join(words)


def training_scenario(rng: np.random.Generator, family: str) -> model.Scenario:
    """A scenario of ``family`` drawn from ``rng``: a random component; a leak's F
    log-uniform in [4, 16] (the faults campaign's range, the paper's 8 in the middle), a
    degraded pump's c in [0, 1], a degraded valve's k in [0.05, 0.95], a sensor's bias of
    either sign and 2-20 level units; an onset from ``ONSETS`` and, for a kind that grows,
    a ramp from ``RAMPS``."""
    if family == "none":
        return model.NO_FAULT
    if family != "double":
        return model.parse(_single(family, rng))
    other = str(rng.choice([f for f in FAMILIES if f not in ("none", "leak", "double")]))
    return model.parse(f"{_single('leak', rng)} + {_single(other, rng)}")


@dataclass
class Transition:
    shown: list = field(default_factory=list)
    told: list = field(default_factory=list)
    effects: list = field(default_factory=list)
    sigma: list = field(default_factory=list)
    step: list = field(default_factory=list)
    action: list = field(default_factory=list)
    reward: list = field(default_factory=list)
    next_shown: list = field(default_factory=list)
    next_told: list = field(default_factory=list)
    next_effects: list = field(default_factory=list)
    done: list = field(default_factory=list)

    def __len__(self):
        return len(self.action)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in asdict(self).items()}


def _greedy(network: QNetwork, tally=None):
    def policy(shown, told, effects, sigma, step, rng):
        x = features(shown[None], look_ahead(shown[None], effects[None], tally),
                     model.ACTIONS[None], told[None], [sigma], [step])
        return ties.lowest(-network(x)[0])
    return policy


def _imbalance_minimiser(tally):
    def policy(shown, told, effects, sigma, step, rng):
        return ties.lowest(model.imbalance(look_ahead(shown[None], effects[None], tally)[0]))
    return policy


def _all_open(shown, told, effects, sigma, step, rng):
    return len(model.ACTIONS) - 1


def _with_exploration(policy, epsilon):
    def explore(shown, told, effects, sigma, step, rng):
        if rng.random() < epsilon:
            return int(rng.integers(len(model.ACTIONS)))
        return policy(shown, told, effects, sigma, step, rng)
    return explore


def _play(buffer: Transition, episodes: int, policy, config: TrainingConfig,
          rng: np.random.Generator) -> None:
    for _ in range(episodes):
        scenario = training_scenario(rng, str(rng.choice(FAMILIES, p=FAMILY_WEIGHTS)))
        sigma = float(rng.choice(config.noise_sigmas))
        plant = FuelPlant(NoiseSpec(sigma), scenario=scenario,
                          seed=int(rng.integers(*TRAINING_SEEDS)))
        shown = plant.measure()
        told, effects = told_at(scenario, plant.time)
        while not plant.done:
            step = plant.step_index
            action = policy(shown, told, effects, sigma, step, rng)
            plant.step(model.ACTIONS[action])
            following = plant.measure()
            next_told, next_effects = told_at(scenario, plant.time)
            for name, value in (("shown", shown), ("told", told), ("effects", effects),
                                ("sigma", sigma), ("step", step), ("action", action),
                                ("reward", float(model.reward(plant.levels))),
                                ("next_shown", following), ("next_told", next_told),
                                ("next_effects", next_effects), ("done", plant.done)):
                getattr(buffer, name).append(value)
            shown, told, effects = following, next_told, next_effects


def validation_scenarios(config: TrainingConfig) -> list[model.Scenario]:
    """The scenarios of the validation trials of one noise level: trial i is of family
    ``FAMILIES[i % 10]``, drawn from seed ``VALIDATION_SEED + i``."""
    return [training_scenario(np.random.default_rng(VALIDATION_SEED + trial),
                              FAMILIES[trial % len(FAMILIES)])
            for trial in range(config.validation_trials)]


def validation_score(network: QNetwork, config: TrainingConfig, tally=None) -> float:
    """Mean maximum imbalance of the greedy policy over the validation trials of every
    noise level (plant seeds from ``VALIDATION_SEED``, never a campaign's)."""
    policy, scores = _greedy(network, tally), []
    for sigma in config.noise_sigmas:
        for trial, scenario in enumerate(validation_scenarios(config)):
            plant = FuelPlant(NoiseSpec(sigma), scenario=scenario, seed=VALIDATION_SEED + trial)
            levels = [plant.levels.copy()]
            while not plant.done:
                told, effects = told_at(scenario, plant.time)
                action = policy(plant.measure(), told, effects, sigma, plant.step_index, None)
                levels.append(plant.step(model.ACTIONS[action]))
            scores.append(metrics.max_imbalance(metrics.imbalance_series(levels)))
    return float(np.mean(scores))


#: Transitions whose next states' 64 look-aheads are valued at once (bounds the memory).
_CHUNK = 4096


def _targets(network: QNetwork, data: dict[str, np.ndarray], gamma: float,
             tally) -> np.ndarray:
    """``r + gamma * max_a' Q(s', a')`` of every transition, 0 after the trial's end."""
    best = np.empty(len(data["action"]))
    for start in range(0, len(best), _CHUNK):
        part = slice(start, start + _CHUNK)
        shown = data["next_shown"][part]
        best[part] = network(features(
            shown, look_ahead(shown, data["next_effects"][part], tally), model.ACTIONS[None],
            data["next_told"][part], data["sigma"][part], data["step"][part] + 1)).max(axis=1)
    return data["reward"] + gamma * ~data["done"] * best


def train(config: TrainingConfig = TrainingConfig(), seed: int = 0,
          progress=None) -> tuple[QNetwork, dict]:
    """The network with the best validation score, and what its training did."""
    rng = np.random.default_rng(seed)
    network = QNetwork(config.hidden, rng)
    buffer, tally = Transition(), [0]
    for policy, epsilon in ((_all_open, 1.0), (_imbalance_minimiser(tally), 0.3),
                            (_all_open, 0.3)):
        _play(buffer, config.seed_episodes, _with_exploration(policy, epsilon), config, rng)
    best, best_score, best_iteration, history = network.copy(), float("inf"), -1, []
    for iteration in range(config.iterations):
        data = buffer.arrays()
        valves = model.ACTIONS[data["action"]]
        tally[0] += len(buffer)
        after = model.step(data["shown"], valves, data["effects"])
        x = features(data["shown"], after[:, None], valves[:, None], data["told"],
                     data["sigma"], data["step"])[:, 0]
        target = _targets(network, data, config.gamma, tally)
        for _ in range(config.epochs):
            order = rng.permutation(len(buffer))
            for start in range(0, len(order), config.batch):
                chosen = order[start:start + config.batch]
                loss = network.fit_batch(x[chosen], target[chosen], config.learning_rate)
        score = validation_score(network, config, tally)
        history.append({"iteration": iteration, "transitions": len(buffer),
                        "loss": loss, "validation": score})
        if score < best_score:
            best, best_score, best_iteration = network.copy(), score, iteration
        if progress:
            progress(history[-1])
        _play(buffer, config.episodes_per_iteration,
              _with_exploration(_greedy(network, tally), config.epsilon), config, rng)
    return best, {"config": asdict(config), "seed": seed, "best_iteration": best_iteration,
                  "validation_max_imbalance": best_score, "history": history,
                  "transitions": len(buffer), "model_evaluations": tally[0]}


def load_controller_network(path: str = "") -> QNetwork:
    """The network of a weights file ('' for the packaged one)."""
    return QNetwork.load(path or PACKAGED_WEIGHTS)[0]
