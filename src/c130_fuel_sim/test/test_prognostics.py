"""The prognosis metrics and failure thresholds against hand-computed values, and the
metrics against NASA's progpy where it is installed (it is not a dependency:
docs/dependencies.md)."""
import math

import pytest

from c130_fuel_sim import faults, prognostics

# Predictions of a trial that ends at 10: end^(t) at t = 0, 2, 4, 6, 8 (and one at the end,
# which says nothing of a remaining life and is left out).
TIMES, PREDICTED, END = [0, 2, 4, 6, 8, 10], [12, 11, 10.5, 10, 10, 99], 10.0


def test_relative_accuracy_and_alpha_lambda_by_hand():
    # lambda 0.5: t_lambda = 0 + 0.5 (10 - 0) = 5, the first prediction at or after it is
    # t = 6 (r = 4, r^ = 10 - 6 = 4): exact. lambda 0.25: t_lambda = 2.5 -> t = 4, r = 6,
    # r^ = 6.5: RA = 1 - 0.5 / 6, inside 10% (0.6) and 20%. lambda 0.75 -> t = 8: exact.
    found = prognostics.prognosis_metrics(TIMES, PREDICTED, END)
    assert found["prognosis_ra"] == 1.0
    assert found["alpha_lambda_10"] == found["alpha_lambda_20"] == 1.0
    assert found["prognosis_ra_l25"] == pytest.approx(1 - 0.5 / 6)
    assert found["alpha_lambda_10_l25"] == found["alpha_lambda_20_l25"] == 1.0
    assert found["prognosis_ra_l75"] == 1.0


def test_prognostic_horizon_by_hand():
    # alpha 0.1: t = 0 is off by 2 (bound 1), t = 2 by 1 (bound 0.8), t = 4 by 0.5 (bound
    # 0.6) and every later one by 0: the horizon is 10 - 4 = 6.
    assert prognostics.prognosis_metrics(TIMES, PREDICTED, END)["prognostic_horizon"] == 6.0


def test_a_prediction_that_leaves_the_bounds_again_moves_the_horizon_later():
    # inside at 0 (off 0.9 of 1.0), outside at 2 (off 3 of 0.8), inside at 4 and 6: from 4
    assert prognostics.prognostic_horizon([0, 2, 4, 6], [10.9, 13, 10, 10], 10.0, 0.1) == 6.0


def test_a_wrong_prediction_at_lambda_fails_and_has_no_horizon():
    # t_lambda = 5: r = 5, r^ = 7 - 5 = 2, RA = 1 - 3/5; off by 3, outside 20% (1.0)
    found = prognostics.prognosis_metrics([0, 5], [10, 7], 10.0)
    assert found["prognosis_ra"] == pytest.approx(0.4)
    assert (found["alpha_lambda_10"], found["alpha_lambda_20"]) == (0.0, 0.0)
    assert math.isnan(found["prognostic_horizon"])


def test_a_prediction_on_the_bound_fails_as_progpy_counts_it():
    # at t = 5, r = 5: 10% is 0.5 exactly, and 10.5 lies on it (not strictly inside)
    found = prognostics.prognosis_metrics([0, 5], [10, 10.5], 10.0)
    assert (found["alpha_lambda_10"], found["alpha_lambda_20"]) == (0.0, 1.0)


def test_no_prediction_before_the_end_gives_no_metric():
    found = prognostics.prognosis_metrics([10], [10], 10.0)
    assert all(math.isnan(value) for value in found.values())


def test_crossing_times_by_hand():
    # the paper's leak (F = 8: 1/8) has failed from its onset, the first substep at 4; a
    # leak at F = 16 never drains 1/8; a bias of 12 is read from the first measurement at
    # or after its onset 3.5 (period 2: at 4); a pump failure fails at its onset
    def crossing(text, period=1.0):
        return prognostics.crossing_time(faults.parse(text), 30.0, 1.0, period)
    assert crossing("leak T2 F=8 onset=4") == 4.0
    assert math.isnan(crossing("leak T2 F=16 onset=4"))
    assert crossing("sensor_bias T1 b=12 onset=3.5", period=2.0) == 4.0
    assert math.isnan(crossing("sensor_bias T1 b=5"))
    assert crossing("pump_failure T3 onset=7") == 7.0
    assert crossing("leak T2 F=16 onset=4 + pump_failure T3 onset=7") == 7.0


