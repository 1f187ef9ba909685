"""{{name}}: a plant in Python. Here a first-order system ``tau dx/dt = -x + gain u`` driven from
rest at 0 to rest at `target`, integrated exactly over each step of dt (zero-order hold), with
a noisy initial state. Replace the model, keep the contract: every random draw comes from the
seed and the episode that `reset` gets, so an episode can be repeated.

Build, check and learn (README.md): ``./build.sh``, ``pilco-host conform {{crate}}.wasm``,
``pilco-host run --plant {{crate}}.wasm``.
"""

import math

import pilco_sdk as pilco
from pilco_sdk.settings import number, positive


class Model(pilco.Plant):
    name = "{{name}}"
    version = "0.1.0"
    description = "tau dx/dt = -x + gain u, exact zero-order-hold steps"
    # declared once: the SDK describes them, refuses unknown keys and bad values, runs each
    # check, and sets the value as an attribute (`self.tau`, ...) before any method runs
    settings = [
        number("tau", 1.0, "s", "time constant, > 0", check=positive),
        number("gain", 2.0, "", "static gain"),
        number("target", 1.0, "", "the state to reach"),
    ]

    def info(self):
        return pilco.Info(
            # the task's characteristic scale of x: how far from the target still matters
            state=[pilco.state("x", "", 0.2)],
            control=[pilco.var("u", "")],
            dt=0.1,
            control_min=[-1.0],
            control_max=[1.0],
            initial_mean=[0.0],
            initial_cov=[0.01 * 0.01],
            task=pilco.task([self.target], [0.05]),
            horizon=30,
        )

    def reset(self, seed, episode):
        # one random stream per (seed, episode): the same episode again gives the same draws
        rng = pilco.Rng.with_stream(seed, episode)
        self.x = 0.01 * rng.normal()
        return [self.x]

    def step(self, u):
        a = math.exp(-0.1 / self.tau)
        self.x = a * self.x + (1.0 - a) * self.gain * u[0]
        return [self.x]

    def truth(self):
        return [self.x]


Plant = pilco.export_plant(Model)
