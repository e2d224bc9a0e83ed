"""The estimator node between the plant and a controller, over DDS."""
import numpy as np

from c130_bringup.graph.processes import wait_for
from c130_fuel_sim import model, protocol
from c130_fuel_sim.plant import NoiseSpec
from c130_ftc_controllers import registry
from c130_ftc_controllers.closed_loop import simulate
from c130_ftc_controllers.estimator import EstimatorConfig, LevelEstimator
from graph_helpers import Collector
from test_controller_graph import launch_controller, start_plant


def test_a_controller_on_the_estimates_closes_the_loop_exactly_as_in_process(launch, session):
    noise = NoiseSpec(0.1)
    client = start_plant(launch, session, noise_sigma=noise.sigma)
    collector = session.add(Collector, topics=(protocol.DECISIONS, protocol.VALVE_CMD,
                                               protocol.ESTIMATED_LEVELS))
    launch("c130_ftc_controllers", "estimator", {"sensor_noise_sigma": noise.sigma})
    launch_controller(launch, client, collector, "mpc",
                      {"measurement_topic": protocol.ESTIMATED_LEVELS})
    for fault in (0, 1, 2):
        trial = int(client.start_trial()["trial"])
        ended = client.wait_trial_end(trial, timeout=60.0)
        assert (ended["outcome"], ended["fault"], ended["missed_deadlines"]) == \
            ("completed", str(fault), "0"), ended
        twin = simulate(registry.build("mpc"), model.paper_scenario(fault), noise,
                        plant_seed=int(ended["seed"]),
                        estimator=LevelEstimator(EstimatorConfig(sensor_noise_sigma=noise.sigma)))
        np.testing.assert_array_equal(client.trial_levels(trial), twin.true_levels)
        frame = protocol.trial_frame(trial, "", int(client.event(protocol.TRIAL_STARTED,
                                                                 trial)["stamp_ns"]))
        steps = int(ended["steps"])
        estimates = collector.messages[protocol.ESTIMATED_LEVELS]
        assert wait_for(lambda frame=frame, steps=steps, estimates=estimates: sum(
            m.header.frame_id == frame for m in estimates) > steps, 10.0)
        published = np.array([m.position for m in estimates if m.header.frame_id == frame])
        # every state's, in order, the final one's too (no controller acts on it)
        np.testing.assert_array_equal(published, twin.shown_levels)
    assert all(list(m.name) == list(model.TANKS) for m in estimates)


def test_an_invalid_estimator_parameter_stops_the_node_with_its_name(launch):
    node = launch("c130_ftc_controllers", "estimator",
                  extra_args=["--ros-args", "-p", "sensor_noise_sigma:=-1.0"])
    assert wait_for(lambda: node.poll() is not None, 20.0)
    assert node.poll() == 2 and "sensor_noise_sigma" in node.output()
