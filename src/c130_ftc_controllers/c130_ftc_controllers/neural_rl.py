"""A learning controller whose value depends on the state: a small neural Q-network trained
ahead by fitted Q iteration with experience replay (the paper's future work).

The paper's linear Q, ``w . phi(s, a)`` with ``phi_i = T_i (1 + a_i) / 200``, opens valve i
iff ``w_i > 0`` whatever the state, so its greedy policy is one fixed valve setting. Here

    Q(s, a) = net(x(s, a)),  x = [f(z, a) / 100, z / 100, a, fault one-hot,
                                   D(f(z, a)) / 50, R(z, f(z, a)), sigma * 10, k / 30]

where ``z`` are the levels the controller is shown, ``f`` the diagnosed model's next state
(the 64 look-aheads it evaluates per decision, as MPC at N = 1 does), ``sigma`` the sensor
noise it is told and ``k`` the trial's time (its step at the paper's period): a two-layer
tanh network that can represent values depending on the levels, the fault, the noise and
the time left. It was trained at the paper's period; at another its look-ahead is one
control period and its inputs are ones it was not trained on. It spends its 64
evaluations a decision whatever the budget: it cannot use more.

Training (``train``), offline and seeded: episodes on the plant's own model (``FuelPlant``)
with the fault drawn from 0-6 and the sensor noise from ``noise_sigmas``; rewards are the
paper's R on the true next state (what the environment pays, as in ``gym_env``); every
transition goes to a replay buffer; each iteration fits the network to the targets
``r + gamma * max_a' Q_prev(s', a')`` (0 after the trial's end) over the whole buffer in
mini-batches (Adam), then adds episodes played epsilon-greedily by the new network. The
first episodes are played by a random policy and by the one-step imbalance minimiser
(off-policy data: the learner is told nothing but the transitions). After each iteration
the greedy policy plays validation trials whose plant seeds (from 10^6; training's from
2 x 10^6) no campaign uses;
the network with the best validation score is kept. The weights are a small ``.npz``
(``train_neural_rl`` writes it; the packaged file's command and statistics are in its
metadata and in docs/beyond.md).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from c130_fuel_sim import metrics, model, ties
from c130_fuel_sim.plant import FuelPlant, NoiseSpec

from .controller import Controller, Decision

PACKAGED_WEIGHTS = Path(__file__).parent / "data" / "neural_rl.npz"
#: Trial times are scaled by this in the features (a trial lasts 25-31 time units).
STEP_SCALE = 30.0
#: Plant seeds: validation trials from here, training episodes from twice it; campaigns
#: use their seed plus the trial number (small numbers), so no trial is seen in training.
VALIDATION_SEED = 1_000_000
TRAINING_SEEDS = (2 * VALIDATION_SEED, 2**31 - 1)


def features(shown, after, fault, sigma, step) -> np.ndarray:
    """x(s, a) for a batch: ``shown`` (B, 6), ``after`` (B, 64, 6) the model's next states,
    ``fault``, ``sigma``, ``step`` (B,). Returns (B, 64, N_FEATURES)."""
    batch, n_actions = after.shape[:2]
    wide = (batch, n_actions)
    parts = [after / model.FULL_LEVEL,
             np.broadcast_to(shown[:, None, :] / model.FULL_LEVEL, after.shape),
             np.broadcast_to(model.ACTIONS[None], after.shape),
             np.broadcast_to(np.eye(model.N_TANKS + 1)[fault][:, None, :],
                             wide + (model.N_TANKS + 1,)),
             (model.imbalance(after) / 50.0)[..., None],
             model.reward(after)[..., None],
             np.broadcast_to((np.asarray(sigma, dtype=float) * 10.0)[:, None, None], wide + (1,)),
             np.broadcast_to((np.asarray(step, dtype=float) / STEP_SCALE)[:, None, None],
                             wide + (1,))]
    return np.concatenate(parts, axis=-1)


N_FEATURES = 3 * model.N_TANKS + model.N_TANKS + 1 + 4


def look_ahead(shown, fault, tally: list[int] | None = None) -> np.ndarray:
    """The diagnosed model's next state for each of the 64 actions: (B, 64, 6); adds the
    single-state model steps it took to ``tally[0]``."""
    if tally is not None:
        tally[0] += len(shown) * len(model.ACTIONS)
    effects = np.repeat(model.NOMINAL_EFFECTS[None], len(shown), axis=0)
    leaking = np.asarray(fault) > 0
    effects[leaking, model.DRAIN, np.asarray(fault)[leaking] - 1] = \
        1.0 / model.DEFAULT_LEAK_CONSTANT
    return model.step(shown[:, None, :], model.ACTIONS[None], effects[:, None])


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
        w0, b0, w1, b1, w2, b2 = self.params
        h0 = np.tanh(x @ w0 + b0)
        h1 = np.tanh(h0 @ w1 + b1)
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
    """Greedy on the trained Q-network, told the diagnosed fault and the sensor noise."""

    name = "neural_rl"

    def __init__(self, network: QNetwork, **kwargs):
        self.network = network
        super().__init__(**kwargs)

    def refusal(self, scenario):
        if scenario.paper_dynamics:
            return ""
        return (f"neural_rl was trained on the paper's faults (none, or one leak) and does "
                f"not act on {str(scenario)!r}")

    def known_fault(self, step_index: int):
        """What it predicts with: the diagnosis, or, where a diagnoser names mid-trial
        what it was not trained on, the leak it was (if any), saying so once."""
        known = super().known_fault(step_index)
        if known.paper_dynamics:
            return known
        kept = model.Scenario((known.leak,) if known.leak else ())
        self.notes.add(f"{self.name} acts on '{kept}' of the diagnosed '{known}': it was "
                       "not trained on the rest")
        return kept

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
        x = features(shown, after, [predict.scenario.paper_fault] * batch, [sigma] * batch,
                     [now] * batch)
        return ties.lowest_each(-self.network(x))


@dataclass(frozen=True)
class TrainingConfig:
    gamma: float = 0.75
    """Table 1's discount."""
    hidden: int = 64
    learning_rate: float = 1e-3
    iterations: int = 25
    seed_episodes: int = 300
    """Episodes of each seeding policy (random; the imbalance minimiser, 30% random)."""
    episodes_per_iteration: int = 100
    epochs: int = 4
    batch: int = 256
    epsilon: float = 0.2
    noise_sigmas: tuple[float, ...] = (0.0, 0.05, 0.1)
    validation_trials: int = 14
    """Per noise level, faults 0-6 in turn."""


