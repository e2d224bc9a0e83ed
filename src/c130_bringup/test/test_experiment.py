"""Campaign config files: what is accepted, and mistakes named by their place."""
import json

import pytest

from c130_bringup.experiment.config import ConfigError, load_campaign
from c130_bringup.experiment.identity import identity_changes


def load(tmp_path, text):
    path = tmp_path / "experiment.yaml"
    path.write_text(text)
    return load_campaign(path)


def test_a_valid_campaign_with_defaults_from_table_1(tmp_path):
    campaign = load(tmp_path, """
trials: 4
seed: 9
faults: [1, 2]
fault_draw: sequential
conditions:
  - {controller: mpc, noise: 0.05, density: 0.5}
  - {controller: online_rl, epsilon: 0.2, trials: 2}
  - {controller: offline_rl, noise: 0.1, noise_mode: process}
""")
    mpc, online, offline = campaign.conditions
    assert (campaign.seed, campaign.faults, campaign.fault_draw) == (
        9, ("leak T1", "leak T2"), "sequential")
    assert (mpc.trials, mpc.density, mpc.noise) == (4, 0.5, 0.05)
    assert (online.trials, online.density, dict(online.params)) == (2, 0.5, {"epsilon": 0.2})
    assert online.controller_params()["density"] == 0.5
    assert "density" not in offline.controller_params()
    assert offline.controller_params()["noise_mode"] == "process"
    assert len({c.name for c in campaign.conditions}) == 3


@pytest.mark.parametrize("text, message", [
    ("conditions:\n  - {controller: mcp}\n",
     ":2: conditions[0].controller: unknown controller 'mcp'"),
    ("conditions:\n  - {noise: 0.1}\n", ":2: conditions[0]: missing 'controller'"),
    ("trials: 3\n", ":1: (top level): missing 'conditions'"),
    ("trials: three\nconditions:\n  - {controller: mpc}\n", ":1: trials: 'three' is not a whole"),
    ("conditions:\n  - controller: mpc\n    noise: high\n",
     ":3: conditions[0].noise: 'high' is not a number"),
    ("conditions:\n  - controller: mpc\n    horizon: 2.5\n",
     ":3: conditions[0].horizon: 2.5 is not a int"),
    ("conditions:\n  - controller: mpc\n    epsilon: 0.2\n",
     ":3: conditions[0].epsilon: mpc has no parameter 'epsilon'"),
    ("conditions:\n  - {controller: offline_rl, density: 0.5}\n",
     ":2: conditions[0].density: offline_rl samples no fraction"),
    ("faults: [1, 9]\nconditions:\n  - {controller: mpc}\n", ":1: faults[1]: fault '9': the paper's "),
    ("faults: [1, 'leak V1']\nconditions:\n  - {controller: mpc}\n",
     ":1: faults[1]: fault 'leak V1': leak takes a tank"),
    ("faults: ['valve_stuck_open V1 ramp=5']\nconditions:\n  - {controller: mpc}\n",
     ":1: faults[0]: fault 'valve_stuck_open V1 ramp=5': valve_stuck_open has no ramp"),
    ("conditions:\n  - {controller: mpc, diagnosed_fault: 'pump_failure T1 ramp=5'}\n",
     ":2: conditions[0].diagnosed_fault: fault 'pump_failure T1 ramp=5': pump_failure has "
     "no ramp"),
    ("fault_draw: shuffled\nconditions:\n  - {controller: mpc}\n", ":1: fault_draw: 'shuffled'"),
    ("condition:\n  - {controller: mpc}\n", ":1: condition: unknown key"),
    ("conditions:\n  - {controller: online_rl, depth: 3}\n",
     ":2: conditions[0]: the parameters do not fit together: lookahead"),
    ("conditions: [\n", ": not valid YAML"),
])
def test_mistakes_are_named_by_their_place(tmp_path, text, message):
    with pytest.raises(ConfigError) as err:
        load(tmp_path, text)
    assert message in str(err.value), str(err.value)
    assert str(err.value).startswith(str(tmp_path / "experiment.yaml"))
    assert len(str(err.value).splitlines()) == 1


