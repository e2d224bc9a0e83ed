"""Fault scenarios (``shared/docs/model.md``, "Faults beyond leaks"), with no ROS and no
compiled code in them: the one parser of the ``KIND COMPONENT [NAME=VALUE]`` form, the
canonical text every output uses, and what a scenario changes in one step of the model.

    leak T2                      pump_failure T1 + valve_stuck_closed V1
    leak T2 F=16 onset=5         sensor_bias T3 b=-5 onset=3.5
    leak T2 ramp=10              pump_degraded T1 c=0 onset=4 ramp=10 (a pump that fails)
    none, 0                      the paper's numbers: 0 is none, 1-6 are leak T1 ... leak T4

A scenario is one fault or several joined by ``+``, at most one per component. A kind
strikes one part of a tank or a valve: the tank itself (a leak), its pump, its level
sensor, or the valve; so a tank may leak beside a failed pump or a faulty sensor of its
own (model.md: "a failed tank's fuel ... still leaks"), but one sensor cannot be biased
and stuck at once, nor one tank leak twice. The canonical form lists the faults by kind (``KINDS`` order), then by component
(tank or valve order), each with the magnitudes, onsets and ramps that differ from the
defaults.

A fault with a magnitude may grow (model.md, "Wear"): ``ramp=T`` (a time, 0: abrupt) grows
it linearly from nothing at its onset to its full value at ``onset + T``, by
``phi(t) = min(1, (t - onset) / T)`` at the start of a substep or at a measurement
(``growth``). Its effective magnitude at a time (``effective``) is what the plant
publishes as the ground truth of wear (``Scenario.health``).

The model takes a scenario as its *effects* at a substep: a ``(5, 6)`` array whose rows
are ``EFFECT_ROWS``, so one compiled kernel steps every kind (``model.state_step``): with
no fault the rows are the paper's model exactly (no drain, every pump at full capacity,
valves as commanded at full flow), and the kernel computes the same doubles as before.
The effects are constant between the onsets and the ends of ramps, and change every
substep while a fault grows (``Scenario.ramping``).
"""
from __future__ import annotations

import bisect
import functools
import math
import re
from dataclasses import dataclass, field, replace
from typing import NoReturn

import numpy as np

from .fuel_system import DEFAULT_LEAK_CONSTANT, N_TANKS, TANKS, VALVES


class FaultError(ValueError):
    """A fault string that names no fault; the message names the string, what is wrong
    and what is allowed."""


@dataclass(frozen=True)
class Kind:
    name: str
    components: tuple[str, ...]
    """The components it can strike: the tanks or the valves."""
    part: str
    """What of the component it strikes: ``tank``, ``pump``, ``sensor`` or ``valve``; a
    scenario holds at most one fault per part of a component."""
    magnitude: str | None = None
    """The name of its magnitude (``F``, ``k``, ``b``), None if it has none."""
    default: float | None = None
    low: float | None = None
    high: float | None = None
    open_interval: bool = False
    """``low < m < high`` instead of ``low <= m <= high``."""
    nonzero: bool = False
    """0 is no fault, so not a magnitude."""
    grows: bool = False
    """Whether it takes ``ramp=T`` (a magnitude that grows from nothing to its value)."""
    health: str | None = None
    """The magnitude its health reports (``effective``): its own, or a pump failure's
    capacity ``c`` (0); None for a kind that has none (a stuck valve or sensor)."""
    meaning: str = ""

    @property
    def sort(self) -> str:
        return "tank" if self.components == TANKS else "valve"

    @property
    def bounds(self) -> tuple[float, float]:
        """(low, high) of its magnitude; FaultError for a kind that has none."""
        if self.low is None or self.high is None:
            raise FaultError(f"{self.name} has no magnitude")
        return self.low, self.high

    def allowed(self) -> str:
        low, high = self.bounds
        if self.open_interval:
            return f"{_text(low)} < {self.magnitude} < {_text(high)}"
        return (f"{self.magnitude} in [{_text(low)}, {_text(high)}]"
                + (", not 0" if self.nonzero else ""))

    def check(self, value: float) -> bool:
        low, high = self.bounds
        if not math.isfinite(value) or (self.nonzero and value == 0):
            return False
        if self.open_interval:
            return low < value < high
        return low <= value <= high


