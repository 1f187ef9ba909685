"""The plant wrapper's contract chores and the shipped Python pendulum, under CPython."""

import math
import unittest

import helpers

helpers.plugin_path("pendulum")

import app  # noqa: E402  (plugins/python/pendulum)
import pilco_sdk as pilco  # noqa: E402
from componentize_py_types import Err  # noqa: E402
from pilco_sdk.plant import Cell  # noqa: E402
from pilco_sdk.rng import Rng  # noqa: E402
from pilco_sdk.settings import number, positive  # noqa: E402
from wit_world.imports import types as t  # noqa: E402


def setting(key, value):
    from pilco_sdk.settings import to_wire

    return t.Setting(key, to_wire(value))


class Rngs(unittest.TestCase):
    def test_the_integers_are_the_rust_generators(self):
        # printed by the Rust SDK's pilco_gauss::rng::Rng (a copy of its code, compiled with rustc)
        r = Rng(1)
        self.assertEqual([r.next_u64() for _ in range(3)], [12966619160104079557, 9600361134598540522, 10590380919521690900])
        r = Rng.with_stream(21, 2)
        self.assertEqual([r.next_u64() for _ in range(3)], [7154604278350478512, 16182912088237163410, 9778208750717935933])
        self.assertEqual(Rng.with_stream(2**64 - 1, 7).next_u64(), 13925936303915680062)

    def test_normals_have_mean_zero_and_unit_variance(self):
        r = Rng(5)
        xs = [r.normal() for _ in range(20000)]
        mean = sum(xs) / len(xs)
        var = sum((x - mean) ** 2 for x in xs) / len(xs)
        self.assertLess(abs(mean), 0.03)
        self.assertLess(abs(var - 1.0), 0.04)


class Settings(unittest.TestCase):
    def setUp(self):
        self.cell = Cell(app.Pendulum)

    def test_describe_declares_every_setting_with_its_default(self):
        info = self.cell.describe()
        self.assertEqual(info.name, "pendulum-py")
        keys = [s.key for s in info.settings]
        self.assertEqual(keys[:5], ["length", "mass", "friction", "gravity", "u-max"])
        u_max = info.settings[4]
        self.assertIsInstance(u_max.default, t.SettingValue_Number)
        self.assertEqual(u_max.default.value, 2.5)
        self.assertTrue(all(s.observable for s in info.settings))
        self.assertEqual(info.task.target, [0.0, math.pi])
        self.assertEqual([s.setting.key for s in info.task.suggested], ["basis", "parametrization"])

    def test_an_unknown_key_is_refused_before_the_plant_sees_it(self):
        with self.assertRaises(Err) as e:
            self.cell.configure([setting("mass", 2.0), setting("no-such", 1.0)])
        self.assertIsInstance(e.exception.value, t.PluginError_UnknownSetting)
        self.assertEqual(e.exception.value.value, "no-such")
        self.assertEqual(self.cell.plant.mass, 1.0)

    def test_a_bad_value_names_the_key_and_keeps_the_previous_configuration(self):
        self.cell.configure([setting("u-max", 3.0)])
        for value, reason in [
            (-1.0, "u-max = -1: must be > 0, got -1"),
            ("fast", "u-max = 'fast': expected a number, got text ('fast')"),
        ]:
            with self.assertRaises(Err) as e:
                self.cell.configure([setting("u-max", value)])
            err = e.exception.value
            self.assertIsInstance(err, t.PluginError_InvalidSetting)
            self.assertEqual((err.value.key, err.value.reason), ("u-max", reason))
        self.assertEqual(self.cell.describe().control_max, [3.0])

    def test_an_integer_is_a_number_and_a_list_has_its_length(self):
        self.cell.configure([setting("mass", 2), setting("horizon", 30.0)])
        self.assertEqual((self.cell.plant.mass, self.cell.plant.horizon), (2.0, 30))
        with self.assertRaises(Err) as e:
            self.cell.configure([setting("initial", [1.0, 2.0, 3.0])])
        self.assertIn("expected 2 numbers, got 3", e.exception.value.value.reason)
        with self.assertRaises(Err) as e:
            self.cell.configure([setting("horizon", 2.5)])
        self.assertIn("expected a whole number", e.exception.value.value.reason)


