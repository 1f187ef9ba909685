#!/usr/bin/env python3
"""How often one learned policy of a run solves its task from fresh initial draws.

    python3 tools/bench/robustness.py KIND RUN_DIR EPISODE [--draws 100] [--host BIN] [--plant P]
                                      [--config RUN.toml]

Copies RUN_DIR to a temporary folder, marks EPISODE as its best episode (summary.json
best_episode, which `run --init-policy` takes), then runs that policy alone from DRAWS initial
states (`pilco-host run --init-policy COPY --episodes 0 --seed S`, S = 1001..1000+DRAWS) and
judges each episode as tools/bench/solved.py KIND does. Prints the count solved and the range
of the episodes' costs. The plant is RUN_DIR's (run.json) unless --plant is given; --config
passes a run configuration to each run (e.g. `[plant] obs-std = [0, 0]` to see whether
observation noise is what a policy fails from).
"""
import argparse, glob, importlib.util, json, os, shutil, subprocess, sys, tempfile

here = os.path.dirname(os.path.abspath(__file__))
spec = importlib.util.spec_from_file_location("solved", os.path.join(here, "solved.py"))
solved = importlib.util.module_from_spec(spec)
spec.loader.exec_module(solved)

ap = argparse.ArgumentParser()
ap.add_argument("kind")
ap.add_argument("run")
ap.add_argument("episode", type=int)
ap.add_argument("--draws", type=int, default=100)
ap.add_argument("--host", default=os.path.join(here, "..", "..", "target", "release", "pilco-host"))
ap.add_argument("--plant")
ap.add_argument("--config")
a = ap.parse_args()

plant = a.plant
if plant is None:
    manifest = json.load(open(os.path.join(a.run, "run.json")))
    plant = manifest["plant"]["path"]
with tempfile.TemporaryDirectory() as tmp:
    src = os.path.join(tmp, "source")
    shutil.copytree(a.run, src, ignore=shutil.ignore_patterns("figures", "report.html"))
    summary = json.load(open(os.path.join(src, "summary.json")))
    summary["best_episode"] = a.episode
    json.dump(summary, open(os.path.join(src, "summary.json"), "w"))
    ok, costs = 0, []
    for seed in range(1001, 1001 + a.draws):
        out = os.path.join(tmp, f"r{seed}")
        r = subprocess.run(
            [a.host, "run", "--plant", plant, "--init-policy", src, "--episodes", "0",
             "--seed", str(seed), "--out", out, "--quiet"]
            + (["--config", a.config] if a.config else []),
            capture_output=True, text=True, timeout=600)  # one episode takes seconds
        if r.returncode != 0:
            sys.exit(f"seed {seed}: {r.stderr.strip()}")
        e = json.load(open(os.path.join(out, "episodes", "ep-000.json")))
        ok += solved.solved(a.kind, e)
        costs.append(e["cost"])
    print(f"{a.run} episode {a.episode}: solved from {ok} of {a.draws} initial draws; "
          f"cost {min(costs):.2f}..{max(costs):.2f}")
