"""A controller closing the loop on the plant in this process: the one in-process harness
that the campaign's in-process twin, the tests and the benchmarks all run.

It seeds, resets and informs the controller exactly as the controller node does over DDS
(reset with ``trial_seed(controller seed, plant seed)``, each fault of the diagnosis
effective from its onset plus the detection delay), so a lockstep trial through the graph
produces this trajectory value for value.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from c130_fuel_sim import model
from c130_fuel_sim.plant import Applied, FuelPlant, NoiseSpec, run_trial
from c130_fuel_sim.scenarios import diagnosed

from .controller import Controller, Decision, trial_seed
from .diagnoser import Diagnoser, Diagnosis
from .estimator import LevelEstimator

if TYPE_CHECKING:  # gymnasium is imported only by who runs an environment
    import gymnasium

    from c130_fuel_sim.gym_env import C130FuelEnv


@dataclass
class ClosedLoopRun:
    true_levels: np.ndarray
    """(substeps + 1, 6): the initial state and the state after every substep."""
    measured_levels: np.ndarray
    """(K + 1, 6): what the sensors read at each state, the final one included (the plant
    node publishes it too; no controller acts on it)."""
    shown_levels: np.ndarray
    """(K + 1, 6): what the controller was shown: the measurement, or the estimate of it
    (the estimator node estimates the final state too)."""
    valves: np.ndarray
    """(substeps, 6): the configuration applied in each substep."""
    decisions: list[Decision]
    decision_ms: np.ndarray
    """Wall time of each ``act`` call, as the node measures it."""
    refused: str = ""
    """Why the controller refused the trial's diagnosed scenario (``Controller.refusal``;
    '' if it acted): then the run holds the initial state alone, as the graph's plant
    publishes it before the controller's refusal ends the trial."""
    diagnoses: list[Diagnosis] = field(default_factory=list)
    """With a diagnoser: what it said at the trial's start (decided step -1) and after
    each measurement, the final one included, as its node publishes them."""
    applied: list[Applied] = field(default_factory=list)
    """What became of each command: the time it was decided and the time it applied
    from (model.md's command delay and charged compute)."""
    plant_dt: float = 1.0
    control_period: float = 1.0


def simulate(controller: Controller, scenario: model.Scenario | str | int,
             noise: NoiseSpec = NoiseSpec(), plant_seed: int = 0, controller_seed: int = 0,
             dt: float = 1.0, detection_delay: int = 0,
             diagnosed_fault: model.Scenario | str | int = -1,
             estimator: LevelEstimator | None = None, diagnoser: Diagnoser | None = None, *,
             control_period: float | None = None, command_delay: float = 0.0,
             compute_scale: float = 0.0, diagnosis_wait: bool = False) -> ClosedLoopRun:
    """One trial of ``scenario`` (a Scenario, a scenario string or a paper number).
    ``diagnosed_fault``: -1 tells the controller the true scenario, -2 its neighbour's,
    ``nominal`` its default magnitudes, or a scenario (the fault injector's parameters of
    the same names). With an ``estimator`` the controller is shown its estimate of each
    measurement, as the estimator node does. With a ``diagnoser``, the controller and the
    estimator are told what it finds instead (no fault until it speaks): its diagnosis
    after the measurement of step k, from step k + 1 on, as the graph's nodes take it
    (from step k itself with ``diagnosis_wait``: the estimator and the controller wait for
    it). A controller that refuses the scenario takes no step (``refused`` says why).

    Time (model.md): the plant takes substeps of ``dt`` and is measured every
    ``control_period`` (None: ``dt``); each command applies ``command_delay`` after its
    measurement, plus ``compute_scale`` times the controller's decision time in seconds
    (charged compute: then the run is not reproducible to the bit). The oracle's
    ``detection_delay`` counts control periods."""
    scenario = model.parse(scenario)
    controller.reset(trial_seed(controller_seed, plant_seed))
    plant = FuelPlant(noise=noise, plant_dt=dt, scenario=scenario, seed=plant_seed,
                      control_period=control_period)
    if diagnoser is None:
        known = diagnosed(scenario, diagnosed_fault).delayed(
            detection_delay * plant.period)
    else:
        diagnoser.reset()
        known = diagnoser.told.scenario
    refused = controller.refusal(known)
    controller.diagnose(known)
    if estimator is not None:
        estimator.reset()
        estimator.diagnose(known)
    decisions, times, shown = [], [], []
    told = [diagnoser.told] if diagnoser is not None else []
    measured_at = [0]  # the substep of each measurement, after a 0 before the first

    def since() -> np.ndarray:
        """The valves applied in each substep since the measurement before the last (none
        for the first), as the estimator and diagnoser nodes pair them from /fuel/valves."""
        return np.array(plant.valve_series[measured_at[-2]:measured_at[-1]]).reshape(
            -1, model.N_TANKS)

    def diagnose(measured: np.ndarray, step_index: int) -> None:
        """The diagnoser's word on the measurement, and what it tells the others."""
        if diagnoser is None:
            return
        told.append(diagnoser.observe(measured, since(), step_index))
        if told[-1].changed:
            controller.diagnose(told[-1].scenario)
            if estimator is not None:
                estimator.diagnose(told[-1].scenario)

    def sense(measured: np.ndarray, step_index: int) -> np.ndarray:
        """What the controller is shown (after the diagnoser's word on the measurement,
        when it waits for it)."""
        measured_at.append(plant.substep)
        if diagnosis_wait:
            diagnose(measured, step_index)
        seen = measured if estimator is None \
            else estimator.estimate(measured, since(), step_index)
        shown.append(seen)
        return seen

    def policy(measured: np.ndarray, step_index: int) -> np.ndarray:
        seen = sense(measured, step_index)
        started = time.perf_counter()
        decisions.append(controller.act(seen, step_index))
        times.append((time.perf_counter() - started) * 1e3)
        if not diagnosis_wait:
            diagnose(measured, step_index)
        return decisions[-1].valves

    def charged() -> float:
        return compute_scale * times[-1] / 1e3
    run = run_trial(plant, policy, max_steps=0 if refused else 10_000, delay=command_delay,
                    charged=charged)
    final = plant.measure()  # the same draw the plant node makes for its final state
    sense(final, plant.step_index)
    if not diagnosis_wait:
        diagnose(final, plant.step_index)
    return ClosedLoopRun(run["true_levels"], np.vstack([run["measured_levels"], final]),
                         np.array(shown), run["valves"], decisions, np.array(times), refused,
                         told, plant.commands, plant.plant_dt, plant.period)


