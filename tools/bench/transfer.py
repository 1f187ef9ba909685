#!/usr/bin/env python3
"""Calibrated sim-to-real transfer on simulated cars (issue 14): for each car parameter file and
seed, run `cargo xtask alphabot --params CAR --seed S [ARGS]` (calibrate the car, learn in a
simulation of it, transfer the best simulation policy, learn on the car) and tabulate the car run: does the transferred policy (car
episode 0) reach the target region, the car's best possible travel time
(`alphabot-daemon --params CAR optimum`), the first car episode whose travel time (first step in
the target region x 0.1 s) is within 10 % of it, and the experience on the car until then
(4 s per episode).

usage: tools/bench/transfer.py [--seeds 1,2] [--json OUT] [--xtask-args '--sim-runs 1'] CAR.toml...   (from the repository root)
"""
import json, os, re, subprocess, sys

def main():
    args = sys.argv[1:]
    seeds = [1]
    if args[:1] == ['--seeds']:
        seeds = [int(s) for s in args[1].split(',')]
        args = args[2:]
    extra, out_json = [], None
    if args[:1] == ['--json']:
        out_json = args[1]
        args = args[2:]
    if args[:1] == ['--xtask-args']:
        extra = args[1].split()
        args = args[2:]
    rows = []
    for car in args:
        opt = subprocess.run(['target/release/alphabot-daemon', '--params', car, 'optimum'],
                             capture_output=True, text=True, check=True).stdout
        best = float(re.search(r': ([0-9.]+) s', opt).group(1))
        for s in seeds:
            log = subprocess.run(['cargo', 'xtask', 'alphabot', '--params', car, '--seed', str(s)] + extra,
                                 capture_output=True, text=True)
            m = re.search(r'run folders in (\S+)', log.stderr + log.stdout)
            if log.returncode != 0 or not m:
                print(log.stderr[-2000:], file=sys.stderr)
                rows.append((car, s, 'failed'))
                continue
            out = m.group(1)
            car_s = json.load(open(os.path.join(out, 'car', 'summary.json')))
            chosen = re.search(r'transferring the best simulation policy: (\S+)', log.stderr)
            sim_s = json.load(open(os.path.join(chosen.group(1) if chosen else os.path.join(out, 'sim'), 'summary.json')))
            eps = car_s['episodes']
            steps = [e['steps_to_target'] for e in eps]
            cell = ' '.join('%.1f/%s' % (e['cost'], '-' if t is None else t) for e, t in zip(eps, steps))
            within = next((i for i, t in enumerate(steps) if t is not None and t * 0.1 <= 1.1 * best + 1e-9), None)
            sim_best = min(sim_s['episodes'], key=lambda e: e['cost'])
            rows.append((car, s, dict(
                out=out, best=best, first=steps[0], cells=cell, within=within,
                experience=None if within is None else 4 * (within + 1),
                sim_best='%.1f/%s' % (sim_best['cost'], sim_best['steps_to_target']),
                wall=round(car_s.get('total_wall_s', 0) + sim_s.get('total_wall_s', 0)))))
            r = rows[-1][2]
            print(f"{os.path.basename(car)} seed {s}: best {best} s; car episode 0 "
                  f"{'reaches the region at step %s' % r['first'] if r['first'] is not None else 'does not reach the region'}; "
                  f"within 10 % at car episode {within} ({r['experience']} s of experience); "
                  f"sim best {r['sim_best']}; car {cell}; {out}", flush=True)
    if out_json:
        json.dump(rows, open(out_json, 'w'), indent=1)

if __name__ == '__main__':
    main()