@dataclass
class Transition:
    shown: list = field(default_factory=list)
    fault: list = field(default_factory=list)
    sigma: list = field(default_factory=list)
    step: list = field(default_factory=list)
    action: list = field(default_factory=list)
    reward: list = field(default_factory=list)
    next_shown: list = field(default_factory=list)
    done: list = field(default_factory=list)

    def __len__(self):
        return len(self.action)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in asdict(self).items()}


def _greedy(network: QNetwork, tally=None):
    def policy(shown, fault, sigma, step, rng):
        x = features(shown[None], look_ahead(shown[None], [fault], tally), [fault], [sigma],
                     [step])
        return ties.lowest(-network(x)[0])
    return policy


def _imbalance_minimiser(tally):
    def policy(shown, fault, sigma, step, rng):
        return ties.lowest(model.imbalance(look_ahead(shown[None], [fault], tally)[0]))
    return policy


def _with_exploration(policy, epsilon):
    def explore(shown, fault, sigma, step, rng):
        if rng.random() < epsilon:
            return int(rng.integers(len(model.ACTIONS)))
        return policy(shown, fault, sigma, step, rng)
    return explore


def _play(buffer: Transition, episodes: int, policy, config: TrainingConfig,
          rng: np.random.Generator) -> None:
    for _ in range(episodes):
        fault = int(rng.integers(model.N_TANKS + 1))
        sigma = float(rng.choice(config.noise_sigmas))
        plant = FuelPlant(NoiseSpec(sigma), scenario=model.paper_scenario(fault),
                          seed=int(rng.integers(*TRAINING_SEEDS)))
        shown = plant.measure()
        while not plant.done:
            step = plant.step_index
            action = policy(shown, fault, sigma, step, rng)
            plant.step(model.ACTIONS[action])
            following = plant.measure()
            for name, value in (("shown", shown), ("fault", fault), ("sigma", sigma),
                                ("step", step), ("action", action),
                                ("reward", float(model.reward(plant.levels))),
                                ("next_shown", following), ("done", plant.done)):
                getattr(buffer, name).append(value)
            shown = following


def validation_score(network: QNetwork, config: TrainingConfig, tally=None) -> float:
    """Mean maximum imbalance of the greedy policy over the validation trials of every
    noise level (plant seeds from ``VALIDATION_SEED``, never a campaign's)."""
    policy, scores = _greedy(network, tally), []
    for sigma in config.noise_sigmas:
        for trial in range(config.validation_trials):
            fault = trial % (model.N_TANKS + 1)
            plant = FuelPlant(NoiseSpec(sigma), scenario=model.paper_scenario(fault),
                              seed=VALIDATION_SEED + trial)
            levels = [plant.levels.copy()]
            while not plant.done:
                action = policy(plant.measure(), fault, sigma, plant.step_index, None)
                levels.append(plant.step(model.ACTIONS[action]))
            scores.append(metrics.max_imbalance(metrics.imbalance_series(levels)))
    return float(np.mean(scores))


def train(config: TrainingConfig = TrainingConfig(), seed: int = 0,
          progress=None) -> tuple[QNetwork, dict]:
    """The network with the best validation score, and what its training did."""
    rng = np.random.default_rng(seed)
    network = QNetwork(config.hidden, rng)
    buffer, tally = Transition(), [0]
    for epsilon in (1.0, 0.3):
        _play(buffer, config.seed_episodes,
              _with_exploration(_imbalance_minimiser(tally), epsilon), config, rng)
    best, best_score, best_iteration, history = network.copy(), float("inf"), -1, []
    for iteration in range(config.iterations):
        data = buffer.arrays()
        rows = np.arange(len(buffer))
        x = features(data["shown"], look_ahead(data["shown"], data["fault"], tally),
                     data["fault"], data["sigma"], data["step"])[rows, data["action"]]
        following = features(data["next_shown"],
                             look_ahead(data["next_shown"], data["fault"], tally),
                             data["fault"], data["sigma"], data["step"] + 1)
        target = data["reward"] + config.gamma * ~data["done"] * network(following).max(axis=1)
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
