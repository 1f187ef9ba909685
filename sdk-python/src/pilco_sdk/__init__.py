"""pilco-sdk for Python: write pilco-host plants (and costs) in Python, built into sandboxed
WebAssembly components with componentize-py.

    import math
    import pilco_sdk as pilco
    from pilco_sdk.settings import number, positive

    class Lag(pilco.Plant):
        name = "first-order-lag"
        settings = [number("tau", 0.5, "s", "time constant, > 0", check=positive)]
        def info(self):
            return pilco.Info(state=[pilco.state("x", "", 0.1)], control=[pilco.var("u", "")], ...)
        def reset(self, seed, episode): ...
        def step(self, u): ...

    Plant = pilco.export_plant(Lag)

See docs/plugin-guide.md, "Plugins in Python", and plugins/python/pendulum/app.py.
"""

from .rng import Rng
from .task import Task, StateEntry, Variable, Limit, Linear, state, angle, var, task, limit, linear, suggest_policy, suggest_cost
from .plant import Plant, Info
from .cost import Cost, Context, Moments
from .checks import diag_gaussian_cov
from . import settings

__version__ = "0.1.0"


def export_plant(cls):
    """The class to bind to the name `Plant` in the component's `app.py`."""
    from .plant import export

    return export(cls)


def export_cost(cls):
    """The class to bind to the name `Cost` in the component's `app.py`."""
    from .cost import export

    return export(cls)
