"""What a plant declares about its state, its controls and its task, as plain Python
(converted to the WIT records by the SDK)."""

from dataclasses import dataclass, field
from typing import List, Optional


@dataclass
class StateEntry:
    """One state entry: name, SI unit, whether it is an angle, and the task's characteristic
    scale (> 0, in the entry's unit) the default cost weighs it by."""

    name: str
    unit: str
    angle: bool
    scale: float


@dataclass
class Variable:
    """One control entry: name and SI unit."""

    name: str
    unit: str


@dataclass
class Limit:
    """A limit on state entry `entry` (0-based): lower and/or upper bound, hard or soft."""

    entry: int
    lower: Optional[float]
    upper: Optional[float]
    hard: bool = False


@dataclass
class Linear:
    """A linear model: A (D x D) and B (D x U) row by row; continuous (dx/dt = Ax + Bu) or
    discrete (x' = Ax + Bu)."""

    continuous: bool
    a_rows: List[List[float]]
    b_rows: List[List[float]]


@dataclass
class Suggested:
    """A setting suggested for the run's policy or cost plugin."""

    role: str  # "policy" or "cost"
    key: str
    value: object


@dataclass
class Task:
    """The task: the target state, the region's half-widths, pilco's index sets (None: the
    defaults), suggested settings, limits and a linear model."""

    target: List[float]
    tolerance: List[float]
    policy_inputs: Optional[List[int]] = None
    model_inputs: Optional[List[int]] = None
    differences: Optional[List[int]] = None
    suggested: List[Suggested] = field(default_factory=list)
    limits: List[Limit] = field(default_factory=list)
    linear: Optional[Linear] = None

    def to_wire(self):
        from wit_world.exports import plant as w
        from . import settings as s

        def idx(x):
            return None if x is None else [int(i) for i in x]

        lin = None
        if self.linear is not None:
            a, b = self.linear.a_rows, self.linear.b_rows
            d, u = len(a), len(b[0]) if b else 0
            lin = w.LinearModel(
                self.linear.continuous,
                [float(a[i % d][i // d]) for i in range(d * d)],
                [float(b[i % d][i // d]) for i in range(d * u)],
            )
        roles = {"policy": w.SuggestedFor.POLICY, "cost": w.SuggestedFor.COST}
        from wit_world.imports import types as t

        return w.Task(
            target=[float(x) for x in self.target],
            tolerance=[float(x) for x in self.tolerance],
            policy_inputs=idx(self.policy_inputs),
            model_inputs=idx(self.model_inputs),
            differences=idx(self.differences),
            suggested=[w.SuggestedSetting(roles[x.role], t.Setting(x.key, s.to_wire(x.value))) for x in self.suggested],
            limits=[
                w.StateLimit(
                    int(l.entry),
                    None if l.lower is None else float(l.lower),
                    None if l.upper is None else float(l.upper),
                    bool(l.hard),
                )
                for l in self.limits
            ],
            linear=lin,
        )


def state(name: str, unit: str, scale: float) -> StateEntry:
    """A state entry that is not an angle."""
    return StateEntry(name, unit, False, float(scale))


def angle(name: str, scale: float) -> StateEntry:
    """An angle (rad): the policy, the model and the cost see its sine and cosine."""
    return StateEntry(name, "rad", True, float(scale))


def var(name: str, unit: str) -> Variable:
    """A control entry."""
    return Variable(name, unit)


def task(target, tolerance, **rest) -> Task:
    """A task with pilco's default index sets (give `policy_inputs=`, `suggested=`, ... to
    change them)."""
    return Task(list(target), list(tolerance), **rest)


def limit(entry: int, lower=None, upper=None, hard: bool = False) -> Limit:
    """A limit on a state entry, e.g. ``limit(1, -v_max, v_max)`` (soft)."""
    return Limit(entry, lower, upper, hard)


def linear(continuous: bool, a_rows, b_rows) -> Linear:
    """The plant's linear model, as written on paper (rows)."""
    return Linear(continuous, [list(r) for r in a_rows], [list(r) for r in b_rows])


def suggest_policy(key: str, value) -> Suggested:
    """A setting suggested for the run's policy plugin, e.g. ``suggest_policy("basis", 20)``."""
    return Suggested("policy", key, value)


def suggest_cost(key: str, value) -> Suggested:
    """A setting suggested for the run's cost plugin."""
    return Suggested("cost", key, value)