def test_the_shipped_configs_load():
    from pathlib import Path
    config = Path(__file__).resolve().parents[1] / "config"
    shipped = {path.name: load_campaign(path) for path in sorted(config.glob("*.yaml"))}
    assert {"paper.yaml", "beyond.yaml", "faults.yaml", "smoke.yaml"} <= set(shipped)
    paper = shipped["paper.yaml"]
    assert sum(c.trials for c in paper.conditions) == 30 * len(paper.conditions)
    assert {c.controller for c in paper.conditions} == {"none", "all_open", "mpc", "offline_rl",
                                                         "online_rl"}
    faults = shipped["faults.yaml"]
    assert all(c.trials == 3 * len(faults.faults) for c in faults.conditions)


def test_dt_is_set_for_the_plant_and_the_controller_alike(tmp_path):
    (condition,) = load(tmp_path, "conditions:\n  - {controller: mpc, dt: 0.5}\n").conditions
    nodes = condition.node_parameters(seed=0, faults=[1], fault_draw="sequential")
    assert nodes["plant"]["dt"] == nodes["mpc"]["dt"] == 0.5
    assert condition.name.endswith("_dt0.5") and condition.describe()["dt"] == 0.5
    with pytest.raises(ConfigError, match=r":2: conditions\[0\].dt: 0 is outside"):
        load(tmp_path, "conditions:\n  - {controller: mpc, dt: 0}\n")


def test_the_identity_resolves_every_parameter_of_every_node(tmp_path):
    campaign = load(tmp_path, "seed: 4\nfaults: [1]\nconditions:\n  - {controller: mpc}\n")
    identity = campaign.identity(campaign.conditions[0])
    assert identity["nodes"]["mpc"]["horizon"] == 1            # a default, resolved
    assert identity["nodes"]["plant"]["rate"] == 10.0          # even one lockstep ignores
    assert identity["nodes"]["fault_injector"]["faults"] == ["leak T1"]
    assert (identity["seed"], identity["trials"]) == (4, 30)
    assert set(identity["version"]) == {"packages", "numpy", "numba", "python", "git", "source_sha256"}
    changed = load(tmp_path, "seed: 4\nfaults: [1]\nconditions:\n  - {controller: mpc, "
                             "horizon: 2}\n")
    assert identity_changes(identity, changed.identity(changed.conditions[0])) == [
        "condition 00_mpc_sigma0_sensor_rho1 -> 00_mpc_sigma0_sensor_rho1_horizon2",
        "nodes.mpc.horizon 1 -> 2",
        # the plant's run is named after the condition
        "nodes.plant.run 00_mpc_sigma0_sensor_rho1 -> 00_mpc_sigma0_sensor_rho1_horizon2"]
    assert identity_changes(None, identity) == ["no identity recorded"]


def test_a_late_or_wrong_diagnosis_is_the_fault_injectors_for_every_controller(tmp_path):
    campaign = load(tmp_path, "conditions:\n  - {controller: mpc, detection_delay: 5, "
                              "diagnosed_fault: 3}\n  - {command: 'python3 n.py', "
                              "detection_delay: 2}\n")
    mpc, external = campaign.conditions
    injector = mpc.node_parameters(0, [1], "random")["fault_injector"]
    assert (injector["detection_delay"], injector["diagnosed_fault"]) == (5, "3")
    assert mpc.name.endswith("_delay5_diagnosed3") and external.detection_delay == 2
    neighbour = load(tmp_path, "conditions:\n  - {controller: mpc, diagnosed_fault: -2}\n")
    assert neighbour.conditions[0].name.endswith("_diagnosedneighbour")
    with pytest.raises(ConfigError, match=r"diagnosed_fault: fault '7': the paper's fault "):
        load(tmp_path, "conditions:\n  - {controller: mpc, diagnosed_fault: 7}\n")


def test_revisions_and_digests_are_shown_by_their_first_twelve_digits():
    old, new = {"version": {"git": "b" * 40}}, {"version": {"git": "a" * 40 + "-dirty"}}
    assert identity_changes(old, new) == ["version.git bbbbbbbbbbbb -> aaaaaaaaaaaa"]
    assert identity_changes({"command": "python3 a.py"}, {"command": "python3 b.py"}) == [
        "command python3 a.py -> python3 b.py"]


