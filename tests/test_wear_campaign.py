"""End to end: a tiny wear campaign (leaks in T1 and T2, abrupt and over a ramp of 10;
MPC + estimator and online RL at sensor noise 0.02, our prognoser predicting) run
in-process and evaluated: the report's section "Wear" is there, and its numbers are
trials.csv's, recomputed here by hand from its rows (the means by ramp over the limit
best_achievable finds, growing minus abrupt and the slopes fault by fault, RL's slope
minus MPC's paired trial by trial, the alpha-lambda passes)."""
from __future__ import annotations

import csv

import pytest
import yaml

from c130_bringup.analysis.limits import Floor, searched
from c130_bringup.analysis.reading import read_campaign
from c130_bringup.analysis.report import wear as report
from c130_bringup.analysis.summary import summarize
from c130_bringup.analysis.wear import wear
from c130_bringup.graph import processes
from c130_fuel_sim import limit, metrics

#: Trial k runs FAULTS[k]: each fault abrupt, then over a ramp of 10.
FAULTS = ["leak T1", "leak T2", "leak T1 ramp=10", "leak T2 ramp=10"]
TWIN = {"leak T1 ramp=10": "leak T1", "leak T2 ramp=10": "leak T2"}
CONDITIONS = [{"controller": "mpc", "estimator": "kalman", "noise": 0.02, "prognoser": "ours"},
              {"controller": "online_rl", "noise": 0.02, "prognoser": "ours"}]


class KnownFloor(Floor):
    """The limits searched once, as the report searches them."""

    def __init__(self, limits: dict[str, limit.Limit]):
        super().__init__()
        self.limits = limits

    def of(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> limit.Limit:
        assert (dt, period) == (1.0, 1.0)
        return self.limits[scenario]


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory):
    """(the section's numbers, computed here from the bags, trials.csv's rows by condition
    and fault, report.md, the limit of each scenario)."""
    out = tmp_path_factory.mktemp("wear")
    config = out.parent / f"{out.name}.yaml"
    config.write_text(yaml.safe_dump({"trials": 4, "seed": 7, "fault_draw": "sequential",
                                      "faults": FAULTS, "conditions": CONDITIONS}))
    ran = processes.run(["ros2", "run", "c130_bringup", "campaign", "--config", str(config),
                         "--out", str(out), "--jobs", "2", "--transport", "in-process"], 600)
    assert ran.returncode == 0, ran.stdout + ran.stderr
    done = processes.run(["ros2", "run", "c130_bringup", "evaluate", "--jobs", "2", str(out)],
                         600)
    assert done.returncode == 0, done.stdout + done.stderr
    conditions, _ = read_campaign(out)
    limits = {fault: searched((fault, 1.0, 1.0))[0] for fault in FAULTS}
    numbers = wear([(c, summarize(c)) for c in conditions], KnownFloor(limits))
    rows = {(r["condition"], r["fault"]): r for r in csv.DictReader(open(out / "trials.csv"))}
    return numbers, rows, (out / "report.md").read_text(), limits


def maximum(rows, condition, fault):
    return float(rows[(condition, fault)]["max_imbalance"])


def test_the_report_has_the_wear_section_as_evaluate_computed_it(evaluated):
    numbers, _, text, _ = evaluated
    assert numbers is not None and numbers.ramps == [0.0, 10.0]
    assert "\n".join(report.section(numbers)) in text
    assert "**The claim.** Of 1 comparison of a learned controller with MPC" in text


def test_each_ramp_is_its_trials_in_trials_csv_over_their_limit(evaluated):
    numbers, rows, _, limits = evaluated
    for arm in numbers.arms:
        name = arm.condition.name
        for at in arm.ramps:
            faults = [f for f in FAULTS if (f in TWIN) == (at.ramp > 0)]
            values = [maximum(rows, name, f) for f in faults]
            assert at.max_imbalance == pytest.approx(metrics.mean_ci95(values), rel=1e-12)
            limit = sum(limits[f].max_imbalance for f in faults) / 2
            assert at.limit == pytest.approx(limit, rel=1e-12)
            assert at.ratio[0] == pytest.approx(at.max_imbalance[0] / limit, rel=1e-12)
            hits = [float(rows[(name, f)]["alpha_lambda_10"]) for f in faults]
            assert (at.passes["alpha_lambda_10"].passed,
                    at.passes["alpha_lambda_10"].tried) == (sum(hits), 2)
            if at.ramp:
                growing = [maximum(rows, name, f) - maximum(rows, name, TWIN[f]) for f in faults]
                d = at.against_abrupt
                assert (d.mean, d.low, d.high) == pytest.approx(
                    metrics.mean_ci95(growing), rel=1e-9)


def test_the_slopes_and_rl_against_mpc_are_trials_csv_fault_by_fault(evaluated):
    numbers, rows, _, _ = evaluated
    slopes = {}
    for arm in numbers.arms:
        name = arm.condition.name
        # two ramps, 0 and 10: a fault's slope is its change over 10
        slopes[arm.condition.controller] = [
            (maximum(rows, name, f) - maximum(rows, name, TWIN[f])) / 10 for f in TWIN]
        mean, low, high = metrics.mean_ci95(slopes[arm.condition.controller])
        assert (arm.slope.mean, arm.slope.low, arm.slope.high) == pytest.approx(
            (mean, low, high), rel=1e-9)
        assert arm.slope.units == 2
    [g] = numbers.comparisons
    assert (g.learned.condition.controller, g.model_based.condition.controller) == \
        ("online_rl", "mpc")
    assert (g.slopes.mean, g.slopes.low, g.slopes.high) == pytest.approx(
        metrics.paired_difference(slopes["online_rl"], slopes["mpc"]), rel=1e-9)
