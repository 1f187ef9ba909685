#!/usr/bin/env python3
"""The model check's ratio (`learning.model-check`) as it would be computed, from run folders.

    python3 tools/bench/model_ratio.py RUN_DIR [RUN_DIR ...]

For every learning episode after the target was first reached (no warm-up) whose previous
episode was a learned one: `j_start` (the new model's J of the previous policy, from
episodes/ep-NNN.json) over the previous episode's actual cost. Prints the number of such
episodes and the six largest ratios (ratio, run, episode); with runs made with the check on,
`j_start` is the J of the policy the check compared.
"""
import glob, json, os, sys

ratios = []
for run in sys.argv[1:]:
    eps = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(run, "episodes", "ep-*.json")))]
    for i in range(1, len(eps)):
        l, prev = eps[i].get("learned"), eps[i - 1]
        if not l or not prev.get("learned") or l.get("warmup_factor"):
            continue
        if not any(e["steps_to_target"] is not None for e in eps[1:i] if e.get("learned")):
            continue
        ratios.append((l["j_start"] / prev["cost"], os.path.basename(run.rstrip("/")), i))
ratios.sort(reverse=True)
print(len(ratios), "episodes; largest:", [(round(r, 3), run, i) for r, run, i in ratios[:6]])