#: Every kind, in canonical order, with the component it strikes and its magnitude.
KINDS = (
    Kind("leak", TANKS, "tank", "F", DEFAULT_LEAK_CONSTANT, 0.1, 1e6, grows=True,
         health="F", meaning="the tank also loses P_i dt / F each step"),
    Kind("pump_failure", TANKS, "pump", health="c", meaning="the tank feeds no engine"),
    Kind("pump_degraded", TANKS, "pump", "c", 0.5, 0.0, 1.0, grows=True, health="c",
         meaning="the tank's pump delivers at most c 2E a substep (both engines' demand)"),
    Kind("valve_stuck_closed", VALVES, "valve",
         meaning="the valve stays closed whatever is commanded"),
    Kind("valve_stuck_open", VALVES, "valve",
         meaning="the valve stays open whatever is commanded"),
    Kind("valve_degraded", VALVES, "valve", "k", 0.25, 0.0, 1.0, open_interval=True,
         grows=True, health="k", meaning="the valve passes fuel with flow coefficient k"),
    Kind("sensor_bias", TANKS, "sensor", "b", 10.0, -100.0, 100.0, nonzero=True, grows=True,
         health="b", meaning="the tank's sensor reads max(0, y + b) (b != 0, level units)"),
    Kind("sensor_stuck", TANKS, "sensor",
         meaning="the tank's sensor repeats its reading of the onset step"),
)
KIND_BY_NAME = {kind.name: kind for kind in KINDS}
SENSOR_KINDS = ("sensor_bias", "sensor_stuck")
GROWING_KINDS = tuple(kind.name for kind in KINDS if kind.grows)
#: The latest onset a fault may have (the fault injector's onset bound), and the longest ramp.
MAX_ONSET = 1_000_000
#: Times closer than this are the same time (a substep's start computed as ``i * plant_dt``
#: against an onset written in decimal): model time is in seconds, substeps are at least 1 ms.
TIME_TOLERANCE = 1e-9
NONE_TEXT = "none"

#: Rows of a scenario's effects on one step of the model (``Scenario.effects``).
DRAIN, PUMP, GATE, FORCE, FLOW = range(5)
EFFECT_ROWS = ("drain", "pump", "gate", "force", "flow")
"""drain: leak rate 1/F per tank (0 healthy); pump: the capacity c of the tank's pump (1
healthy, 0 failed: it feeds no engine; a pump with c > 0 is working for the end test);
gate and force: the applied valve is ``commanded * gate + force`` (a stuck-closed valve has
gate 0, force 0; stuck open gate 0, force 1; healthy gate 1, force 0); flow: the valve's
flow coefficient k (1 healthy)."""


def _text(value: float) -> str:
    """A magnitude as the canonical form writes it: the shortest text that reads back to
    the same double, without a trailing ``.0``."""
    text = repr(float(value))
    return text[:-2] if text.endswith(".0") else text


@dataclass(frozen=True)
class Fault:
    kind: str
    component: str
    magnitude: float | None = None
    """None for a kind without one; otherwise its value (the default when not written)."""
    onset: float = 0.0
    """The time it applies from: a tank or valve fault changes every substep that starts at
    or after it, a sensor fault every measurement taken at or after it (model.md, "Onsets
    are times"; at the paper's period of 1, time k is step k)."""
    ramp: float = 0.0
    """The time it takes to grow to its full magnitude from its onset (0: abrupt)."""

    @property
    def spec(self) -> Kind:
        return KIND_BY_NAME[self.kind]

    @property
    def value(self) -> float:
        """Its magnitude; FaultError for a kind that has none."""
        if self.magnitude is None:
            raise FaultError(f"{self.kind} has no magnitude")
        return self.magnitude

    @property
    def index(self) -> int:
        """The tank's or the valve's position in the model's order (0-5)."""
        return self.spec.components.index(self.component)

    @property
    def sensor(self) -> bool:
        return self.kind in SENSOR_KINDS

    @property
    def struck(self) -> tuple[str, str]:
        """(component, part): what no second fault of a scenario may strike."""
        return self.component, self.spec.part

    def struck_text(self) -> str:
        part = self.spec.part
        return f"{part} {self.component}" if part in ("tank", "valve") \
            else f"{self.component}'s {part}"

    def __str__(self) -> str:
        words = [self.kind, self.component]
        spec = self.spec
        if spec.magnitude and self.magnitude != spec.default:
            words.append(f"{spec.magnitude}={_text(self.value)}")
        if self.onset:
            words.append(f"onset={_text(self.onset)}")
        if self.ramp:
            words.append(f"ramp={_text(self.ramp)}")
        return " ".join(words)

    def _order(self) -> tuple[int, int]:
        return KINDS.index(self.spec), self.index


