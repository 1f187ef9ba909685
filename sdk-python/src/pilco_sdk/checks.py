"""The input checks every role's wrapper runs before a plugin sees the data, and the
conversion of the plugin's own exceptions into the contract's errors."""

import math
import sys
import traceback


def _err(make):
    from componentize_py_types import Err
    from wit_world.imports import types as t

    return Err(make(t))


def length(what: str, x, expected: int) -> None:
    """`x` must have `expected` entries (else `wrong-length`)."""
    if len(x) != expected:
        raise _err(lambda t: t.PluginError_WrongLength(t.LengthProblem(what, expected, len(x))))


def finite(what: str, x) -> None:
    """Every entry of `x` must be finite (else `non-finite` naming the entry)."""
    for i, v in enumerate(x):
        if not math.isfinite(v):
            raise _err(lambda t: t.PluginError_NonFinite(f"{what}[{i}] = {v}"))


def vector(what: str, x, expected: int) -> None:
    """Length and finiteness together."""
    length(what, x, expected)
    finite(what, x)


def gaussian(what: str, g, d: int):
    """A WIT `gaussian` of dimension d: sizes, finiteness, symmetry (to 1e-9 relative) and a
    non-negative diagonal. Returns (mean, cov as a list of d rows), the covariance symmetrised."""
    vector(f"{what}.mean", g.mean, d)
    vector(f"{what}.cov", g.cov, d * d)
    c = g.cov
    rows = [[0.5 * (c[i + j * d] + c[j + i * d]) for j in range(d)] for i in range(d)]
    for i in range(d):
        if rows[i][i] < 0:
            raise _err(lambda t: t.PluginError_Other(f"{what}.cov has a negative variance at ({i}, {i}): {rows[i][i]}"))
        for j in range(i + 1, d):
            a, b = c[i + j * d], c[j + i * d]
            if abs(a - b) > 1e-9 * max(1.0, abs(a), abs(b)):
                raise _err(lambda t: t.PluginError_Other(f"{what}.cov is not symmetric at ({i}, {j}): {a} vs {b}"))
    return list(g.mean), rows


def bad_state(message: str):
    raise _err(lambda t: t.PluginError_BadState(message))


def returned_state(x, d: int, what: str = "state"):
    """A state the plugin returns: D finite numbers (else the error `other` saying so)."""
    try:
        xs = [float(v) for v in x]
    except (TypeError, ValueError):
        xs = None
    if xs is None or len(xs) != d or not all(math.isfinite(v) for v in xs):
        raise _err(lambda t: t.PluginError_Other(f"plant returned an invalid {what} {x!r} (expected {d} finite entries)"))
    return xs


def consistent(configured):
    """Run the plugin's `configured()` hook: a ValueError becomes `other: inconsistent
    settings: ...`."""
    try:
        configured()
    except ValueError as e:
        raise _err(lambda t: t.PluginError_Other(f"inconsistent settings: {e}")) from None


def guarded(what: str, call):
    """Run the plugin's own code: the contract's errors pass through, any other exception
    becomes the error `other` with the exception and where it was raised (also printed to the
    plugin's stderr, which the host keeps)."""
    from componentize_py_types import Err

    try:
        return call()
    except Err:
        raise
    except Exception as e:
        frames = traceback.extract_tb(e.__traceback__)
        where = f" at {frames[-1].filename}:{frames[-1].lineno}" if frames else ""
        traceback.print_exc(file=sys.stderr)
        raise _err(lambda t: t.PluginError_Other(f"{what}: {type(e).__name__}: {e}{where}")) from None


def wire_gaussian(mean, cov):
    """A WIT `gaussian` from a mean and a covariance (D*D column-major, or D rows)."""
    from wit_world.imports import types as t

    d = len(mean)
    if cov and isinstance(cov[0], (list, tuple)):
        flat = [float(cov[i][j]) for j in range(d) for i in range(d)]
    else:
        flat = [float(x) for x in cov]
    return t.Gaussian([float(x) for x in mean], flat)


def diag_gaussian_cov(var):
    """The D*D column-major covariance diag(var)."""
    d = len(var)
    return [float(var[i]) if i == j else 0.0 for j in range(d) for i in range(d)]


def lazy(make):
    """A getter of one object made by `make()` on first use (each export keeps its one
    wrapper, made when the host first calls, not when componentize-py snapshots the module)."""
    made = []

    def get():
        if not made:
            made.append(make())
        return made[0]

    return get
