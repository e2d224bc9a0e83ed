"""A condition's trial without ROS: the graph's plant, controller and seeds, stepped in
this process by the one in-process harness. A lockstep trial through DDS gives exactly
this trajectory."""
from __future__ import annotations

from c130_bringup.experiment.config import Condition
from c130_fuel_sim import parameters
from c130_fuel_sim.plant import NoiseSpec
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import ClosedLoopRun, simulate
from c130_ftc_controllers.diagnoser import DIAGNOSER, Diagnoser, DiagnoserConfig
from c130_ftc_controllers.estimator import ESTIMATOR, EstimatorConfig, LevelEstimator


def simulate_trial(condition: Condition, scenario, plant_seed: int,
                   controller_seed: int) -> ClosedLoopRun:
    """The graph's trial of ``scenario`` with the plant seeded ``plant_seed`` (the campaign
    seed plus the trial number) and the controller seeded as its node seeds itself;
    ``closed_loop.TrialRefused`` when the controller refuses it."""
    controller = registry.build(condition.controller, seed=controller_seed,
                                **condition.controller_params())
    estimator = diagnoser = None
    if condition.estimator != "none":
        values = parameters.resolve(ESTIMATOR, condition.estimator_params())
        estimator = LevelEstimator(EstimatorConfig.from_values(values, condition.dt))
    if condition.diagnosis == "diagnoser":
        if condition.diagnoser_command:
            raise ValueError(f"{condition.name}: a diagnoser of your own (diagnoser_command) "
                             "runs only through the DDS graph")
        values = parameters.resolve(DIAGNOSER, condition.diagnoser_params())
        diagnoser = Diagnoser(DiagnoserConfig.from_values(values, condition.dt))
    told = "none" if condition.diagnosis == "none" else condition.diagnosed_fault
    return simulate(controller, scenario, NoiseSpec(condition.noise, condition.noise_mode),
                    plant_seed, controller_seed, condition.dt, condition.detection_delay,
                    told, estimator, diagnoser)