def _parse_fault(text: str, whole: str, default_leak_constant: float,
                 default_onset: float) -> Fault:
    def fail(problem: str) -> NoReturn:
        raise FaultError(f"fault {whole!r}: {problem}")

    words = text.split()
    if not words:
        fail("an empty fault between '+' signs")
    kind = KIND_BY_NAME.get(words[0])
    if kind is None:
        fail(f"unknown kind {words[0]!r}; the kinds are {', '.join(KIND_BY_NAME)} "
             "(or none, or a paper fault number 0-6)")
    if len(words) < 2:
        fail(f"{kind.name} needs a {kind.sort} ({' '.join(kind.components)})")
    component = words[1]
    if component not in kind.components:
        fail(f"{kind.name} takes a {kind.sort} ({' '.join(kind.components)}), not "
             f"{component!r}")
    names = [n for n in (kind.magnitude, "onset", "ramp" if kind.grows else None) if n]
    magnitude = default_leak_constant if kind.name == "leak" else kind.default
    times = {"onset": default_onset, "ramp": 0.0}
    seen = set()
    for word in words[2:]:
        name, equals, value = word.partition("=")
        if name == "ramp" and equals and not kind.grows:
            fail(f"{kind.name} has no ramp: only a magnitude grows ("
                 + ", ".join(GROWING_KINDS) + " take ramp=T)")
        if not equals or name not in names:
            fail(f"{word!r} is not one of {kind.name}'s settings ("
                 + ", ".join(f"{n}=VALUE" for n in names) + ")")
        if name in seen:
            fail(f"{name} is given twice")
        seen.add(name)
        if name in times:
            if not re.fullmatch(r"\d+(\.\d+)?", value) or float(value) > MAX_ONSET:
                fail(f"{name} must be a time in [0, {MAX_ONSET}] (e.g. 5 or 3.5), not "
                     f"{value!r}")
            times[name] = float(value)
            continue
        try:
            magnitude = float(value)
        except ValueError:
            fail(f"{name} must be a number, not {value!r}")
        if not kind.check(magnitude):
            fail(f"{word} is out of range ({kind.allowed()})")
    return Fault(kind.name, component, magnitude if kind.magnitude else None, times["onset"],
                 times["ramp"])


def parse(text: str | int | np.integer | Scenario,
          default_leak_constant: float = DEFAULT_LEAK_CONSTANT,
          default_onset: float = 0.0) -> Scenario:
    """The scenario ``text`` writes (a scenario string, a paper fault number 0-6, or a
    Scenario); FaultError saying why not. A leak that writes no F takes
    ``default_leak_constant``, a fault that writes no onset ``default_onset``."""
    if isinstance(text, Scenario):
        return text
    if not KIND_BY_NAME["leak"].check(float(default_leak_constant)):
        raise FaultError(f"leak constant {default_leak_constant!r} is out of range "
                         f"({KIND_BY_NAME['leak'].allowed()})")
    if not 0 <= float(default_onset) <= MAX_ONSET:
        raise FaultError(f"onset {default_onset!r} is out of range [0, {MAX_ONSET}]")
    if isinstance(text, (int, np.integer)) and not isinstance(text, bool):
        text = str(int(text))
    if not isinstance(text, str):
        raise FaultError(f"fault {text!r}: a fault is a string such as 'leak T2' or a "
                         "paper fault number 0-6")
    return _parse_text(text, float(default_leak_constant), float(default_onset))


