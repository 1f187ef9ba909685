"""Test set-up: the bindings componentize-py generated for one world (`PILCO_PY_BINDINGS`,
set by `cargo xtask test`), the SDK, and the shipped Python plugins on the path."""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))

bindings = os.environ.get("PILCO_PY_BINDINGS")
if not bindings or not os.path.isdir(bindings):
    raise SystemExit(
        "PILCO_PY_BINDINGS must name a folder of bindings from `componentize-py -d wit -w WORLD bindings DIR` "
        "(cargo xtask test sets it)"
    )
for p in (bindings, os.path.join(ROOT, "sdk-python", "src")):
    if p not in sys.path:
        sys.path.insert(0, p)


def plugin_path(name):
    """Put plugins/python/NAME on the path (its module is `app`)."""
    p = os.path.join(ROOT, "plugins", "python", name)
    if p not in sys.path:
        sys.path.insert(0, p)
    sys.modules.pop("app", None)
