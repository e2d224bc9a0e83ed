"""A condition's trial without ROS: the same plant, controller and seeds as the graph,
stepped in this process. A lockstep trial through DDS gives exactly this trajectory."""
from __future__ import annotations

from c130_fuel_sim import model
from c130_fuel_sim.plant import FuelPlant, NoiseSpec, run_trial
from c130_ftc_controllers import registry
from c130_ftc_controllers.controller import trial_seed

from .experiment import Condition


def simulate_trial(condition: Condition, fault: int, plant_seed: int, controller_seed: int,
                   leak_constant: float = model.DEFAULT_LEAK_CONSTANT) -> dict:
    """The graph's trial with the plant seeded ``plant_seed`` (the campaign seed plus the
    trial number) and the controller seeded as its node seeds itself."""
    leak = model.Leak(fault, leak_constant)
    controller = registry.build(condition.controller, seed=controller_seed,
                                **condition.controller_params())
    controller.reset(trial_seed(controller_seed, plant_seed))
    controller.diagnose(leak)
    plant = FuelPlant(noise=NoiseSpec(condition.noise, condition.noise_mode), leak=leak,
                      seed=plant_seed)
    return run_trial(plant, lambda measured, k: controller.act(measured, k).valves)