@functools.lru_cache(maxsize=4096)
def _parse_text(text: str, default_leak_constant: float, default_onset: float) -> Scenario:
    """``parse`` of a string, remembered: a bag's evaluation reads the same few scenario
    strings in every trial's events (a Scenario is immutable; a FaultError is raised
    again each time, never remembered)."""
    whole = text.strip()
    if re.fullmatch(r"-?\d+", whole):
        number = int(whole)
        if not 0 <= number <= N_TANKS:
            raise FaultError(f"fault {text!r}: the paper's fault numbers are 0 (none) and "
                             "1-6 (a leak in T1 T2 TLA TRA T3 T4)")
        if number == 0:
            return NO_FAULT
        return Scenario((Fault("leak", TANKS[number - 1], float(default_leak_constant),
                               float(default_onset)),))
    if whole == NONE_TEXT:
        return NO_FAULT
    parts = [part.strip() for part in whole.split("+")]
    if NONE_TEXT in parts:
        raise FaultError(f"fault {text!r}: 'none' stands alone, never beside a fault")
    found = [_parse_fault(part, text, default_leak_constant, default_onset) for part in parts]
    struck = [f.struck for f in found]
    for fault in found:
        if struck.count(fault.struck) > 1:
            raise FaultError(f"fault {text!r}: two faults on {fault.struck_text()} (a "
                             "scenario has at most one fault per tank, pump, sensor and "
                             "valve)")
    return Scenario(tuple(found))