class Steps(unittest.TestCase):
    def setUp(self):
        self.cell = Cell(app.Pendulum)
        self.cell.configure([])

    def test_step_before_reset_is_refused(self):
        with self.assertRaises(Err) as e:
            self.cell.step([0.0])
        self.assertIsInstance(e.exception.value, t.PluginError_BadState)

    def test_wrong_length_and_nan_controls_are_refused(self):
        self.cell.reset(1, 0)
        with self.assertRaises(Err) as e:
            self.cell.step([0.0, 1.0])
        self.assertEqual(e.exception.value.value, t.LengthProblem("control", 1, 2))
        with self.assertRaises(Err) as e:
            self.cell.step([float("nan")])
        self.assertEqual(e.exception.value.value, "control[0] = nan")

    def test_controls_are_clipped_and_time_counts_steps(self):
        a = self.cell.reset(3, 1)
        b = self.cell.step([100.0])
        self.cell.reset(3, 1)
        c = self.cell.step([2.5])
        self.assertEqual(b, c)
        self.assertEqual((a.time, b.time), (0.0, 0.1))
        self.assertEqual(len(b.truth), 2)
        self.assertFalse(b.halted)

    def test_a_seed_repeats_its_episode(self):
        def episode():
            xs = [self.cell.reset(7, 2).state]
            xs += [self.cell.step([1.0]).state for _ in range(5)]
            return xs

        self.assertEqual(episode(), episode())
        first = episode()
        self.cell.reset(8, 2)
        self.assertNotEqual(self.cell.step([1.0]).state, first[1])

    def test_an_exception_in_the_plant_becomes_an_error_naming_the_line(self):
        class Broken(pilco.Plant):
            name = "broken"
            settings = [number("gain", 1.0, "", "gain, > 0", check=positive)]

            def info(self):
                return pilco.Info(
                    state=[pilco.state("x", "m", 1.0)], control=[pilco.var("u", "N")], dt=0.1,
                    control_min=[-1.0], control_max=[1.0], initial_mean=[0.0],
                    initial_cov=[0.0], task=pilco.task([1.0], [0.1]), horizon=10,
                )

            def reset(self, seed, episode):
                return [0.0]

            def step(self, u):
                return [1.0 / 0.0]

        cell = Cell(Broken)
        cell.reset(1, 0)
        with self.assertRaises(Err) as e:
            cell.step([0.5])
        err = e.exception.value
        self.assertIsInstance(err, t.PluginError_Other)
        self.assertRegex(err.value, r"^step: ZeroDivisionError: float division by zero at .*test_plant\.py:\d+$")

    def test_a_state_of_the_wrong_length_or_nan_is_the_plants_error(self):
        class Bad(app.Pendulum):
            def step(self, u):
                return [float("nan"), 0.0]

        cell = Cell(Bad)
        cell.reset(1, 0)
        with self.assertRaises(Err) as e:
            cell.step([0.0])
        self.assertIn("plant returned an invalid state", e.exception.value.value)


class Pendulum(unittest.TestCase):
    def test_energy_is_kept_without_friction_and_control(self):
        p = Cell(app.Pendulum).plant
        p.friction = 0.0
        # E = m l² θ'² / 6 − m g l cos θ / 2
        e = lambda x: x[0] * x[0] / 6.0 - 9.82 * math.cos(x[1]) / 2.0  # noqa: E731
        x = [0.0, 2.0]
        e0 = e(x)
        for _ in range(100):
            x = p.advance(x, 0.0)
        self.assertLess(abs(e(x) - e0), 1e-8 * abs(e0))


if __name__ == "__main__":
    unittest.main()
