"""The limit no controller can beat, per condition: for each trial, the lowest maximum and
total imbalance any valve sequence reaches for its scenario on the noiseless model
(``c130_fuel_sim.limit``), averaged over the trials a table counts.

What the report calls the limit and draws as the dashed line; the sections' numbers
(``paper``, ``beyond``, ``faults``) import it, and ``evaluation`` searches the campaign's
scenarios once, side by side.

The searches are the same at every evaluation of the same scenarios and times, and they
were most of ``make demo``'s evaluating (docs/performance.md). So the package keeps those
of every packaged campaign (``config/*.yaml``) in a table, ``PACKAGED_TABLE``, written by
``tools/limits_table.py``; a Floor takes a limit from it only while the table's code
digest is that of the code the searches run (``code_digest``), and searches anything else.
The tests hold the table to the search (``test_limits_table.py``).
"""
from __future__ import annotations

import ast
import hashlib
import importlib.util
import inspect
import json
from collections.abc import Iterable, Sequence
from concurrent.futures import Executor
from pathlib import Path

import numpy as np

from c130_bringup.analysis.results import EvaluatedCondition, TrialRecord
from c130_bringup.experiment.config import Campaign
from c130_fuel_sim import limit

#: The limit's search beam in reports: for every leak its maximum is exact at any beam
#: (the lower bound meets it), its total within 0.1% of a beam of 4096 here.
FLOOR_BEAM = 256
#: Where the lower bound does not meet it (a pump failure: the worst imbalance comes at
#: the end), the beam's maximum is an upper bound; pump failure T1 at 256 / 1024 / 4096:
#: 22.19 / 19.87 / 19.87, T2 15.37 / 13.60 / 13.44 (measured).
WIDE_BEAM = 1024
#: The metrics the limit bounds, in the order the report's tables give them.
METRICS = ("max_imbalance", "total_imbalance")
#: Where the beam's maximum is not exact, the searches at these multiples of the period
#: too: a sequence held for k periods is one at the period, and the beam's answers are
#: not ordered by period (pump failure T1: 19.87 at a period of 1 and a beam of 1024,
#: 19.67 at a period of 2 with 256; measured).
HELD_PERIODS = (2, 4, 8, 16)

#: Where a limit is searched: the scenario, the plant's substep and the control period.
Where = tuple[str, float, float]


#: A limit, and whether its maximum is exact (the lower bound meets it) or a beam's.
Entry = tuple[limit.Limit, bool]


def searched(where: Where) -> Entry:
    """The limit of one scenario at one time: a beam of ``FLOOR_BEAM``; where that one's
    maximum is not exact, the best of ``WIDE_BEAM`` at the period and at its
    ``HELD_PERIODS`` multiples."""
    scenario, dt, period = where
    bound = limit.max_lower_bound(scenario, dt=dt, control_period=period)
    found = limit.search(scenario, FLOOR_BEAM, dt, control_period=period)
    if bound < found.max_imbalance:
        found = min((limit.search(scenario, WIDE_BEAM, dt, control_period=period * k)
                     for k in (1, *HELD_PERIODS)), key=lambda f: f.max_imbalance)
    return found, bound >= found.max_imbalance


def where_of(condition: EvaluatedCondition, scenario: str) -> Where:
    return scenario, condition.dt, condition.control_period


#: The packaged table of limits (``tools/limits_table.py`` writes it).
PACKAGED_TABLE = Path(__file__).parent / "data" / "limits.json"
#: The package whose modules the limit's search runs.
SEARCH_MODULE = "c130_fuel_sim.limit"