@dataclass(frozen=True)
class Scenario:
    """What is wrong in a trial: no fault, or several on distinct components. Immutable
    and hashable; ``str`` is the canonical form."""

    faults: tuple[Fault, ...] = ()
    # What the plant asks at every substep, worked out once: the times where the effects
    # jump (onsets) or stop changing (ramps' ends), the effects of the grown faults from
    # each, the faults that grow, and the sensor faults.
    _onsets: tuple[float, ...] = field(init=False, repr=False, compare=False, default=())
    _changes: tuple[float, ...] = field(init=False, repr=False, compare=False, default=())
    _segments: tuple[np.ndarray, ...] = field(init=False, repr=False, compare=False,
                                              default=())
    _ramps: tuple[Fault, ...] = field(init=False, repr=False, compare=False, default=())
    _sensors: tuple[Fault, ...] = field(init=False, repr=False, compare=False, default=())
    # known_at's and actuation's answers, asked at every decision of a controller
    _derived: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        faults = tuple(sorted(self.faults, key=Fault._order))
        object.__setattr__(self, "faults", faults)
        struck = [f.struck for f in faults]
        if len(set(struck)) != len(struck):
            raise FaultError(f"fault {str(self)!r}: at most one fault per tank, pump, sensor "
                             "and valve")
        acting = [f for f in faults if not f.sensor]
        object.__setattr__(self, "_onsets", tuple(sorted({f.onset for f in acting})))
        changes = tuple(sorted({f.onset + f.ramp for f in acting} | set(self._onsets)))
        object.__setattr__(self, "_changes", changes)
        object.__setattr__(self, "_segments", tuple(
            _effects(tuple(f for f in acting if f.onset + f.ramp <= change))
            for change in changes))
        object.__setattr__(self, "_ramps", tuple(f for f in acting if f.ramp))
        object.__setattr__(self, "_sensors", tuple(f for f in faults if f.sensor))

    def __str__(self) -> str:
        return " + ".join(map(str, self.faults)) if self.faults else NONE_TEXT

    def __bool__(self) -> bool:
        return bool(self.faults)

    # --- views --------------------------------------------------------------------------
    @property
    def onset(self) -> float:
        """The time from which any of its faults applies (0 for no fault)."""
        return min((f.onset for f in self.faults), default=0.0)

    @property
    def kinds(self) -> tuple[str, ...]:
        """The kinds it holds, in canonical order, each once."""
        return tuple(dict.fromkeys(f.kind for f in self.faults))

    def of_kind(self, kind: str) -> tuple[Fault, ...]:
        return tuple(f for f in self.faults if f.kind == kind)

    @property
    def leak(self) -> Fault | None:
        """Its first leak (None without one): what the paper's fields describe."""
        leaks = self.of_kind("leak")
        return leaks[0] if leaks else None

    @property
    def paper_fault(self) -> int:
        """The paper's number of its first leak's tank (1-6), 0 without a leak."""
        return self.leak.index + 1 if self.leak else 0

    def actuation(self) -> Scenario:
        """Without its sensor faults: what changes the dynamics (the prediction models)."""
        if not self._sensors:
            return self
        if "actuation" not in self._derived:
            self._derived["actuation"] = Scenario(tuple(f for f in self.faults if not f.sensor))
        return self._derived["actuation"]

    def sensing(self) -> tuple[Fault, ...]:
        return self._sensors

    @property
    def acting_onsets(self) -> tuple[float, ...]:
        """The times at which its effects on the model jump (its tank and valve faults'
        onsets): none after 0, and nothing ``ramping``, means the same model every
        substep."""
        return self._onsets

    def ramping(self, time: float) -> bool:
        """Whether a tank or valve fault is growing at ``time`` (reached, not yet at its
        full magnitude): its effects differ from one substep to the next."""
        return any(_reached(time, f.onset) and not _reached(time, f.onset + f.ramp)
                   for f in self._ramps)

    @property
    def grows(self) -> bool:
        """Whether any of its faults has a ramp."""
        return any(f.ramp for f in self.faults)

    @property
    def paper_dynamics(self) -> bool:
        """Whether its dynamics are one of the paper's seven: no fault or a single leak,
        sensor faults aside (they change the readings only). Such a scenario is told
        completely by the paper's fault number (with its F)."""
        acting = self.actuation().faults
        return not acting or (len(acting) == 1 and acting[0].kind == "leak"
                              and not acting[0].ramp)

    # --- derived scenarios --------------------------------------------------------------
    def delayed(self, delay: float) -> Scenario:
        """Each fault from ``delay`` (time) later: a diagnosis that comes after the onset."""
        return Scenario(tuple(replace(f, onset=f.onset + delay) for f in self.faults))

    def known_at(self, time: float) -> Scenario:
        """The faults present at ``time``, as present from now on (time 0 is ``time``):
        what a look-ahead from then predicts with. A grown fault is present from 0 at its
        full magnitude (abrupt); one still growing keeps growing as it does, from an onset
        before now (negative: ``onset - time``), so its ``effects(0)`` are those of
        ``time``."""
        if any(_reached(time, f.onset) and not _reached(time, f.onset + f.ramp)
               for f in self.faults if f.ramp):
            return Scenario(tuple(_known(f, time) for f in self.faults
                                  if _reached(time, f.onset)))
        present = sum(_reached(time, f.onset) for f in self.faults)
        key = ("known", present)
        if key not in self._derived:
            self._derived[key] = Scenario(tuple(_known(f, time) for f in self.faults
                                                if _reached(time, f.onset)))
        return self._derived[key]

    def nominal(self) -> Scenario:
        """The same kinds and components with their default magnitudes: a model that is
        wrong about how fast a tank leaks or how much a valve passes."""
        return Scenario(tuple(replace(f, magnitude=f.spec.default) for f in self.faults))

    def neighbour(self) -> Scenario:
        """Every fault moved to the neighbouring component (T1-T2, TLA-TRA, T3-T4, and the
        same for the valves): a diagnoser that confuses components side by side."""
        return Scenario(tuple(replace(f, component=f.spec.components[f.index ^ 1])
                              for f in self.faults))

    def starting_at(self, time: float) -> Scenario:
        """The faults that write no onset of their own (onset 0) from ``time`` instead."""
        return Scenario(tuple(f if f.onset else replace(f, onset=float(time))
                              for f in self.faults))

    # --- what it does to the model --------------------------------------------------------
    def effects(self, time: float = 0.0) -> np.ndarray:
        """The ``(5, 6)`` rows (``EFFECT_ROWS``) of a substep that starts at ``time``
        (read-only; the same array for every substep between two changes, a new one for
        each substep of a fault that grows)."""
        segment = bisect.bisect_right(self._changes, time + TIME_TOLERANCE) - 1
        rows = self._segments[segment] if segment >= 0 else NOMINAL_EFFECTS
        growing = [f for f in self._ramps
                   if _reached(time, f.onset) and not _reached(time, f.onset + f.ramp)]
        if not growing:
            return rows
        rows = rows.copy()
        for fault in growing:
            apply_effect(rows, fault, growth(fault, time))
        rows.flags.writeable = False
        return rows

    def health_channels(self) -> tuple[str, ...]:
        """The channels of its health (``KIND COMPONENT MAGNITUDE``, e.g. ``leak T2 F``):
        one for each fault with a magnitude, a pump failure's capacity included."""
        return tuple(f"{f.kind} {f.component} {f.spec.health}" for f in self.faults
                     if f.spec.health)

    def health(self, time: float) -> list[float]:
        """The true effective magnitude of each of its ``health_channels`` at ``time``
        (``effective``): the ground truth of wear, never shown to a controller."""
        return [effective(f, time) for f in self.faults if f.spec.health]

    def measure(self, measured: np.ndarray, time: float,
                held: dict[int, float]) -> np.ndarray:
        """What the sensors publish of the state measured at ``time`` given its (noisy)
        reading ``measured``. ``held`` keeps each stuck sensor's reading at its onset for
        the trial (a new dict per trial)."""
        out = measured
        for fault in self._sensors:
            grown = growth(fault, time)
            if not grown:
                continue
            if out is measured:
                out = np.array(measured, dtype=float)
            i = fault.index
            if fault.kind == "sensor_bias":
                out[i] = max(0.0, out[i] + (fault.value if grown == 1.0
                                            else grown * fault.value))
            else:
                out[i] = held.setdefault(i, float(out[i]))
        return out


