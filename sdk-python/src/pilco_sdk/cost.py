"""Writing a cost in Python: subclass `Cost`, then export it with `Cost = export(MyCost)` in the
component's `app.py`.

The wrapper checks what the Rust SDK's does before the cost sees it: settings (declared once,
see `settings`), the context's lengths, `configure` before use, the state's length and
finiteness, the input Gaussian's sizes, finiteness, symmetry and diagonal. It checks what the
cost returns too — finite numbers, D-long `d*_dm`, D*D-long `d*_ds` — and turns an exception in
the cost's code into the error `other` naming it and its line.

Matrices: the cost gets the covariance as D rows (`s[i][j]`); it may return a D x D Jacobian
as D rows or flat column-major (the WIT layout, `types`). Derivatives with respect to the
covariance are the symmetric ones (`d/ds_ab = d/ds_ba`), as pilco's `lossSat` gives them.
"""

import copy
import math
from dataclasses import dataclass
from typing import List, Optional

from . import checks, settings as _settings


@dataclass
class Entry:
    """One entry of the augmented state: name, unit, the state entry it comes from, and its
    kind: "value", "sine" or "cosine"."""

    name: str
    unit: str
    source: int
    kind: str


@dataclass
class Context:
    """What the cost is told about the plant: the augmented state's length D and entries, the
    target (D entries) and the task's scales (D entries, > 0)."""

    state_dim: int
    entries: List[Entry]
    target: List[float]
    scales: List[float]


@dataclass
class Moments:
    """E[c(x)] and Var[c(x)] for x ~ N(m, s), with the four Jacobians when asked for."""

    mean: float
    var: float
    dmean_dm: Optional[list] = None
    dmean_ds: Optional[list] = None
    dvar_dm: Optional[list] = None
    dvar_ds: Optional[list] = None


class Cost:
    """A cost. Class attributes: `name`, `version`, `description`, `settings`, `range` (the
    smallest and largest value). Override `bind` (the context, after the settings are set),
    `eval` and `expected`."""

    name = "unnamed-cost"
    version = "0.1.0"
    description = ""
    settings: list = []
    range = (0.0, 1.0)

    def bind(self, context: Context) -> None:
        """Bind to a plant's augmented state; raise ValueError to refuse it."""

    def eval(self, x: List[float]) -> float:
        raise NotImplementedError("a cost must define eval()")

    def expected(self, m: List[float], s: List[List[float]], want_jacobians: bool) -> Moments:
        raise NotImplementedError("a cost must define expected()")


def _flat(what, x, d):
    """A D x D matrix as given (D rows or D*D column-major) -> D*D column-major, checked."""
    if x is not None and len(x) == d and d > 0 and isinstance(x[0], (list, tuple)):
        x = [float(x[i][j]) for j in range(d) for i in range(d)]
    return _vector(what, x, d * d)


def _vector(what, x, n):
    try:
        xs = [float(v) for v in x]
    except (TypeError, ValueError):
        xs = None
    if xs is None or len(xs) != n or not all(math.isfinite(v) for v in xs):
        raise checks._err(lambda t: t.PluginError_Other(f"cost returned an invalid {what} (expected {n} finite numbers): {x!r}"))
    return xs


def _wire_info(cost, d):
    from wit_world.exports import cost as w

    lo, hi = type(cost).range
    return w.CostInfo(
        name=cost.name,
        version=cost.version,
        description=cost.description,
        state_dim=d,
        range=(float(lo), float(hi)),
        settings=[_settings.describe(s) for s in type(cost).settings],
    )


def _context(ctx):
    from wit_world.imports import types as t

    kinds = {t.EntryKind.VALUE: "value", t.EntryKind.SINE: "sine", t.EntryKind.COSINE: "cosine"}
    return Context(
        int(ctx.state_dim),
        [Entry(e.name, e.unit, int(e.source), kinds[e.kind]) for e in ctx.entries],
        list(ctx.target),
        list(ctx.scales),
    )


class Cell:
    """The wrapper the export keeps: one configured cost and whether it is bound."""

    def __init__(self, cls):
        self.cls = cls
        cost = cls()
        _settings.defaults(cost, cls.settings)
        self.cost = cost
        self.d = 0
        self.bound = False

    def describe(self):
        return _wire_info(self.cost, self.d)

    def configure(self, ctx, given):
        d = int(ctx.state_dim)
        checks.vector("context.target", ctx.target, d)
        checks.vector("context.scales", ctx.scales, d)
        checks.length("context.entries", ctx.entries, d)
        next_cost = copy.deepcopy(self.cost)
        _settings.apply(next_cost, self.cls.settings, given)
        context = _context(ctx)
        checks.guarded("configure", lambda: checks.consistent(lambda: next_cost.bind(context)))
        self.cost, self.d, self.bound = next_cost, d, True
        return self.describe()

    def _ready(self):
        if not self.bound:
            checks.bad_state("configure the cost before using it")

    def eval(self, x):
        self._ready()
        checks.vector("state", x, self.d)
        c = checks.guarded("eval", lambda: self.cost.eval(list(x)))
        return _vector("cost", [c], 1)[0]

    def expected(self, g, want):
        from wit_world.exports import cost as w

        self._ready()
        d = self.d
        m, s = checks.gaussian("input", g, d)
        mo = checks.guarded("expected", lambda: self.cost.expected(m, s, bool(want)))
        mean, var = _vector("mean and var", [mo.mean, mo.var], 2)
        jac = None
        if want:
            jac = w.CostJacobians(
                _vector("dmean_dm", mo.dmean_dm, d),
                _flat("dmean_ds", mo.dmean_ds, d),
                _vector("dvar_dm", mo.dvar_dm, d),
                _flat("dvar_ds", mo.dvar_ds, d),
            )
        return w.CostMoments(mean, var, jac)


def export(cls):
    """The class componentize-py exports as the component's `cost` interface, for the cost
    class `cls`: write ``Cost = export(MyCost)`` in `app.py`."""
    from wit_world import exports

    the_cell = checks.lazy(lambda: Cell(cls))

    class Exported(exports.Cost):
        def describe(self):
            return the_cell().describe()

        def configure(self, context, settings):
            return the_cell().configure(context, settings)

        def eval(self, state):
            return the_cell().eval(state)

        def expected(self, input, want_jacobians):
            return the_cell().expected(input, want_jacobians)

    Exported.__name__ = "Cost"
    Exported.__qualname__ = "Cost"
    return Exported