def test_an_estimator_starts_tuned_to_the_noise_and_feeds_the_controller(tmp_path):
    campaign = load(tmp_path, "conditions:\n  - {controller: mpc, noise: 0.1, estimator: "
                              "kalman}\n  - {controller: mpc, noise: 0.05, noise_mode: "
                              "process, estimator: kalman}\n  - {controller: mpc}\n")
    sensor, process, plain = campaign.conditions
    nodes = sensor.node_parameters(0, [1], "random")
    assert nodes["estimator"] == {"sensor_noise_sigma": 0.1, "process_noise_sigma": 0.0}
    assert nodes["mpc"]["measurement_topic"] == "/fuel/estimated_levels"
    assert process.estimator_params() == {"sensor_noise_sigma": 0.0, "process_noise_sigma": 0.05}
    assert "estimator" not in plain.node_parameters(0, [1], "random")
    assert sensor.name.endswith("_kalman") and sensor.describe()["estimator"] == "kalman"
    assert campaign.identity(sensor)["nodes"]["estimator"]["model_error_std"] == 0.05
    with pytest.raises(ConfigError, match=r"conditions\[0\].estimator: 'ukf' is not one of"):
        load(tmp_path, "conditions:\n  - {controller: mpc, estimator: ukf}\n")
    with pytest.raises(ConfigError, match=r"mpc has no parameter 'measurement_topic'"):
        load(tmp_path, "conditions:\n  - {controller: mpc, measurement_topic: /x}\n")


def test_diagnosis_wait_is_named_and_identified_only_when_true(tmp_path):
    """A loop that waits for the diagnoser's verdict says so in its name and tells each
    node that acts on the diagnosis; without the key (or with it false) the condition's
    name and identity are those it had before the key existed."""
    loop = "controller: mpc, noise: 0.02, estimator: kalman, diagnosis: diagnoser, prognoser: ours"
    waits, plain = load(tmp_path, f"conditions:\n  - {{{loop}, diagnosis_wait: true}}\n"
                                  f"  - {{{loop}}}\n").conditions
    assert waits.name == "00_mpc_sigma0.02_sensor_rho1_diagnoser_wait_kalman_prognoser"
    assert plain.name == "01_mpc_sigma0.02_sensor_rho1_diagnoser_kalman_prognoser"
    nodes = waits.node_parameters(0, [1], "random")
    assert {node for node, values in nodes.items() if values.get("diagnosis_wait")} == {
        "mpc", "estimator", "prognoser"}
    assert all("diagnosis_wait" not in values
               for values in plain.node_parameters(0, [1], "random").values())
    without, unset = (load(tmp_path, f"conditions:\n  - {{{loop}{extra}}}\n")
                      for extra in ("", ", diagnosis_wait: false"))
    identity = without.identity(without.conditions[0])
    assert "diagnosis_wait" not in json.dumps(identity)
    assert identity == unset.identity(unset.conditions[0])
    waiting = without.identity(waits)
    assert {key for key in identity_changes(identity, waiting) if "diagnosis_wait" in key} == {
        f"nodes.{node}.diagnosis_wait (none) -> True" for node in ("mpc", "estimator",
                                                                   "prognoser")}


@pytest.mark.parametrize("entry, message", [
    ("{controller: mpc, diagnosis: diagnoser, diagnosis_wait: 1}",
     r"conditions\[0\].diagnosis_wait: 1 is not true or false"),
    ("{controller: mpc, diagnosis_wait: true}",
     r"conditions\[0\].diagnosis_wait: needs diagnosis: diagnoser"),
    ("{controller: mpc, diagnosis: none, diagnosis_wait: true}",
     r"conditions\[0\].diagnosis_wait: needs diagnosis: diagnoser"),
    ("{command: python3 n.py, diagnosis: diagnoser, diagnosis_wait: true}",
     r"conditions\[0\].diagnosis_wait: a condition with 'command' takes only"),
    ("{controller: mpc, diagnosis: diagnoser, diagnosis_wait: 'yes'}",
     r"conditions\[0\].diagnosis_wait: 'yes' is not true or false")])
def test_diagnosis_wait_is_refused_at_its_key_where_it_cannot_apply(tmp_path, entry, message):
    with pytest.raises(ConfigError, match=message):
        load(tmp_path, f"conditions:\n  - {entry}\n")


