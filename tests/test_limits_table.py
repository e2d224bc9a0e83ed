"""The packaged table of limits (``analysis.limits``, ``tools/limits_table.py``): of this
code, holding what the packaged campaigns plan, equal to the search, and used only while
it is of this code."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from c130_bringup.analysis import limits
from c130_bringup.analysis.limits import Floor
from c130_fuel_sim.limit import Limit

ROOT = Path(__file__).resolve().parent.parent
TOOL = ROOT / "tools" / "limits_table.py"


def check(table: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(TOOL), "--check", "--table", str(table)],
                          capture_output=True, text=True, timeout=300)


def test_the_packaged_table_is_of_this_code_and_holds_what_the_campaigns_plan():
    result = check(limits.PACKAGED_TABLE)
    assert result.returncode == 0, result.stderr


def test_the_check_fails_on_a_table_of_other_code_or_missing_a_limit(tmp_path):
    table = json.loads(limits.PACKAGED_TABLE.read_text())
    other = tmp_path / "other.json"
    other.write_text(json.dumps(table | {"code_sha256": "0" * 64}))
    result = check(other)
    assert result.returncode == 1 and "it is of other code" in result.stderr
    short = tmp_path / "short.json"
    short.write_text(json.dumps(table | {"limits": table["limits"][1:]}))
    result = check(short)
    assert result.returncode == 1 and "it misses 1 limits the campaigns plan" in result.stderr


def sample() -> list[tuple[limits.Where, limits.Entry]]:
    """Limits to search again: at the paper's time the first exact one of each fault kind
    and the first a beam's, and at the time campaign's substep the first of each kind at
    its longest period (the shorter ones are its searches again, at more periods)."""
    entries = limits.packaged_limits()
    chosen: dict[tuple, tuple[limits.Where, limits.Entry]] = {}
    for where, entry in sorted(entries.items()):
        scenario, dt, period = where
        kind = scenario.split()[0]
        key = (kind, entry[1]) if (dt, period) == (1.0, 1.0) else (kind, dt)
        if (dt, period) == (1.0, 1.0) or period == max(p for s, d, p in entries if d == dt):
            chosen.setdefault(key, (where, entry))
    return sorted(chosen.values())


SAMPLE = sample()


@pytest.mark.parametrize("where, entry", SAMPLE, ids=[" ".join(map(str, w)) for w, _ in SAMPLE])
def test_a_packaged_limit_is_what_the_search_finds(where, entry):
    assert limits.searched(where) == entry


def test_the_sample_holds_exact_and_beam_limits_at_both_times():
    chosen = SAMPLE
    assert {exact for _, (_, exact) in chosen} == {True, False}
    assert {(dt, period) for (_, dt, period), _ in chosen} >= {(1.0, 1.0)}
    assert len({dt for (_, dt, _), _ in chosen}) >= 2


def test_a_floor_takes_a_limit_from_its_table_and_searches_only_what_it_lacks():
    made_up = Limit("leak T1", 1.5, 2.5, (0,))
    floor = Floor(table={("leak T1", 1.0, 1.0): (made_up, False)})
    assert floor.of("leak T1") is made_up and not floor.exact("leak T1")
    assert floor.searches == 0
    assert (floor.of("leak T2"), floor.exact("leak T2")) == limits.searched(("leak T2", 1.0, 1.0))
    assert floor.searches == 1


def test_a_table_of_other_code_is_not_used(tmp_path):
    table = json.loads(limits.PACKAGED_TABLE.read_text())
    other = tmp_path / "other.json"
    other.write_text(json.dumps(table | {"code_sha256": "0" * 64}))
    assert limits.read_table(other)[1] and limits.packaged_limits(other) == {}


def test_the_digest_covers_every_module_of_the_simulator_the_search_imports():
    """What the search's modules import, read from their sources, is what importing the
    search loads (in a fresh process): a module the digest missed could change a limit
    and leave the table of 'this' code."""
    loaded = subprocess.run(
        [sys.executable, "-c", "import sys, c130_fuel_sim.limit; print(' '.join(sorted("
         "m for m in sys.modules if m.startswith('c130_fuel_sim.'))))"],
        capture_output=True, text=True, timeout=120, check=True).stdout.split()
    assert sorted(limits.search_sources()) == loaded