def growth(fault: Fault, time: float) -> float:
    """phi(t) of model.md's "Wear": 0 before the onset, ``(t - onset) / ramp`` while it
    grows, 1 (exactly) from its ramp's end on, and from the onset for an abrupt fault."""
    if not _reached(time, fault.onset):
        return 0.0
    if _reached(time, fault.onset + fault.ramp):
        return 1.0
    return max(0.0, (time - fault.onset) / fault.ramp)


def _toward(healthy: float, full: float, grown: float) -> float:
    """A magnitude ``grown`` (phi) of the way from its healthy value to its full one:
    model.md's ``1 - phi (1 - k)``, the full value itself (to the bit) once grown."""
    return full if grown == 1.0 else healthy - grown * (healthy - full)


def effective(fault: Fault, time: float) -> float:
    """Its true magnitude at ``time``, in its own terms: a leak's F (``F / phi``; infinite
    before it flows), a pump's capacity c (a failed pump's 0 from its onset), a valve's
    flow coefficient k, a sensor's bias b; the healthy value (inf, 1, 1, 0) before the
    onset."""
    grown = growth(fault, time)
    if fault.kind == "leak":
        return fault.value if grown == 1.0 else fault.value / grown if grown else math.inf
    if fault.kind == "pump_failure":
        return 0.0 if grown else 1.0
    if fault.kind == "sensor_bias":
        return _toward(0.0, fault.value, grown)
    return _toward(1.0, fault.value, grown)


def growth_rate(fault: Fault) -> float:
    """How fast it grows while it grows, per unit time, in the terms its effect changes
    (model.md's "Wear"): a leak's drain ``1 / F``, the capacity ``1 - c`` a pump loses, the
    flow coefficient ``1 - k`` a valve loses, a sensor's bias ``b``; 0 for an abrupt
    fault. What a diagnoser of wear can see of a ramp still growing: its full size and
    duration are told apart only once it stops."""
    if not fault.ramp:
        return 0.0
    change = {"leak": lambda m: 1.0 / m, "sensor_bias": lambda m: m}.get(
        fault.kind, lambda m: 1.0 - m)(fault.value)
    return change / fault.ramp


