#!/usr/bin/env python3
"""Limits in a sweep of constrained runs: per run, the settle step per learning episode against
the discrete-time minimum under the limits (summary.json optimum.limited_min_steps_region),
and how far the noise-free state went past each limit in force (episode files).

    python3 tools/bench/limits.py SWEEP_DIR [--from-episode 3] [--slack 0.01]

Reads only the sweep folder (runs/*/summary.json, runs/*/episodes/ep-*.json, runs/*/config.toml).
"""
import argparse, glob, json, os, re

ap = argparse.ArgumentParser()
ap.add_argument("sweep")
ap.add_argument("--from-episode", type=int, default=3, help="learning episode the bar applies from")
ap.add_argument("--slack", type=float, default=0.01, help="how far past a limit still counts as kept")
a = ap.parse_args()

rows = []
for run in sorted(glob.glob(os.path.join(a.sweep, "runs", "*"))):
    try:
        s = json.load(open(os.path.join(run, "summary.json")))
    except OSError:
        continue
    opt = s.get("optimum") or {}
    mn = opt.get("limited_min_steps_region") or opt.get("discrete_min_steps_region")
    eps = []
    for f in sorted(glob.glob(os.path.join(run, "episodes", "ep-*.json"))):
        eps.append(json.load(open(f)))
    # the limits in force: from the plant's setting v-max (this script knows speed limits only)
    cfg = open(os.path.join(run, "config.toml")).read()
    m = re.search(r"^v-max = ([0-9.eE+-]+)", cfg, re.M)
    vmax = float(m.group(1)) if m else None
    learning = [e for e in eps if e["controller"] == "policy"]
    arrived = next((k for k, e in enumerate(learning) if e["steps_to_target"] is not None), None)
    over = []
    for k, e in enumerate(learning):
        xs = e["truth"] or e["states"]
        peak = max(abs(x[1]) for x in xs)
        over.append(peak - vmax if vmax else 0.0)
    after = [o for k, o in enumerate(over) if arrived is not None and k >= arrived]
    kept = sum(1 for o in after if o <= a.slack)
    settle = [e["settle_step"] for e in learning]
    ok_from = all(st is not None and mn is not None and st <= mn + 1 for st in settle[a.from_episode - 1:])
    rows.append((os.path.basename(run), vmax, mn, settle, ok_from, kept, len(after), max(over) if over else None))

for r in rows:
    worst = f"{r[7]:+.4f}" if r[7] is not None else "-"
    print(f"{r[0]:<32} v-max {r[1]}  min {r[2]}  settle {r[3]}  ok from ep {a.from_episode}: {r[4]}  kept {r[5]}/{r[6]}  worst over {worst}")


def totals(label, rs):
    n_ok = sum(1 for r in rs if r[4])
    k = a.from_episode - 1
    by = sum(1 for r in rs if len(r[3]) > k and r[3][k] is not None and r[2] is not None and r[3][k] <= r[2] + 1)
    kept = sum(r[5] for r in rs)
    total = sum(r[6] for r in rs)
    print(f"{label}: settled within min + 1 at learning episode {a.from_episode}: {by} of {len(rs)}; "
          f"in every episode from it on: {n_ok} of {len(rs)}; learning episodes after the first arrival "
          f"within {a.slack} of the limit: {kept} of {total} ({100.0 * kept / max(total, 1):.1f} %)")


for v in sorted({r[1] for r in rows}, key=lambda v: -(v or 0)):
    totals(f"v-max {v}", [r for r in rows if r[1] == v])
totals("all", rows)
