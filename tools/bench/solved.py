#!/usr/bin/env python3
"""Per learning episode of pilco-host run folders: whether the benchmark's task is solved.

    python3 tools/bench/solved.py pendulum RUN_DIR [RUN_DIR ...]
    python3 tools/bench/solved.py cart-pole RUN_DIR [RUN_DIR ...]
    python3 tools/bench/solved.py double-pendulum RUN_DIR [RUN_DIR ...]
    python3 tools/bench/solved.py cart-double-pendulum RUN_DIR [RUN_DIR ...]
    python3 tools/bench/solved.py region RUN_DIR [RUN_DIR ...]

pendulum: the angle stays within 0.1 pi rad of upright (pi, around the circle) for the last
second (the last 10 of 40 steps, noise-free state). cart-pole: the pole's tip stays within
0.1 m of the upright tip position (the cart at 0) for the last second. double-pendulum,
cart-double-pendulum: the outer tip stays within 0.1 m of the upright tip (over the cart's
rest point) for the last second (10 of 30 steps, 20 of 100 at dt = 0.05; links 0.5 m and 0.6 m,
pilco's defaults). region: the first step
in the target region (summary.json). Prints one line per run: the first learning episode from
which every later episode is solved, the first solved one, the per-episode verdicts, and the
run's wall time (summary.json total_wall_s).
"""
import json, math, os, sys


def episodes(run):
    out = []
    i = 0
    while os.path.exists(os.path.join(run, "episodes", f"ep-{i:03d}.json")):
        out.append(json.load(open(os.path.join(run, "episodes", f"ep-{i:03d}.json"))))
        i += 1
    return out


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def solved(kind, e):
    x = e.get("truth") or e["states"]
    last = x[-round(1.0 / e["dt"]) - 1:]  # the states of the last second
    if kind == "pendulum":
        return all(abs(wrap(s[1] - math.pi)) <= 0.1 * math.pi for s in last)
    if kind == "cart-pole":
        l = 0.5
        return all(
            math.hypot(s[0] + l * math.sin(s[3]), l * math.cos(s[3]) + l) <= 0.1 for s in last
        )
    if kind == "double-pendulum":
        l1 = l2 = 0.5
        return all(
            math.hypot(l1 * math.sin(s[2]) + l2 * math.sin(s[3]),
                       l1 * math.cos(s[2]) + l2 * math.cos(s[3]) - l1 - l2) <= 0.1 for s in last
        )
    if kind == "cart-double-pendulum":
        l2 = l3 = 0.6
        return all(
            math.hypot(s[0] - l2 * math.sin(s[4]) - l3 * math.sin(s[5]),
                       l2 * math.cos(s[4]) + l3 * math.cos(s[5]) - l2 - l3) <= 0.1 for s in last
        )
    raise ValueError(kind)


def main():
    kind, runs = sys.argv[1], sys.argv[2:]
    for run in runs:
        eps = episodes(run)
        summary = json.load(open(os.path.join(run, "summary.json")))
        learn = [e for e in eps if e.get("learned")]
        if kind == "region":
            steps = [e["steps_to_target"] for e in learn]
            print(f"{run}: steps to the region per learning episode {steps}; "
                  f"minimum {summary.get('optimum', {}) and summary['optimum'].get('discrete_min_steps_region')}; "
                  f"wall {summary['total_wall_s']:.1f} s")
            continue
        v = [solved(kind, e) for e in learn]
        first = next((i + 1 for i, s in enumerate(v) if s), None)
        stays = next((i + 1 for i in range(len(v)) if all(v[i:])), None)
        marks = "".join("S" if s else "." for s in v)
        print(f"{run}: first solved at learning episode {first}, solved from {stays} on; "
              f"per episode {marks}; wall {summary['total_wall_s']:.1f} s")


if __name__ == "__main__":
    main()