def test_a_conditions_time_is_its_own_keys_and_in_its_name_and_identity(tmp_path):
    campaign = load(tmp_path, """
conditions:
  - {controller: mpc}
  - {controller: mpc, plant_dt: 0.25, control_period: 1}
  - {controller: mpc, dt: 0.5}
  - {controller: mpc, plant_dt: 0.5, control_period: 0.5}
  - {controller: all_open, command_delay: 0.5, compute_scale: 100}
""")
    paper, quarter, half, same, delayed = campaign.conditions
    assert (quarter.dt, quarter.period) == (0.25, 1.0)
    assert (half.dt, half.period) == (0.5, 0.5)
    assert same.control_period == 0.0 and same.name.replace("03_", "02_") == half.name
    assert quarter.name.endswith("_dt0.25_period1")
    assert delayed.name.endswith("_cmddelay0.5_compute100")
    plant = delayed.node_parameters(0, ("none",), "random")["plant"]
    assert (plant["command_delay"], plant["compute_scale"]) == (0.5, 100.0)
    changes = identity_changes(campaign.identity(paper), campaign.identity(quarter))
    assert "nodes.plant.control_period 0.0 -> 1.0" in changes
    assert "nodes.plant.dt 1.0 -> 0.25" in changes
    assert {change.split(" ")[0] for change in identity_changes(
        campaign.identity(half), campaign.identity(same))} == {"condition", "nodes.plant.run"}


@pytest.mark.parametrize("text, message", [
    ("conditions:\n  - {controller: mpc, plant_dt: 0.1, control_period: 0.35}\n",
     ":2: conditions[0].control_period: control_period 0.35 is not a whole multiple of "
     "plant_dt 0.1"),
    ("conditions:\n  - {controller: mpc, command_delay: -1}\n",
     ":2: conditions[0].command_delay: -1 is outside [0.0, 3600.0]"),
    ("conditions:\n  - {command: python3 my_node.py, compute_scale: 10}\n",
     ":2: conditions[0].compute_scale: needs the controller's decision times"),
    ("conditions:\n  - {controller: mpc, noise: 0.05, noise_mode: process, plant_dt: 0.5}\n",
     ":2: conditions[0].plant_dt: process noise (the authors' semantics) is defined at the "
     "paper's period only"),
    ("conditions:\n  - {controller: mpc, noise: 0.05, noise_mode: process, "
     "control_period: 2}\n", ":2: conditions[0].control_period: process noise"),
    ("conditions:\n  - {controller: mpc, dt: 0.5, plant_dt: 0.5}\n",
     ":2: conditions[0].plant_dt: dt is plant_dt's older name: give one of them"),
])
def test_a_conditions_time_is_refused_at_its_key(tmp_path, text, message):
    with pytest.raises(ConfigError) as err:
        load(tmp_path, text)
    assert message in str(err.value)


def test_realtime_is_a_mode_and_rate_in_the_conditions_name_and_plant_parameters(tmp_path):
    lockstep, realtime, default_rate = load(tmp_path, """
conditions:
  - {controller: mpc}
  - {controller: mpc, mode: realtime, rate: 20}
  - {controller: mpc, mode: realtime}
""").conditions
    assert (lockstep.rate, lockstep.mode, lockstep.needs_the_graph()) == (0.0, "lockstep", "")
    assert (realtime.rate, realtime.mode) == (20.0, "realtime")
    assert realtime.name.endswith("_realtime20") and "realtime" in realtime.needs_the_graph()
    plant = realtime.node_parameters(0, ("none",), "random")["plant"]
    assert (plant["mode"], plant["rate"]) == ("realtime", 20.0)
    assert default_rate.rate > 0


@pytest.mark.parametrize("text, message", [
    ("conditions:\n  - {controller: mpc, mode: fast}\n",
     ":2: conditions[0].mode: 'fast' is not one of lockstep, realtime"),
    ("conditions:\n  - {controller: mpc, rate: 5}\n",
     ":2: conditions[0].rate: a rate is realtime's: set mode: realtime too"),
    ("conditions:\n  - {controller: mpc, mode: realtime, rate: 0}\n",
     ":2: conditions[0].rate: 0 is outside"),
])
def test_realtime_is_refused_at_its_key(tmp_path, text, message):
    with pytest.raises(ConfigError) as err:
        load(tmp_path, text)
    assert message in str(err.value)
