"""The section "Wear" on a small hand-made trials table: MPC and online RL on a leak and a
pump that fails, each abrupt and at ramps 10 and 20, with made-up limits; every number
(the means over the limit, growing minus abrupt, the slopes, their paired difference,
the prognoses' passes) by hand, and when the section is there at all."""
import numpy as np
import pytest

from c130_bringup.analysis.comparisons import Difference
from c130_bringup.analysis.labels import abrupt_twin, ramp_of
from c130_bringup.analysis.limits import Floor
from c130_bringup.analysis.report import wear as report
from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_bringup.analysis.wear import Passes, units, wear
from c130_fuel_sim import limit

FAULTS = ("leak T1", "pump_degraded T1 c=0", "leak T1 ramp=10", "pump_degraded T1 c=0 ramp=10",
          "leak T1 ramp=20", "pump_degraded T1 c=0 ramp=20")
#: The limit's maximum imbalance of each scenario, made up.
LIMITS = dict(zip(FAULTS, (30.0, 20.0, 2.0, 18.0, 1.0, 10.0)))
T1 = 12.706  # Student's t at 1 degree of freedom


class MadeUpFloor(Floor):
    def of(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> limit.Limit:
        return limit.Limit(scenario, LIMITS[scenario], 10 * LIMITS[scenario], ())


def condition(name, kind, maxima, prognoses=None, excluded=(), faults=FAULTS, density=1.0,
              **fields):
    """Trial k ran ``faults[k]`` with plant seed k and reached ``maxima[k]``."""
    trials = []
    for k, fault in enumerate(faults):
        trials.append(TrialRecord(
            name, kind, 0.0, "sensor", density, "", k, k, fault, fault, 25, maxima[k],
            10 * maxima[k], 0.0, 0, 0.1, 1.0, 0.5, 0.9, "completed", {},
            "refused" if k in excluded else "", np.zeros(3), np.zeros(2, dtype=int),
            prognosis=(prognoses or {}).get(k, {})))
    return EvaluatedCondition(name, kind, 0.0, "sensor", density, "", "d", trials,
                              planned=len(trials), **fields)


NAN = float("nan")
#: MPC's prognoses at ramp 10: the leak's passes at lambda 0.25 and its crossing fails,
#: the pump's fails at 0.25 and has no crossing prediction before the crossing
PROGNOSES = {2: {"alpha_lambda_10_l25": 1.0, "crossing_alpha_lambda_10": 0.0,
                 "prognosis_ra": 0.9},
             3: {"alpha_lambda_10_l25": 0.0, "crossing_alpha_lambda_10": NAN,
                 "prognosis_ra": 0.7}}


def numbers():
    mpc = condition("00_mpc", "mpc", (30.0, 40.0, 10.0, 36.0, 4.0, 20.0), PROGNOSES,
                    estimator="kalman", horizon=1)
    rl = condition("01_online_rl", "online_rl", (60.0, 35.0, 40.0, 35.0, 20.0, 31.0),
                   density=0.5)
    return wear([(mpc, {}), (rl, {})], MadeUpFloor())


def test_a_fault_that_grows_has_its_ramp_and_its_abrupt_twin():
    assert ramp_of("pump_degraded T1 c=0 onset=4 ramp=10") == 10.0
    assert ramp_of("leak T1") == 0.0
    assert abrupt_twin("pump_degraded T1 c=0 onset=4 ramp=10") == "pump_degraded T1 c=0 onset=4"


def test_a_campaign_without_a_fault_that_grows_has_no_wear_section():
    abrupt = condition("00_mpc", "mpc", (1.0, 2.0), faults=FAULTS[:2], horizon=1)
    assert wear([(abrupt, {})], MadeUpFloor()) is None


def test_each_ramp_against_the_limit_and_the_same_faults_abrupt_by_hand():
    found = numbers()
    assert found.ramps == [0.0, 10.0, 20.0]
    mpc = found.arms[0]
    at10 = mpc.ramps[1]
    # trials 2 and 3: maxima 10 and 36 (mean 23, sd 13 sqrt 2, its mean's 13); limits 2
    # and 18 (mean 10)
    assert at10.max_imbalance == pytest.approx((23.0, 23.0 - T1 * 13, 23.0 + T1 * 13))
    assert at10.limit == 10.0
    assert at10.ratio == pytest.approx((2.3, (23.0 - T1 * 13) / 10, (23.0 + T1 * 13) / 10))
    # growing - abrupt, fault by fault: 10 - 30 and 36 - 40, mean -12, its se 8
    d = at10.against_abrupt
    assert (d.mean, d.low, d.high) == pytest.approx((-12.0, -12 - T1 * 8, -12 + T1 * 8))
    assert d.trials == (2,)
    assert mpc.ramps[0].against_abrupt is None


def test_the_degradation_slopes_and_their_paired_difference_by_hand():
    found = numbers()
    mpc, rl = found.arms
    # ramps 0, 10, 20 (centred -10, 0, 10; sum of squares 200): MPC's leak 30, 10, 4:
    # (-300 + 40) / 200 = -1.3; its pump 40, 36, 20: -1.0. RL's leak 60, 40, 20: -2.0; its
    # pump 35, 35, 31: -0.2. The limit's: leak 30, 2, 1: -1.45; pump 20, 18, 10: -0.5
    assert (mpc.slope.mean, mpc.slope.units) == pytest.approx((-1.15, 2))
    assert (mpc.slope.low, mpc.slope.high) == pytest.approx((-1.15 - T1 * 0.15,
                                                             -1.15 + T1 * 0.15))
    assert mpc.slope.limit == pytest.approx(-0.975)
    assert rl.slope.mean == pytest.approx(-1.1)
    # RL - MPC, fault by fault: -0.7 and +0.8: mean 0.05, its se 0.75
    [g] = found.comparisons
    assert (g.learned, g.model_based) == (rl, mpc)
    assert (g.slopes.mean, g.slopes.low, g.slopes.high) == pytest.approx(
        (0.05, 0.05 - T1 * 0.75, 0.05 + T1 * 0.75))
    assert report.verdict(g.slopes) == "no difference found"
    # at the longest ramp, trial by trial: 20 - 4 and 31 - 20
    ramp, at_end = g.longest
    assert ramp == 20.0 and at_end.mean == pytest.approx(13.5) and at_end.trials == (2,)


def test_a_trial_left_out_takes_no_other_trial_s_place():
    rl = condition("01_online_rl", "online_rl", (60.0, 35.0, 40.0, 35.0, 20.0, 31.0),
                   excluded=(2,))
    found = units(rl.trials)
    assert sorted(found) == [("leak T1", 0), ("pump_degraded T1 c=0", 0)]
    assert sorted(found[("leak T1", 0)]) == [0.0, 20.0]
    assert [t.trial for t in found[("pump_degraded T1 c=0", 0)].values()] == [1, 3, 5]


def test_the_prognoses_passes_and_accuracy_by_ramp():
    at10 = numbers().arms[0].ramps[1]
    assert at10.passes["alpha_lambda_10_l25"] == Passes(1, 2)
    assert at10.passes["crossing_alpha_lambda_10"] == Passes(0, 1)
    assert "alpha_lambda_10" not in at10.passes  # no trial has it
    assert at10.accuracy["prognosis_ra"] == pytest.approx((0.8, 0.8 - T1 * 0.1, 0.8 + T1 * 0.1))


@pytest.mark.parametrize("low, high, said", [
    (-2.0, -0.5, "RL degrades more gracefully"), (0.5, 2.0, "RL degrades less gracefully"),
    (-1.0, 1.0, "no difference found")])
def test_the_verdict_follows_the_paired_interval_of_the_slopes(low, high, said):
    assert report.verdict(Difference((low + high) / 2, low, high, (5,), False, False)) == said


def test_the_section_answers_the_claim_in_words_with_its_tables():
    text = "\n".join(report.section(numbers()))
    assert text.startswith("## Wear: faults that grow")
    assert "**The claim.** Of 1 comparison" in text
    assert "in 0 RL's slope is below MPC's" in text and "in 1 the interval holds 0" in text
    assert ("online RL's slope is -1.10 a second of ramp, MPC + estimator's -1.15; the "
            "difference is +0.05") in text
    assert "| 0 | MPC + estimator | oracle | 10 | 2 | 23.0 [0*, 188.2] | 2.30 [0*, 18.82] " \
           "| -12.0 [-113.6, +89.6] |" in text
    assert "| 0 | MPC + estimator | oracle | 10 | 1/2 · - · - |" in text
