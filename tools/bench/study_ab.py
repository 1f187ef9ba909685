#!/usr/bin/env python3
"""Time the default study with two builds, interleaved, and check that they learn the same
(issue 13). On a virtual machine whose speed changes from hour to hour, only runs taken side
by side compare: this runs A, B, A, B, ... and prints each run's wall time, user CPU and peak
RSS (GNU time), the medians, and whether every episode file of every run equals A's first run
with the timing fields left out.

usage: tools/bench/study_ab.py [--rounds N] [--seed S] [--plant FILE] [--out DIR] [--warm-up]
                               [--timeout T] A_BIN:A_PLUGINS B_BIN:B_PLUGINS
                               [-- extra pilco-host run args]

A_BIN is a pilco-host binary, A_PLUGINS the folder with its plant (--plant, a file name in that
folder: double_integrator.wasm unless given, e.g. cart_pole.wasm), rbf_policy.wasm and
saturating_cost.wasm (a build's target/plugins). A build's first run of
new plugins compiles them (kept in the compiled-component cache afterwards), so --warm-up runs
each build once first (one learning episode) and no timed run pays for compiling. A run that
takes longer than --timeout seconds (default 3600) is stopped and reported. Exit status 1 if
the episodes differ.

Example (a worktree of an older commit built into /tmp/old-target):
  tools/bench/study_ab.py --rounds 3 --warm-up \\
    /tmp/old-target/release/pilco-host:/tmp/old-target/plugins \\
    target/release/pilco-host:target/plugins
"""
import argparse, glob, json, os, shutil, signal, statistics, subprocess, sys

# timing fields of the episode files: they differ from run to run
TIMING = {'wall_seconds', 'rollout_seconds', 'gp_seconds', 'opt_seconds',
          'policy_call_seconds', 'cost_call_seconds'}


def strip(o):
    if isinstance(o, dict):
        return {k: strip(v) for k, v in o.items() if k not in TIMING}
    if isinstance(o, list):
        return [strip(v) for v in o]
    return o


def episodes(run_dir):
    files = sorted(glob.glob(os.path.join(run_dir, 'episodes', 'ep-*.json')))
    return [strip(json.load(open(f))) for f in files]


def build(spec, plant):
    if ':' not in spec:
        sys.exit(f'study_ab: {spec!r} is not BIN:PLUGINS')
    exe, plugins = spec.split(':', 1)
    for path in [exe] + [os.path.join(plugins, p) for p in
                         (plant, 'rbf_policy.wasm', 'saturating_cost.wasm')]:
        if not os.path.exists(path):
            sys.exit(f'study_ab: {path} does not exist')
    return exe, plugins


TIME = '/usr/bin/time'


def run(exe, plugins, plant, seed, out, extra, timeout, episodes_arg=None):
    cmd = [TIME, '-f', '%e %U %M', exe, 'run',
           '--plant', os.path.join(plugins, plant),
           '--policy', os.path.join(plugins, 'rbf_policy.wasm'),
           '--cost', os.path.join(plugins, 'saturating_cost.wasm'),
           '--seed', str(seed), '--quiet', '--out', out] + extra
    if episodes_arg is not None:
        # the warm-up's one episode in place of any --episodes of the extra flags
        cmd = [x for i, x in enumerate(cmd) if x != '--episodes' and
               (i == 0 or cmd[i - 1] != '--episodes')]
        cmd += ['--episodes', str(episodes_arg)]
    shutil.rmtree(out, ignore_errors=True)
    # its own process group: a run that times out is stopped with GNU time's child
    p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(p.pid, signal.SIGKILL)
        p.communicate()
        sys.exit(f'study_ab: {" ".join(cmd)} took longer than {timeout} s; stopped')
    if p.returncode != 0:
        sys.exit(f'study_ab: {" ".join(cmd)} failed:\n{err}')
    wall, user, rss = err.strip().splitlines()[-1].split()
    return float(wall), float(user), int(rss) / 1024


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--rounds', type=int, default=3)
    ap.add_argument('--seed', type=int, default=1)
    ap.add_argument('--plant', default='double_integrator.wasm')
    ap.add_argument('--out', default='/tmp/study_ab')
    ap.add_argument('--warm-up', action='store_true')
    ap.add_argument('--timeout', type=float, default=3600.0)
    ap.add_argument('a')
    ap.add_argument('b')
    ap.add_argument('extra', nargs=argparse.REMAINDER)
    args = ap.parse_args()
    if args.rounds < 1:
        sys.exit('study_ab: --rounds must be at least 1')
    if args.timeout <= 0:
        sys.exit('study_ab: --timeout must be positive')
    if not os.access(TIME, os.X_OK):
        sys.exit(f'study_ab: needs GNU time at {TIME} (Debian package `time`)')
    extra = [x for x in args.extra if x != '--']
    if os.path.basename(args.plant) != args.plant:
        sys.exit(f'study_ab: --plant is a file name in each PLUGINS folder, not {args.plant!r}')
    builds = {'A': build(args.a, args.plant), 'B': build(args.b, args.plant)}
    os.makedirs(args.out, exist_ok=True)
    if args.warm_up:
        for tag, (exe, plugins) in builds.items():
            run(exe, plugins, args.plant, args.seed, os.path.join(args.out, f'warm-{tag}'),
                extra, args.timeout, 1)
    times = {'A': [], 'B': []}
    reference, differ = None, []
    for r in range(1, args.rounds + 1):
        for tag, (exe, plugins) in builds.items():
            out = os.path.join(args.out, f'{tag}{r}')
            wall, user, rss = run(exe, plugins, args.plant, args.seed, out, extra,
                                  args.timeout)
            times[tag].append((wall, user, rss))
            print(f'{tag}{r}: {wall:.2f} s wall, {user:.2f} s user, {rss:.0f} MB peak RSS',
                  flush=True)
            eps = episodes(out)
            if reference is None:
                reference = eps
            elif eps != reference:
                differ.append(f'{tag}{r}')
    for tag, t in times.items():
        print(f'{tag} median: {statistics.median(x[0] for x in t):.2f} s wall, '
              f'{statistics.median(x[1] for x in t):.2f} s user, '
              f'{statistics.median(x[2] for x in t):.0f} MB')
    if differ:
        print(f'episodes differ from A1 in: {", ".join(differ)}')
        sys.exit(1)
    print(f'episodes: all {len(reference)} identical in every run (timings aside)')


if __name__ == '__main__':
    main()