def search_sources(module: str = SEARCH_MODULE) -> dict[str, Path]:
    """{module: source file} of ``module`` and every module of its package it imports,
    directly or not: read from the sources (``ast``), so what else a process has imported
    does not change it."""
    package = module.rpartition(".")[0]
    found: dict[str, Path] = {}
    todo = [module]
    while todo:
        name = todo.pop()
        spec = importlib.util.find_spec(name)
        if name in found or spec is None or spec.origin is None:
            continue
        found[name] = Path(spec.origin)
        for node in ast.walk(ast.parse(found[name].read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                todo += [f"{package}.{node.module}"] if node.module else \
                    [f"{package}.{alias.name}" for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(package):
                todo += [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                todo += [a.name for a in node.names if a.name.startswith(f"{package}.")]
    return dict(sorted(found.items()))


def code_digest() -> str:
    """sha256 of what a limit depends on: the search's modules (``search_sources``) and
    ``searched`` with its beams. Any change to them makes the packaged table another
    code's, unused until it is written again."""
    digest = hashlib.sha256()
    for name, path in search_sources().items():
        digest.update(f"{name}\0".encode() + path.read_bytes())
    digest.update(inspect.getsource(searched).encode())
    digest.update(repr((FLOOR_BEAM, WIDE_BEAM, HELD_PERIODS)).encode())
    return digest.hexdigest()


def table_json(entries: dict[Where, Entry]) -> str:
    """The table's file: the code digest, then a line per limit, sorted by where."""
    rows = [{"scenario": where[0], "dt": where[1], "period": where[2],
             "max_imbalance": found.max_imbalance, "total_imbalance": found.total_imbalance,
             "actions": list(found.actions), "exact": exact}
            for where, (found, exact) in sorted(entries.items())]
    return (f'{{"code_sha256": "{code_digest()}",\n"limits": [\n'
            + ",\n".join(json.dumps(row) for row in rows) + "\n]}\n")


def read_table(path: Path = PACKAGED_TABLE) -> tuple[str, dict[Where, Entry]]:
    """The table's code digest and its limits ({} and '' when there is no file)."""
    if not path.exists():
        return "", {}
    table = json.loads(path.read_text())
    return table["code_sha256"], {
        (row["scenario"], row["dt"], row["period"]): (
            limit.Limit(row["scenario"], row["max_imbalance"], row["total_imbalance"],
                        tuple(row["actions"])), row["exact"])
        for row in table["limits"]}


def planned_wheres(campaign: Campaign) -> set[Where]:
    """Where the evaluation of ``campaign`` will ask for limits: each trial's scenario, as
    its fault injector draws it, at its condition's substep and period."""
    return {(fault, condition.dt, condition.period) for condition in campaign.conditions
            for fault in campaign.trial_faults(condition.trials)}


def staleness(planned: set[Where], path: Path = PACKAGED_TABLE) -> list[str]:
    """Why the table at ``path`` is not the one to ship for the ``planned`` wheres (none
    when it is): another code's digest, a where missing, or one no campaign plans."""
    digest, entries = read_table(path)
    if digest != code_digest():
        return [f"it is of other code (sha256 {digest[:12] or 'none'}, "
                f"the code's {code_digest()[:12]})"]
    reasons = []
    if missing := planned - set(entries):
        reasons.append(f"it misses {len(missing)} limits the campaigns plan")
    if unplanned := set(entries) - planned:
        reasons.append(f"it holds {len(unplanned)} limits no campaign plans")
    return reasons


def packaged_limits(path: Path = PACKAGED_TABLE) -> dict[Where, Entry]:
    """The table's limits, if it is of the code that runs (else none)."""
    digest, entries = read_table(path)
    return entries if digest == code_digest() else {}


class Floor:
    """The limit per condition: the mean over its counted trials (or over ``trials``) of
    the best achievable maximum and total imbalance for each trial's scenario at the
    condition's substep and control period. A limit in ``table`` (by default the packaged
    one, where it is of this code) is taken from it; with a ``pool``, the other limits
    ``wanted`` are searched first, side by side in it (each is the same search wherever it
    runs); any other is searched when first asked for. ``searches`` counts them."""

    def __init__(self, wanted: Iterable[Where] = (), pool: Executor | None = None,
                 table: dict[Where, Entry] | None = None):
        self._found = dict(packaged_limits() if table is None else table)
        self.searches = 0
        missing = sorted(set(wanted) - set(self._found))
        if pool is not None and len(missing) > 1:
            self._found |= dict(zip(missing, pool.map(searched, missing)))
            self.searches += len(missing)

    def _entry(self, where: Where) -> Entry:
        if where not in self._found:
            self._found[where] = searched(where)
            self.searches += 1
        return self._found[where]

    def of(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> limit.Limit:
        return self._entry((scenario, dt, period))[0]

    def exact(self, scenario: str, dt: float = 1.0, period: float = 1.0) -> bool:
        """Whether the limit's maximum is exact (the lower bound meets it) or a beam's."""
        return self._entry((scenario, dt, period))[1]

    def __call__(self, condition: EvaluatedCondition,
                 trials: Sequence[TrialRecord] | None = None) -> dict[str, float]:
        counted = condition.counted() if trials is None else trials
        if not counted:
            return {metric: float("nan") for metric in METRICS}
        limits = [self.of(*where_of(condition, t.fault)) for t in counted]
        return {metric: float(np.mean([getattr(found, metric) for found in limits]))
                for metric in METRICS}
