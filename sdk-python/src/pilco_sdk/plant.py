"""Writing a plant in Python: subclass `Plant`, then export it with `Plant = export(MyPlant)`
in the component's `app.py`.

The SDK's wrapper does the contract's chores, as the Rust SDK's does: unknown or badly typed
settings are refused before the plant sees them, a failed `configure` leaves the previous
configuration in place, `step` before `reset`, wrong-length or NaN controls are errors,
controls are clipped to the declared bounds, the state the plant returns is checked, the time
since `reset` is counted in steps of `dt` unless the plant keeps its own clock, and an
exception in the plant's code becomes the error `other` naming the exception and the line
(instead of a trap that loses the instance).
"""

import copy
from dataclasses import dataclass, field
from typing import List, Optional

from . import checks, settings as _settings
from .task import Task, StateEntry, Variable, task as _default_task


@dataclass
class Info:
    """What a plant is under its current settings (the WIT `plant-info` without the name,
    version, description and settings, which the SDK takes from the class)."""

    state: List[StateEntry]
    control: List[Variable]
    dt: float
    control_min: List[float]
    control_max: List[float]
    initial_mean: List[float]
    initial_cov: List[float]
    task: Task
    horizon: int
    reset_limit_ms: int = 0


class Plant:
    """A plant. Class attributes: `name`, `version`, `description`, `settings` (a list of
    `pilco_sdk.settings` specs); the SDK sets each setting's value as an attribute before any
    method runs (the defaults first). Override `info`, `reset` and `step`; `configured`,
    `truth`, `time`, `halted` and `stop` when the plant needs them."""

    name = "unnamed-plant"
    version = "0.1.0"
    description = ""
    settings: list = []

    def configured(self) -> None:
        """Called after the settings were applied (and once with the defaults): check them
        together or derive what depends on them; raise ValueError to refuse the combination."""

    def info(self) -> Info:
        raise NotImplementedError("a plant must define info()")

    def reset(self, seed: int, episode: int) -> List[float]:
        """Start an episode; return the initial observed state (D entries)."""
        raise NotImplementedError("a plant must define reset()")

    def step(self, control: List[float]) -> List[float]:
        """Apply `control` (U entries, already clipped) for dt seconds; return the next
        observed state (D entries)."""
        raise NotImplementedError("a plant must define step()")

    def truth(self) -> Optional[List[float]]:
        """The noise-free state, if the plant knows it (for reporting)."""
        return None

    def time(self) -> Optional[float]:
        """The plant's own clock since reset (s); by default the SDK counts steps × dt."""
        return None

    def halted(self) -> bool:
        """Whether the plant stopped following the controls this episode (an emergency stop)."""
        return False

    def stop(self) -> None:
        """End the episode (a bridge stops its motors)."""


def _wire_info(plant: Plant, info: Info):
    from wit_world.exports import plant as w

    return w.PlantInfo(
        name=plant.name,
        version=plant.version,
        description=plant.description,
        state=[w.StateEntry(e.name, e.unit, e.angle, float(e.scale)) for e in info.state],
        control=[w.Variable(v.name, v.unit) for v in info.control],
        dt=float(info.dt),
        control_min=[float(x) for x in info.control_min],
        control_max=[float(x) for x in info.control_max],
        initial_state=checks.wire_gaussian(info.initial_mean, info.initial_cov),
        task=info.task.to_wire(),
        horizon=int(info.horizon),
        reset_limit_ms=int(info.reset_limit_ms),
        settings=[_settings.describe(s) for s in type(plant).settings],
    )


class Cell:
    """The wrapper the export keeps: one configured plant, its description, the step count."""

    def __init__(self, cls):
        self.cls = cls
        plant = cls()
        _settings.defaults(plant, cls.settings)
        plant.configured()
        self.plant = plant
        self.info = plant.info()
        self.wire = _wire_info(plant, self.info)
        self.steps = None

    def describe(self):
        return self.wire

    def configure(self, given):
        next_plant = copy.deepcopy(self.plant)
        _settings.apply(next_plant, self.cls.settings, given)
        checks.guarded("configure", lambda: checks.consistent(next_plant.configured))
        info = checks.guarded("describe", next_plant.info)
        wire = checks.guarded("describe", lambda: _wire_info(next_plant, info))
        self.plant, self.info, self.wire, self.steps = next_plant, info, wire, None
        return wire

    def _observation(self, state):
        from wit_world.exports import plant as w

        d = len(self.info.state)
        state = checks.returned_state(state, d)
        time = self.plant.time()
        if time is None:
            time = (self.steps or 0) * self.info.dt
        truth = self.plant.truth()
        if truth is not None:
            truth = checks.returned_state(truth, d, "noise-free state")
        return w.Observation(state, float(time), truth, bool(self.plant.halted()))

    def reset(self, seed, episode):
        self.steps = None
        x = checks.guarded("reset", lambda: self.plant.reset(seed, episode))
        self.steps = 0
        return checks.guarded("reset", lambda: self._observation(x))

    def step(self, control):
        if self.steps is None:
            checks.bad_state("step called before reset")
        info = self.info
        checks.vector("control", control, len(info.control))
        u = [min(max(x, lo), hi) for x, lo, hi in zip(control, info.control_min, info.control_max)]
        x = checks.guarded("step", lambda: self.plant.step(u))
        self.steps += 1
        return checks.guarded("step", lambda: self._observation(x))

    def stop(self):
        checks.guarded("stop", self.plant.stop)


def export(cls):
    """The class componentize-py exports as the component's `plant` interface, for the plant
    class `cls`: write ``Plant = export(MyPlant)`` in `app.py`."""
    from wit_world import exports

    the_cell = checks.lazy(lambda: Cell(cls))

    class Exported(exports.Plant):
        def describe(self):
            return the_cell().describe()

        def configure(self, settings):
            return the_cell().configure(settings)

        def reset(self, seed, episode):
            return the_cell().reset(seed, episode)

        def step(self, control):
            return the_cell().step(control)

        def stop(self):
            return the_cell().stop()

    Exported.__name__ = "Plant"
    Exported.__qualname__ = "Plant"
    return Exported