def apply_effect(rows: np.ndarray, fault: Fault, grown: float = 1.0) -> None:
    """What ``fault`` does to a substep of the model, written into ``rows``
    (``EFFECT_ROWS``; a sensor fault does nothing there), grown ``grown`` (phi) of the way
    to its full magnitude: a leak drains ``phi / F``, a pump's capacity and a valve's flow
    coefficient are ``1 - phi (1 - c)`` and ``1 - phi (1 - k)``."""
    i = fault.index
    if fault.kind == "leak":
        rows[DRAIN, i] = 1.0 / fault.value if grown == 1.0 else grown / fault.value
    elif fault.kind == "pump_failure":
        rows[PUMP, i] = 0.0
    elif fault.kind == "pump_degraded":
        rows[PUMP, i] = _toward(1.0, fault.value, grown)
    elif fault.kind == "valve_stuck_closed":
        rows[GATE, i] = 0.0
    elif fault.kind == "valve_stuck_open":
        rows[GATE, i], rows[FORCE, i] = 0.0, 1.0
    elif fault.kind == "valve_degraded":
        rows[FLOW, i] = _toward(1.0, fault.value, grown)


def _fault_free() -> np.ndarray:
    rows = np.zeros((len(EFFECT_ROWS), N_TANKS))
    rows[PUMP] = rows[GATE] = rows[FLOW] = 1.0
    return rows


@functools.lru_cache(maxsize=4096)
def _effects(active: tuple[Fault, ...]) -> np.ndarray:
    rows = _fault_free()
    for fault in active:
        apply_effect(rows, fault)
    rows.flags.writeable = False
    return rows


#: The effects of the fault-free model.
NOMINAL_EFFECTS = _effects(())


NO_FAULT = Scenario()


#: Per component (tank or valve position 0-5): what ``features`` holds of a scenario.
FEATURES_PER_COMPONENT = ("leak", "pump_failure", "sensor_bias", "sensor_stuck",
                          "valve_stuck_closed", "valve_stuck_open", "valve_degraded")
N_FEATURES = N_TANKS * len(FEATURES_PER_COMPONENT)


def features(scenario: Scenario) -> np.ndarray:
    """A scenario as a fixed-length vector (``N_FEATURES``: 7 per position, in the order
    of ``FEATURES_PER_COMPONENT``, tank and valve i sharing position i): the leak's rate
    relative to the default F (1 for F = 8), the capacity a pump lost (1 - c: 1 for a
    failed pump, in the ``pump_failure`` column), the bias / 100, 1 for a stuck sensor, 1
    for a valve stuck closed or open, and a degraded valve's 1 - k. All 0 for no fault.
    Onsets and ramps are not in it: it describes the faults present now, grown."""
    out = np.zeros((N_TANKS, len(FEATURES_PER_COMPONENT)))
    for fault in scenario.faults:
        kind = "pump_failure" if fault.kind == "pump_degraded" else fault.kind
        out[fault.index, FEATURES_PER_COMPONENT.index(kind)] = {
            "leak": lambda m: DEFAULT_LEAK_CONSTANT / m, "sensor_bias": lambda m: m / 100.0,
            "pump_degraded": lambda m: 1.0 - m,
            "valve_degraded": lambda m: 1.0 - m}.get(fault.kind, lambda m: 1.0)(fault.magnitude)
    return out.ravel()


def canonical(text: str | int | np.integer | Scenario, **defaults: float) -> str:
    """The canonical form of a fault string or number (FaultError if it is none)."""
    return str(parse(text, **defaults))


def paper_scenario(fault: int, leak_constant: float = DEFAULT_LEAK_CONSTANT,
                   onset_step: float = 0.0) -> Scenario:
    """The paper's fault ``fault`` (0 none, 1-6 a leak in T1 ... T4)."""
    return parse(int(fault), leak_constant, onset_step)


def _known(fault: Fault, time: float) -> Fault:
    """``fault``, present at ``time``, as a look-ahead from then knows it (``known_at``)."""
    if fault.ramp and not _reached(time, fault.onset + fault.ramp):
        return replace(fault, onset=fault.onset - time)
    return replace(fault, onset=0.0, ramp=0.0)


def _reached(time: float, onset: float) -> bool:
    """Whether a fault of ``onset`` applies at ``time`` (within ``TIME_TOLERANCE``)."""
    return time + TIME_TOLERANCE >= onset


def time_text(value: float) -> str:
    """A time as the canonical form and the announcements write it (``5``, ``3.5``)."""
    return _text(value)
