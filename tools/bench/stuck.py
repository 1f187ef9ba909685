#!/usr/bin/env python3
"""Where `[learning] stuck-after = K` would fire, from finished run folders: per run, the first
learning episode at which no earlier episode had settled in the target region and the last K
learning episodes before it each cost at least the lowest cost before them less 5 % of its
magnitude (judged from the third learning episode on) — the rule of host/src/study/warmup.rs
`Study::stuck`, applied to the episodes the run had. A run is the same with the rule up to that
episode; a run it names none for is the same throughout.

    python3 tools/bench/stuck.py RUN_GLOB [RUN_GLOB ...] [--after K]
"""
import argparse, glob, json, os

ap = argparse.ArgumentParser()
ap.add_argument("runs", nargs="+", help="run folders or globs (quote them)")
ap.add_argument("--after", type=int, default=2, help="stuck-after (K)")
a = ap.parse_args()


def first_stuck(run, k):
    eps = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(run, "episodes", "ep-*.json")))]
    for i, e in enumerate(eps):
        if e["controller"] == "random":
            continue
        before = eps[:i]
        if any(b.get("settle_step") is not None for b in before):
            return None
        costs = [b["cost"] for b in before if b["controller"] != "random"]
        n = len(costs)
        if n < max(k + 1, 3):
            continue
        best = min(costs[: n - k])
        if all(c >= best - 0.05 * abs(best) for c in costs[n - k :]):
            return e["index"]
    return None


hits = total = 0
for pattern in a.runs:
    for run in sorted(glob.glob(pattern)):
        if not glob.glob(os.path.join(run, "episodes", "ep-*.json")):
            continue
        total += 1
        at = first_stuck(run, a.after)
        if at is not None:
            hits += 1
            print(f"{run}: stuck at episode {at}")
print(f"{hits} of {total} runs would meet the rule")
