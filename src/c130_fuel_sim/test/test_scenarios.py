"""What a fixed diagnosis tells the controllers of a trial's true scenario: each spelling of
``diagnosed_fault`` against the scenario it must give, written out by hand."""
import pytest

from c130_fuel_sim.faults import Fault, Scenario
from c130_fuel_sim.scenarios import diagnosed

#: The truth of the issue: a leak in T2 twice as fast as the paper's (F = 4).
FAST_T2 = Scenario((Fault("leak", "T2", 4.0),))


@pytest.mark.parametrize("told, expected", [
    # a paper number names a tank only: it takes the truth's leak constant
    (2, Scenario((Fault("leak", "T2", 4.0),))),
    ("5", Scenario((Fault("leak", "T3", 4.0),))),
    (0, Scenario(())),
    # written out, a leak is told as written: no F is the default 8, not the truth's 4
    ("leak T3", Scenario((Fault("leak", "T3", 8.0),))),
    ("leak T2 F=8", Scenario((Fault("leak", "T2", 8.0),))),
    ("leak T2 F=4", Scenario((Fault("leak", "T2", 4.0),))),
    ("pump_failure T1", Scenario((Fault("pump_failure", "T1"),))),
    ("none", Scenario(())),
], ids=["paper 2", "paper '5'", "paper 0", "leak T3", "leak T2 F=8", "leak T2 F=4",
        "pump_failure T1", "none"])
def test_only_a_paper_number_takes_the_true_leak_constant(told, expected):
    assert diagnosed(FAST_T2, told) == expected


def test_a_paper_number_without_a_true_leak_is_the_papers_leak():
    assert diagnosed(Scenario((Fault("pump_failure", "T1"),)), 3) == \
        Scenario((Fault("leak", "TLA", 8.0),))


def test_a_written_out_diagnosis_starts_at_the_true_onset_unless_it_sets_its_own():
    late = Scenario((Fault("leak", "T2", 4.0, onset=5),))
    assert diagnosed(late, "leak T2 F=8") == Scenario((Fault("leak", "T2", 8.0, 5),))
    assert diagnosed(late, "leak T3 onset=2") == Scenario((Fault("leak", "T3", 8.0, 2),))
    assert diagnosed(late, 2) == Scenario((Fault("leak", "T2", 4.0, 5),))