def test_crossing_times_of_faults_that_grow_by_hand():
    # phi = (t - onset) / T on the substep grid (dt 1), the measurements for a sensor:
    # a leak at F = 4 drains phi / 4 >= 1/8 from phi = 0.5 (t = 5); the paper's leak (F =
    # 8) only at its ramp's end (10); a pump failing over 10 from 4 has c = 1 - phi <= 0.5
    # from 9; a valve towards k = 0.2 over 8 passes 1 - 0.8 phi <= 0.5 from phi = 0.625
    # (t = 5); a bias towards 20 over 4 is 20 phi >= 10 from 2
    def crossing(text):
        return prognostics.crossing_time(faults.parse(text), 30.0, 1.0, 1.0)
    assert crossing("leak T2 F=4 ramp=10") == 5.0
    assert crossing("leak T2 F=8 ramp=10") == 10.0
    assert crossing("pump_degraded T1 c=0 onset=4 ramp=10") == 9.0
    assert crossing("valve_degraded V1 k=0.2 ramp=8") == 5.0
    assert crossing("sensor_bias T1 b=20 ramp=4") == 2.0
    assert math.isnan(crossing("pump_degraded T1 c=0.6 ramp=10"))


# --- against progpy --------------------------------------------------------------------

SERIES = [  # (times, predicted ends, true end)
    (TIMES[:-1], PREDICTED[:-1], END),
    ([0, 5], [10, 7], 10.0),
    ([0, 5], [10, 10.5], 10.0),
    ([0.0, 3.0, 6.0, 9.0, 12.0, 15.0], [25.0, 22.0, 21.0, 20.4, 19.8, 20.1], 20.0),
    ([0.0, 1.0, 2.0, 3.0, 4.0], [5.0, 6.5, 6.2, 5.9, 6.0], 6.0),
    ([0, 2, 4, 6], [10.9, 13, 10, 10], 10.0),
]


@pytest.mark.parametrize("times,predicted,end", SERIES)
def test_the_metrics_are_progpys(times, predicted, end):
    metrics = pytest.importorskip("progpy.metrics")
    predictors = pytest.importorskip("progpy.predictors")
    uncertain = pytest.importorskip("progpy.uncertain_data")
    profile = predictors.ToEPredictionProfile()
    for t, toe in zip(times, predicted):
        profile.add_prediction(t, uncertain.ScalarData({"end": toe}))
    truth = {"end": end}
    for lam in prognostics.LAMBDAS:
        t_lambda = times[0] + lam * (end - times[0])
        at = next((t for t in times if t >= t_lambda), None)
        ours = prognostics.relative_accuracy(times, predicted, end, lam)
        if at is None:  # no prediction then: progpy says nothing, ours NaN
            assert metrics.alpha_lambda(profile, truth, t_lambda, 0.1, 1.0) is None
            assert math.isnan(ours)
            continue
        toe = uncertain.ScalarData({"end": predicted[times.index(at)] - at})
        assert ours == pytest.approx(toe.relative_accuracy({"end": end - at})["end"])
        for alpha in prognostics.ALPHAS:
            theirs = metrics.alpha_lambda(profile, truth, t_lambda, alpha, 1.0)["end"]
            assert prognostics.alpha_lambda(times, predicted, end, alpha, lam) == float(theirs)

    def inside(tte, truth_tte):
        reach = prognostics.HORIZON_ALPHA * truth_tte["end"]
        return {"end": tte.percentage_in_bounds(
            {"end": (truth_tte["end"] - reach, truth_tte["end"] + reach)})["end"] >= 1.0}
    # progpy's horizon takes the first prediction inside; ours the first from which all
    # stay inside: progpy's of the predictions after the last one its criterion puts out
    outside = [i for i, (t, toe) in enumerate(zip(times, predicted))
               if not inside(uncertain.ScalarData({"end": toe - t}), {"end": end - t})["end"]]
    after = predictors.ToEPredictionProfile()
    for t, toe in list(zip(times, predicted))[outside[-1] + 1 if outside else 0:]:
        after.add_prediction(t, uncertain.ScalarData({"end": toe}))
    theirs = metrics.prognostic_horizon(after, inside, truth)["end"] if len(after) else None
    ours = prognostics.prognostic_horizon(times, predicted, end, prognostics.HORIZON_ALPHA)
    assert (math.isnan(ours) and theirs is None) or ours == theirs
