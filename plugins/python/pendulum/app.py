"""pilco-matlab's pendulum swing-up (`scenarios/pendulum`) in pure Python — a port of the
shipped Rust plugin `plugins/pendulum`, with the same task, settings and random draws.

A pendulum of length l and mass m (a rod, inertia m l²/3) with friction b, hanging at θ = 0,
to be swung up to θ = π with a torque |u| <= u-max; state (θ', θ), θ an angle,
``θ'' = (u − b θ' − m g l sin θ / 2) / (m l² / 3)``, integrated with RK4 (40 substeps per dt)
under a zero-order hold. The initial state is drawn from N(initial, diag(initial-std²)), and
observations carry Gaussian noise; every draw comes from (seed, episode).

Build: ``componentize-py -d wit -w plant-plugin componentize -p sdk-python/src -p
plugins/python/pendulum app -o pendulum_py.wasm`` (or ``cargo xtask plugins``).
"""

import math

import pilco_sdk as pilco
from pilco_sdk.settings import between, integer, non_negative, number, numbers, positive


class Pendulum(pilco.Plant):
    name = "pendulum-py"
    version = "0.1.0"
    description = (
        "pilco's pendulum swing-up in pure Python: a rod pendulum hanging at theta = 0, to be swung "
        "up to theta = pi with a bounded torque; RK4 under a zero-order hold, noisy observations."
    )
    settings = [
        number("length", 1.0, "m", "pendulum length l, > 0", check=positive),
        number("mass", 1.0, "kg", "pendulum mass m, > 0", check=positive),
        number("friction", 0.01, "N m s/rad", "friction b, >= 0", check=non_negative),
        number("gravity", 9.82, "m/s^2", "g, > 0", check=positive),
        number("u-max", 2.5, "N m", "torque bound |u| <= u-max, > 0", check=positive),
        number("dt", 0.1, "s", "sampling interval (zero-order hold), in (0, 1]", check=between(1e-300, 1.0)),
        integer("horizon", 40, "episode length in steps, 1 to 10000", check=between(1, 10_000)),
        numbers("initial", [0.0, 0.0], "rad/s, rad", "mean initial state [angular velocity, angle]", length=2),
        numbers("initial-std", [0.1, 0.1], "rad/s, rad", "std of the initial state, >= 0 (pilco: covariance 0.01 I)", length=2, check=non_negative),
        numbers("obs-std", [0.1, 0.01], "rad/s, rad", "std of the observation noise, >= 0 (pilco's plant.noise)", length=2, check=non_negative),
    ]

    def info(self):
        return pilco.Info(
            # pilco's loss_pendulum: the tip's distance to the upright tip, width 0.5 on
            # (sin, cos) (with l = 1), the angular velocity hardly costed (a large scale)
            state=[pilco.state("angular-velocity", "rad/s", 20.0), pilco.angle("angle", 0.5)],
            control=[pilco.var("torque", "N m")],
            dt=self.dt,
            control_min=[-self.u_max],
            control_max=[self.u_max],
            initial_mean=self.initial,
            initial_cov=pilco.diag_gaussian_cov([s * s for s in self.initial_std]),
            # pilco's pendulum policy (settings_pendulum.m): 20 basis functions, pseudo-targets
            task=pilco.task(
                [0.0, math.pi],
                [1.5, 0.1 * math.pi],
                suggested=[
                    pilco.suggest_policy("basis", 20),
                    pilco.suggest_policy("parametrization", "pseudo-targets"),
                ],
            ),
            horizon=self.horizon,
        )

    def deriv(self, x, u):
        l, m = self.length, self.mass
        acc = (u - self.friction * x[0] - m * self.gravity * l * math.sin(x[1]) / 2.0) / (m * l * l / 3.0)
        return (acc, x[0])

    def advance(self, x, u):
        """RK4 over one step of dt with the control held."""
        n = 40
        h = self.dt / n
        x0, x1 = x
        for _ in range(n):
            k1 = self.deriv((x0, x1), u)
            k2 = self.deriv((x0 + h / 2.0 * k1[0], x1 + h / 2.0 * k1[1]), u)
            k3 = self.deriv((x0 + h / 2.0 * k2[0], x1 + h / 2.0 * k2[1]), u)
            k4 = self.deriv((x0 + h * k3[0], x1 + h * k3[1]), u)
            x0 += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
            x1 += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        return [x0, x1]

    def observe(self):
        return [self.x[i] + self.obs_std[i] * self.rng.normal() for i in range(2)]

    def reset(self, seed, episode):
        self.rng = pilco.Rng.with_stream(seed, episode)
        self.x = [self.initial[i] + self.initial_std[i] * self.rng.normal() for i in range(2)]
        return self.observe()

    def step(self, u):
        self.x = self.advance(self.x, u[0])
        return self.observe()

    def truth(self):
        return list(self.x)


Plant = pilco.export_plant(Pendulum)