def run_in_env(controller: Controller, env: gymnasium.Env, seed: int, controller_seed: int = 0,
               options: dict[str, Any] | None = None) -> dict[str, np.ndarray | float]:
    """A controller by name (``registry.build``) as a policy in the Gymnasium environment
    (``c130_fuel_sim.gym_env``), told the fault as the environment's observation tells it:
    the comparison of a trained agent with any controller, on the environment's terms.
    Returns the episode's true levels, actions and summed reward."""
    obs, info = env.reset(seed=seed, options=options)
    unwrapped = cast("C130FuelEnv", env.unwrapped)  # C130Fuel-v0 under its wrappers
    trial = unwrapped.plant
    if trial is None:
        raise RuntimeError("the environment has no trial after its reset")
    controller.reset(trial_seed(controller_seed, seed))
    controller.diagnose(unwrapped.told)
    true_levels, actions, total, done = [info["true_levels"]], [], 0.0, False
    while not done:
        actions.append(controller.act(obs[:model.N_TANKS], trial.step_index).action)
        obs, reward, terminated, truncated, info = env.step(actions[-1])
        true_levels.append(info["true_levels"])
        total += float(reward)
        done = terminated or truncated
    return {"true_levels": np.array(true_levels), "actions": np.array(actions),
            "return": total}


def compile_kernels() -> None:
    """One short trial of each controller that runs compiled code (MPC, online RL with
    process noise) and of the diagnoser, and one step of the limit's search, so that numba
    compiles the model's, the tree backup's, the diagnoser's and the tie rule's kernels,
    and a reset and a step of both Gymnasium environments, into its cache now. ``make
    build`` calls this: otherwise the first processes of a campaign or a test run would
    each compile them, seconds apiece (ten for an environment), at once."""
    from c130_fuel_sim import limit
    from c130_fuel_sim.gym_env import C130FuelEnv
    from c130_fuel_sim.gym_vector import C130FuelVectorEnv

    from .mpc import MpcController
    from .rl import OnlineRL
    for controller in (MpcController(), OnlineRL(noise=NoiseSpec(0.05, "process"))):
        simulate(controller, "leak T1", NoiseSpec(0.05, "process"))
    simulate(MpcController(), "leak T1", diagnoser=Diagnoser())
    limit.search("leak T1", beam=1, horizon=1)
    for env in (C130FuelEnv(), C130FuelVectorEnv(2)):
        env.reset(seed=0)
        env.step(env.action_space.sample())
