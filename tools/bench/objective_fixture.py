#!/usr/bin/env python3
"""The objective bench's real learning episode (issue 13): from a run folder of the default study,
the training transitions of its last policy search (every episode before the last: inputs
[x, v, u], targets [x', v'] - [x, v], as the GP is trained) and the policy the last search
started from (the learned parameters of the episode before it), written as JSON for
core/benches/common/mod.rs (the objective and fitc_accuracy benches).

usage: tools/bench/objective_fixture.py RUN_DIR OUT.json
(the committed core/benches/data/study-seed1.json: `pilco-host run --plant
target/plugins/double_integrator.wasm --seed 1 --out RUN_DIR`, regenerated 2026-12-24: the
study of 2026-12-15 it was made from no longer produced it — 560 of its 600 transitions differ
from today's default study)
"""
import glob, json, os, sys

run, out = sys.argv[1], sys.argv[2]
eps = [json.load(open(f)) for f in sorted(glob.glob(os.path.join(run, 'episodes', 'ep-*.json')))]
train = eps[:-1]  # the last search trained on every episode before the last one
inputs, targets = [], []
for e in train:
    s, u = e['states'], e['controls']
    for k in range(len(u)):
        inputs.append([s[k][0], s[k][1], u[k][0]])
        targets.append([s[k + 1][0] - s[k][0], s[k + 1][1] - s[k][1]])
policy = train[-1]['learned']['policy_params']
json.dump({'source': f'{os.path.basename(run)}: episodes 0-{len(train) - 1}, policy of episode {len(train) - 1}',
           'inputs': inputs, 'targets': targets, 'policy_params': policy}, open(out, 'w'))
print(f'{len(inputs)} transitions, {len(policy)} policy parameters -> {out}')
