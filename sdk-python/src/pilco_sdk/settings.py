"""Settings, declared once: a plugin lists its settings as specs (key, default, unit, one line
of documentation, and a check), and the SDK does the rest — it describes them to the host,
refuses unknown keys and values of the wrong kind before the plugin's code runs, runs each
check, and sets the value on the plugin as an attribute named by the key (`u-max` becomes
`self.u_max`). A check takes the value and returns it (or a derived value) or raises
`ValueError` with the reason, which the host shows as ``u-max = -1: must be > 0, got -1``.
"""

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Optional

NUMBER, INTEGER, FLAG, TEXT, NUMBERS = "number", "integer", "flag", "text", "numbers"


@dataclass
class Spec:
    """One declared setting."""

    key: str
    kind: str
    default: Any
    unit: str = ""
    doc: str = ""
    check: Optional[Callable[[Any], Any]] = None
    length: Optional[int] = None
    observable: bool = True

    @property
    def attribute(self) -> str:
        """The attribute the value lands on: the key with `-` as `_`."""
        return self.key.replace("-", "_")


def number(key: str, default: float, unit: str, doc: str, check=None) -> Spec:
    """A real number (an integer is accepted too)."""
    return Spec(key, NUMBER, float(default), unit, doc, check)


def integer(key: str, default: int, doc: str, check=None) -> Spec:
    """A whole number."""
    return Spec(key, INTEGER, int(default), "", doc, check)


def flag(key: str, default: bool, doc: str, check=None) -> Spec:
    """True or false."""
    return Spec(key, FLAG, bool(default), "", doc, check)


def text(key: str, default: str, doc: str, check=None) -> Spec:
    """Text."""
    return Spec(key, TEXT, str(default), "", doc, check)


def numbers(key: str, default, unit: str, doc: str, length: Optional[int] = None, check=None) -> Spec:
    """A list of finite numbers (a single number is a list of one); `length` fixes its length."""
    return Spec(key, NUMBERS, [float(x) for x in default], unit, doc, check, length)


def unobserved(spec: Spec) -> Spec:
    """The same setting declared as one no description or trajectory shows (an address, a
    timeout, a token): `pilco-host conform` does not expect a change of it to change anything."""
    spec.observable = False
    return spec


# --- checks ---------------------------------------------------------------------------------


def positive(x):
    """> 0 (each entry of a list)."""
    for v in x if isinstance(x, list) else [x]:
        if not v > 0:
            raise ValueError(f"must be > 0, got {_show(v)}")
    return x


def non_negative(x):
    """>= 0 (each entry of a list)."""
    for v in x if isinstance(x, list) else [x]:
        if not v >= 0:
            raise ValueError(f"must be >= 0, got {_show(v)}")
    return x


def between(lo, hi):
    """A check for lo <= x <= hi (each entry of a list)."""

    def check(x):
        for v in x if isinstance(x, list) else [x]:
            if not lo <= v <= hi:
                raise ValueError(f"must be in [{_show(lo)}, {_show(hi)}], got {_show(v)}")
        return x

    return check


def one_of(*choices):
    """A check that the value is one of `choices`."""

    def check(x):
        if x not in choices:
            raise ValueError(f"must be one of {', '.join(map(repr, choices))}, got {x!r}")
        return x

    return check


def all_of(*checks):
    """Several checks in turn."""

    def check(x):
        for c in checks:
            x = c(x)
        return x

    return check


# --- values on the wire ---------------------------------------------------------------------


