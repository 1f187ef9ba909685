#!/usr/bin/env python3
"""Run only the car stage of a finished `cargo xtask alphabot` flow again, on a fresh simulated
car (the flow's car parameters and seed), with the binaries as built now: what the flow's step 3
does (`--init-policy` the best simulation run, `--prior-data` its simulation runs), so changes to
learning on the car can be compared on the same simulation runs. The car stage of an unchanged
build reproduces the flow's car run bit for bit.

    python3 tools/bench/car_stage.py FLOW CAR.toml SEED OUT [--no-prior | --prior-best | --prior-noise]
    (from the repository root; then tools/bench/carlearn.py CAR.toml=OUT)

--prior-noise adds `[gp] prior-noise = true` to the flow's configuration (every simulation
transition, as a second source with its own noise level).
"""
import glob, json, os, re, socket, subprocess, sys, time

flow, car, seed, out = sys.argv[1:5]
mode = sys.argv[5] if len(sys.argv) > 5 else ""
sims = sorted(glob.glob(os.path.join(flow, "sim-*")))

def lowest(run):
    return min(json.load(open(f))["cost"] for f in glob.glob(os.path.join(run, "episodes", "ep-*.json")))

best = min(sims, key=lowest)  # the first of equals, as the flow picks it
s = socket.socket(); s.bind(("127.0.0.1", 0)); port = s.getsockname()[1]; s.close()
cfg = open(os.path.join(flow, "alphabot.toml")).read()
old = re.search(r"127\.0\.0\.1:\d+", cfg).group(0)
os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
cfg = cfg.replace(old, f"127.0.0.1:{port}")
if mode == "--prior-noise":
    cfg += "\n[gp]\nprior-noise = true\n"
open(out + ".toml", "w").write(cfg)
daemon = subprocess.Popen(["target/release/alphabot-daemon", "--listen", f"127.0.0.1:{port}", "--seed", seed,
                           "--params", car, "--fast"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
try:
    for _ in range(100):
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.1)
    prior = [] if mode == "--no-prior" else [best] if mode == "--prior-best" else sims
    args = ["target/release/pilco-host", "run", "--plant", "target/plugins/alphabot_bridge.wasm", "--config",
            out + ".toml", "--seed", seed, "--out", out, "--init-policy", best, "--quiet"]
    for p in prior:
        args += ["--prior-data", p]
    try:
        sys.exit(subprocess.run(args, timeout=3600).returncode)  # a car stage takes 1-3 min
    except subprocess.TimeoutExpired:
        sys.exit(f"car_stage.py: the car run {out} did not finish within an hour")
finally:
    daemon.kill()
    daemon.wait()
