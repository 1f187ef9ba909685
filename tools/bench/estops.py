#!/usr/bin/env python3
"""Emergency stops in `cargo xtask alphabot` flows: per flow folder (runs/alphabot-*), per run
(sim-1.., car) the episodes that ended in the daemon's emergency stop (`halted_from` set), of all
episodes, and whether the car's first episode (the transferred policy) reached the region.

    python3 tools/bench/estops.py FLOW_DIR [FLOW_DIR ...]
"""
import glob, json, os, sys

tot = {}
for flow in sys.argv[1:]:
    line = [os.path.basename(flow)]
    for run in sorted(glob.glob(os.path.join(flow, "sim-*"))) + [os.path.join(flow, "car")]:
        eps = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(run, "episodes", "ep-*.json")))]
        stops = sum(1 for e in eps if e.get("halted_from") is not None)
        name = os.path.basename(run)
        extra = ""
        if name == "car" and eps:
            extra = " first-reached" if eps[0]["steps_to_target"] is not None else " first-missed"
        line.append(f"{name} {stops}/{len(eps)}{extra}")
        kind = "car" if name == "car" else "sim"
        s, n = tot.get(kind, (0, 0))
        tot[kind] = (s + stops, n + len(eps))
    print("  ".join(line))
for k, (s, n) in tot.items():
    print(f"{k}: {s} emergency stops in {n} episodes")
