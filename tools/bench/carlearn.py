#!/usr/bin/env python3
"""Learning on the car after the transfer (issue 39's car targets), from finished `cargo xtask
alphabot` flows: per flow, the car run's travel time per car episode (first step in the target
region × dt), the first car episode within 10 % of the car's best travel time
(`alphabot-daemon --params CAR optimum`), and the car episodes after the first arrival whose cost
is above 1.3 × the best cost so far; the learned car episodes whose model failed the model check
(the best policy ran again); plus the emergency stops of the whole flow.

    python3 tools/bench/carlearn.py CAR.toml=DIR [CAR.toml=DIR ...]   (from the repository root)

DIR is a flow folder (runs/alphabot-*) or a car run folder (e.g. one of tools/bench/car_stage.py).
"""
import glob, json, os, re, subprocess, sys

def episodes(run):
    return [json.load(open(f)) for f in sorted(glob.glob(os.path.join(run, "episodes", "ep-*.json")))]

tot = {"within2": 0, "kept": 0, "runs": 0, "stops": 0, "sim_eps": 0, "runs_le1": 0, "sim_runs": 0}
for arg in sys.argv[1:]:
    car, flow = arg.split("=", 1)
    opt = subprocess.run(["target/release/alphabot-daemon", "--params", car, "optimum"],
                         capture_output=True, text=True, check=True).stdout
    best_t = float(re.search(r": ([0-9.]+) s", opt).group(1))
    # a flow folder (its car run and simulation runs) or a car run folder alone
    car_run = os.path.join(flow, "car") if os.path.isdir(os.path.join(flow, "car")) else flow
    eps = episodes(car_run)
    times = [None if e["steps_to_target"] is None else e["steps_to_target"] * e["dt"] for e in eps]
    within = next((i for i, t in enumerate(times) if t is not None and t <= 1.1 * best_t + 1e-9), None)
    first = next((i for i, t in enumerate(times) if t is not None), None)
    worse = []
    if first is not None:
        best_c = eps[first]["cost"]
        for i in range(first + 1, len(eps)):
            if eps[i]["cost"] > 1.3 * best_c:
                worse.append(i)
            best_c = min(best_c, eps[i]["cost"])
    stops = []
    for run in sorted(glob.glob(os.path.join(flow, "sim-*"))):
        n = sum(1 for e in episodes(run) if e.get("halted_from") is not None)
        stops.append(n)
        tot["sim_runs"] += 1
        tot["runs_le1"] += n <= 1
        tot["sim_eps"] += len(episodes(run))
    car_stops = sum(1 for e in eps if e.get("halted_from") is not None)
    # learned car episodes whose model failed the model check (the best policy ran again)
    learned = [e for e in eps if e.get("learned")]
    checks = sum(1 for e in learned if e["learned"].get("opt_stop") == "ModelCheck")
    tot["checks"] = tot.get("checks", 0) + checks
    tot["learned"] = tot.get("learned", 0) + len(learned)
    fmt = " ".join("-" if t is None else f"{t:.1f}" for t in times)
    print(f"{os.path.basename(car):12} {os.path.basename(flow):24} best {best_t:.1f} s  car times [{fmt}]  "
          f"within 10 % at {within}  worse than 1.3x after arrival {worse}  e-stops sim {stops} car {car_stops}  "
          f"model check failed {checks} of {len(learned)}")
    tot["runs"] += 1
    tot["within2"] += within is not None and within <= 2
    tot["kept"] += first is not None and not worse
    tot["stops"] += sum(stops)
print(f"within 10 % by car episode 2: {tot['within2']} of {tot['runs']}; no car episode after the first "
      f"arrival above 1.3x the best so far: {tot['kept']} of {tot['runs']}; simulation e-stops {tot['stops']} "
      f"in {tot['sim_eps']} episodes, runs with at most one: {tot['runs_le1']} of {tot['sim_runs']}; "
      f"model check failed in {tot.get('checks', 0)} of {tot.get('learned', 0)} learned car episodes")
