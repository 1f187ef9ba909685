#!/usr/bin/env python3
"""The objective side by side with a second peer, nrontsis/PILCO (TensorFlow 2 + GPflow).

One J + dJ/dθ of nrontsis/PILCO's own objective, `PILCO.training_loss` (its `predict` loop over
`propagate`: `RbfController.compute_action`, `MGPR.predict_on_noisy_inputs`,
`ExponentialReward.compute_reward`), differentiated by `tf.GradientTape` inside one
`tf.function` — what `gpflow.optimizers.Scipy` (its `optimize_policy`) evaluates per iteration
— on the same case as `tools/octave/objective_side_by_side.m` and `core/examples/peer_j.rs`:
the fixture `core/benches/data/study-seed1.json` (its first 200, 400, 600 transitions), the
fixture's RBF policy of 100 centres (weights turned into pseudo-targets, as for pilco-matlab's
congp), u_max = 4, the saturating cost at [5, 0] with W = I, start N([0, 0], 1e-4 I), 40 steps,
and pilco-matlab's own trained hyper-parameters (the octave script's `HYP_OUT` file), so that
the three compute the same J.

Two things are adapted so that the function is the same, not the work:
- nrontsis/PILCO squashes the control with `squash_sin` (u_max sin u); pilco-matlab and
  pilco-host use gSat (u_max (9 sin u + sin 3u) / 8). `squash_sat` below is gSat written on
  nrontsis's own `squash_sin` (the linear map [u; 3u], the same as pilco's gSat.m); it costs
  one 2 x 2 moment computation per step, nothing beside the GP's.
- nrontsis's loss sums the rewards of the states *before* each of its H propagations (steps
  0..H-1), pilco's of the states after them (1..H). The timed function is nrontsis's own
  (H propagations, H rewards); for the check of J, pilco's J is formed from the same model as
  H - (R_{H+1} - r_0), outside the timing.

Nothing is fetched: nrontsis/PILCO is a checkout given by PILCO_TF (its `pilco/` package is
imported from there), in an environment with the pinned packages of
`tools/bench/nrontsis-requirements.txt`. Usage, from this repository's root:

    HYP_OUT=h.json PILCO_MATLAB=... octave-cli tools/octave/objective_side_by_side.m
    PILCO_TF=/path/to/nrontsis-PILCO python tools/bench/nrontsis_side_by_side.py h.json \
        [--threads 1] [--reps 9]

Prints per n: pilco-matlab's J (from the file), nrontsis's J in pilco's convention, and the
median wall time of `reps` evaluations of J + dJ/dθ (after one untimed call that traces the
graph) on `threads` threads (TensorFlow's intra- and inter-op pools).
"""

import argparse
import json
import os
import sys
import time

# set before TensorFlow starts its thread pools
parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("hyp", help="pilco-matlab's hyper-parameters (objective_side_by_side.m HYP_OUT)")
parser.add_argument("--threads", type=int, default=0, help="0 = TensorFlow's default (all cores)")
parser.add_argument("--reps", type=int, default=9)
parser.add_argument("--fixture", default="core/benches/data/study-seed1.json")
args = parser.parse_args()
os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")

root = os.environ.get("PILCO_TF")
if not root or not os.path.isdir(os.path.join(root, "pilco")):
    sys.exit("set PILCO_TF to a checkout of github.com/nrontsis/PILCO (nothing is fetched here)")
sys.path.insert(0, root)

import numpy as np  # noqa: E402
import tensorflow as tf  # noqa: E402

if args.threads > 0:
    tf.config.threading.set_intra_op_parallelism_threads(args.threads)
    tf.config.threading.set_inter_op_parallelism_threads(args.threads)

import gpflow  # noqa: E402
from pilco.controllers import RbfController, squash_sin  # noqa: E402
from pilco.models import PILCO  # noqa: E402
from pilco.rewards import ExponentialReward  # noqa: E402

f64 = gpflow.config.default_float()
H, NB, UMAX = 40, 100, 4.0


def squash_sat(m, s, max_action):
    """pilco's gSat on nrontsis's squash_sin: u -> a = P u = [u; 3u], y = sin-squash of a with
    amplitudes [9/8, 1/8] u_max, u_sq = Q y = y_1 + y_2. Returns (M, S, C) with C = inv(s) cov."""
    k = m.shape[1]
    eye = tf.eye(k, dtype=f64)
    P = tf.concat([eye, 3.0 * eye], axis=0)  # 2k x k
    Q = tf.concat([eye, eye], axis=1)  # k x 2k
    ma = m @ tf.transpose(P)
    sa = P @ s @ tf.transpose(P)
    amp = tf.concat([9.0 / 8.0 * max_action * tf.ones((1, k), f64),
                     1.0 / 8.0 * max_action * tf.ones((1, k), f64)], axis=1)
    M2, S2, C2 = squash_sin(ma, sa, amp)
    return M2 @ tf.transpose(Q), Q @ S2 @ tf.transpose(Q), tf.transpose(P) @ C2 @ tf.transpose(Q)


