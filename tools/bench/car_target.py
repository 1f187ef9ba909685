#!/usr/bin/env python3
"""Issue 12's car target per run folder: after the target region is first reached, no episode
costs more than 1.3x the lowest cost so far.

    python3 tools/bench/car_target.py RUN_DIR [RUN_DIR ...]

Prints per run the largest ratio of an episode's cost to the lowest before it (from the
first arrival on), the verdict (a run that never reaches the region is a miss), the count.
"""
import json, os, sys

ok = 0
for run in sys.argv[1:]:
    eps = json.load(open(os.path.join(run, "summary.json")))["episodes"]
    best, worst, reached = None, 0.0, False
    for e in eps:
        if not reached:
            if e["steps_to_target"] is not None:
                reached, best = True, e["cost"]
            continue
        worst = max(worst, e["cost"] / best)
        best = min(best, e["cost"])
    good = reached and worst <= 1.3
    ok += good
    print(os.path.basename(run.rstrip("/")), "reached" if reached else "never reached",
          "worst ratio %.2f" % worst, "ok" if good else "MISS")
print(ok, "of", len(sys.argv) - 1)