def _show(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and v == int(v) and abs(v) < 1e15:
        return str(int(v))
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(_show(x) for x in v) + "]"
    return str(v)


_KIND_NAMES = {NUMBER: "a number", INTEGER: "an integer", FLAG: "a boolean", TEXT: "text", NUMBERS: "a list of numbers"}


def from_wire(value) -> tuple:
    """(kind, Python value) of a WIT `setting-value`."""
    from wit_world.imports import types as t

    for cls, kind in (
        (t.SettingValue_Number, NUMBER),
        (t.SettingValue_Integer, INTEGER),
        (t.SettingValue_Flag, FLAG),
        (t.SettingValue_Text, TEXT),
        (t.SettingValue_Numbers, NUMBERS),
    ):
        if isinstance(value, cls):
            return kind, value.value
    raise ValueError(f"not a setting value: {value!r}")


def to_wire(value):
    """The WIT `setting-value` of a Python value (bool, int, float, str or list of numbers)."""
    from wit_world.imports import types as t

    if isinstance(value, bool):
        return t.SettingValue_Flag(value)
    if isinstance(value, int):
        return t.SettingValue_Integer(value)
    if isinstance(value, float):
        return t.SettingValue_Number(value)
    if isinstance(value, str):
        return t.SettingValue_Text(value)
    if isinstance(value, (list, tuple)):
        return t.SettingValue_Numbers([float(x) for x in value])
    raise TypeError(f"a setting value must be a bool, int, float, str or list of numbers, got {value!r}")


def describe(spec: Spec):
    """The WIT `setting-spec` of a declared setting."""
    from wit_world.imports import types as t

    default = spec.default if spec.kind != NUMBER else float(spec.default)
    return t.SettingSpec(spec.key, to_wire(default), spec.unit, spec.doc, spec.observable)


def coerce(spec: Spec, kind: str, value):
    """The value of a setting as its spec's kind, or ValueError saying what was expected."""
    given = f"{_KIND_NAMES[kind]} ({_show(value)})"
    if spec.kind == NUMBER:
        if kind not in (NUMBER, INTEGER):
            raise ValueError(f"expected a number, got {given}")
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(f"expected a finite number, got {_show(x)}")
        return x
    if spec.kind == INTEGER:
        if kind == INTEGER:
            return int(value)
        if kind == NUMBER and math.isfinite(value) and value == int(value) and abs(value) < 9.0e15:
            return int(value)
        raise ValueError(f"expected a whole number, got {given}")
    if spec.kind == FLAG:
        if kind != FLAG:
            raise ValueError(f"expected true or false, got {given}")
        return bool(value)
    if spec.kind == TEXT:
        if kind != TEXT:
            raise ValueError(f"expected text, got {given}")
        return str(value)
    # numbers
    if kind in (NUMBER, INTEGER):
        xs = [float(value)]
    elif kind == NUMBERS:
        xs = [float(x) for x in value]
    else:
        raise ValueError(f"expected a list of numbers, got {given}")
    for i, x in enumerate(xs):
        if not math.isfinite(x):
            raise ValueError(f"entry {i} is not finite ({_show(x)})")
    if spec.length is not None and len(xs) != spec.length:
        raise ValueError(f"expected {spec.length} numbers, got {len(xs)} ({_show(xs)})")
    return xs


def apply(target, specs, settings) -> None:
    """Set every WIT `setting` on `target` after checking it against `specs`; raises the
    WIT `plugin-error` (as `Err`) for an unknown key or a rejected value."""
    from componentize_py_types import Err
    from wit_world.imports import types as t

    by_key = {s.key: s for s in specs}
    for s in settings:
        if s.key not in by_key:
            raise Err(t.PluginError_UnknownSetting(s.key))
    for s in settings:
        spec = by_key[s.key]
        kind, raw = from_wire(s.value)
        try:
            value = coerce(spec, kind, raw)
            if spec.check is not None:
                value = spec.check(value)
        except ValueError as e:
            reason = f"{s.key} = {_show(raw)}: {e}"
            raise Err(t.PluginError_InvalidSetting(t.SettingProblem(s.key, reason))) from None
        setattr(target, spec.attribute, value)


def defaults(target, specs) -> None:
    """Set every declared setting's default on `target`."""
    for spec in specs:
        value = list(spec.default) if isinstance(spec.default, list) else spec.default
        setattr(target, spec.attribute, value)