class SatRbfController(RbfController):
    """nrontsis's RbfController with pilco's gSat instead of its sine squashing."""

    def compute_action(self, m, s, squash=True):
        M, S, V = RbfController.compute_action(self, m, s, squash=False)
        M, S, V2 = squash_sat(M, S, self.max_action)
        return M, S, V @ V2


def build(fx, hyp, n):
    X = np.array(fx["inputs"], dtype=np.float64)[:n]
    Y = np.array(fx["targets"], dtype=np.float64)[:n]
    p = np.array(fx["policy_params"], dtype=np.float64)
    ell = np.exp(p[0:2])
    C = np.stack([p[2:2 + NB], p[2 + NB:2 + 2 * NB]], axis=1)  # centres, NB x 2
    w = p[2 + 2 * NB:2 + 3 * NB]
    d2 = ((C[:, None, :] - C[None, :, :]) / ell) ** 2
    K = np.exp(-d2.sum(-1) / 2)
    targets = (K + 0.01 ** 2 * np.eye(NB)) @ w  # congp's pseudo-targets for these weights

    ctrl = SatRbfController(state_dim=2, control_dim=1, num_basis_functions=NB, max_action=UMAX)
    ctrl.models[0].X.assign(C)
    ctrl.models[0].Y.assign(targets[:, None])
    ctrl.models[0].kernel.lengthscales.assign(ell)
    reward = ExponentialReward(state_dim=2, W=np.eye(2), t=np.array([5.0, 0.0]))
    m0 = np.zeros((1, 2))
    s0 = 1e-4 * np.eye(2)
    pilco = PILCO((X, Y), controller=ctrl, reward=reward, horizon=H, m_init=m0, S_init=s0)
    hyp = np.array(hyp, dtype=np.float64)  # (D + 2) x E: log ell (D rows), log sf, log sn
    for e, model in enumerate(pilco.mgpr.models):
        model.kernel.lengthscales.assign(np.exp(hyp[:3, e]))
        model.kernel.variance.assign(np.exp(2 * hyp[3, e]))
        model.likelihood.variance.assign(np.exp(2 * hyp[4, e]))
    return pilco, m0, s0


def read_json(path, what):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        sys.exit(f"cannot read {what} {path}: {e}")


def main():
    fx = read_json(args.fixture, "the fixture")
    cases = read_json(args.hyp, "pilco-matlab's hyper-parameters")
    if isinstance(cases, dict):
        cases = [cases]
    for k, c in enumerate(cases):
        ok = isinstance(c, dict) and "n" in c and "hyp" in c
        hyp = np.asarray(c["hyp"], dtype=float) if ok else None
        if not ok or hyp.shape != (5, 2) or not np.isfinite(hyp).all():
            sys.exit(f"{args.hyp}: case {k} needs `n` and a finite 5 x 2 `hyp` "
                     "(objective_side_by_side.m writes them with HYP_OUT)")
        if not 1 <= int(c["n"]) <= len(fx["inputs"]):
            sys.exit(f"{args.hyp}: case {k}: n = {c['n']} is not within the fixture's "
                     f"{len(fx['inputs'])} transitions")
    print(f"nrontsis/PILCO, TensorFlow {tf.__version__}, GPflow {gpflow.__version__}, "
          f"threads {args.threads or 'default'}")
    print("    n   J (pilco-matlab)   J (nrontsis)   |ΔJ|       ms (median of %d)" % args.reps)
    for c in cases:
        n = int(c["n"])
        pilco, m0, s0 = build(fx, c["hyp"], n)
        # the policy's parameters, as gpflow.optimizers.Scipy sees them
        variables = pilco.trainable_variables

        @tf.function
        def loss_and_grad():
            with tf.GradientTape(watch_accessed_variables=False) as tape:
                tape.watch(variables)
                loss = pilco.training_loss()
            return loss, tape.gradient(loss, variables)

        loss_and_grad()  # trace the graph (untimed, as Scipy's first call)
        times = []
        for _ in range(args.reps):
            t0 = time.perf_counter()
            loss, grads = loss_and_grad()
            _ = [g.numpy() for g in grads]
            times.append((time.perf_counter() - t0) * 1e3)
        times.sort()
        # pilco's convention: J = Σ_{t=1..H} (1 - r_t) = H - (R_{H+1} - r_0)
        r_h1 = float(pilco.predict(m0, s0, H + 1)[2].numpy()[0, 0])
        r_0 = float(pilco.reward.compute_reward(m0, s0)[0].numpy()[0, 0])
        j = H - (r_h1 - r_0)
        pj = float(c.get("J", float("nan")))
        print(f"{n:>5}   {pj:>16.6f}   {j:>12.6f}   {abs(pj - j):.1e}    {times[len(times) // 2]:.1f}")


if __name__ == "__main__":
    main()
