% The objective side by side (issue 13; issue 37: the dynamics predicted with gp1d, as every
% pilco-matlab scenario does — gp2d is its policy's function): one J + dJ/dθ of pilco-matlab's
% value.m on the same data
% as pilco-core's `objective_real_episode` bench — the default study's last policy search
% (core/benches/data/study-seed1.json: its transitions and starting policy) — at its first 200,
% 400 and all 600 transitions, full GP and FITC with 200 inducing inputs (pilco's train.m:
% hyper-parameters by the full GP, inducing inputs optimised), 40 steps, an RBF policy of 100
% centres (the fixture's centres, length-scales and weights, the weights turned into congp's
% pseudo-targets; the GP's hyper-parameters are pilco's own training on the same data),
% u_max = 4, saturating cost at [5, 0] with W = I, start N([0, 0], 1e-4 I). Prints, per case,
% the median of 5 evaluations' wall time; compare with
% `cargo bench -p pilco-core --bench objective -- objective_real_episode`.
%
% Usage (pilco-matlab obtained separately, e.g. a clone of github.com/UCL-SML/pilco-matlab;
% nothing is fetched here). Octave treats `do` as a keyword: in the copy, first
%   sed -i 's/\<do\>/dout/g' base/propagate.m base/propagated.m
% then, from this repository's root:
%   PILCO_MATLAB=/path/to/pilco-matlab octave-cli tools/octave/objective_side_by_side.m

1; % a script file
warning('off', 'all');
root = getenv('PILCO_MATLAB');
if isempty(root), error('set PILCO_MATLAB to a pilco-matlab checkout'); end
for d = {'base', 'util', 'gp', 'control', 'loss'}
  addpath(fullfile(root, d{1}));
end
fixture = getenv('FIXTURE');
if isempty(fixture), fixture = 'core/benches/data/study-seed1.json'; end
fx = jsondecode(fileread(fixture));
X = fx.inputs; Y = fx.targets; p = fx.policy_params(:);
nb = 100;
plant.dyni = [1 2]; plant.dyno = [1 2]; plant.difi = [1 2]; plant.angi = [];
plant.poli = [1 2]; plant.odei = [1 2]; plant.augi = []; plant.prop = @propagated;
policy.fcn = @(policy, m, s) conCat(@congp, @gSat, policy, m, s);
policy.maxU = 4;
policy.p.inputs = [p(3:2+nb), p(3+nb:2+2*nb)];        % centres, nb x 2
policy.p.hyp = [p(1); p(2); 0; log(0.01)];            % log length-scales, log sf, log sn
% congp's weights are (K + sn² I)⁻¹ targets: pseudo-targets that give the fixture's weights
% make it the same function as pilco-core's weights-form RBF
w = p(3+2*nb:2+3*nb); C = policy.p.inputs; ell = exp(p(1:2));
K = exp(-((C(:,1) - C(:,1)').^2 / ell(1)^2 + (C(:,2) - C(:,2)').^2 / ell(2)^2) / 2);
policy.p.targets = (K + 0.01^2 * eye(nb)) * w;       % nb x 1
cost.fcn = @lossSat; cost.z = [5; 0]; cost.W = eye(2); cost.gamma = 1;
m0 = [0; 0]; S0 = 1e-4 * eye(2); H = 40;
printf('case            n   J          median of 5 (ms)\n');
cases = {};
for n = [200 400 600]
  for sparse = [0 200]
    if sparse > 0 && n <= sparse, continue; end
    dyn = struct();
    % every pilco-matlab scenario predicts the dynamics with gp1d (gp0d without inducing
    % inputs; FITC with them): the work pilco-host's objective does
    dyn.fcn = @gp1d; dyn.train = @train;
    dyn.inputs = X(1:n, :); dyn.targets = Y(1:n, :);
    if sparse > 0, dyn.induce = zeros(sparse, 0, 1); else dyn.induce = zeros(0, 0, 1); end
    % the training is not what is timed: few iterations, its chatter captured
    evalc('dyn = train(dyn, plant, [100 100]);');
    t = zeros(1, 5);
    for k = 1:5
      t0 = tic; [J, dJ] = value(policy.p, m0, S0, dyn, policy, plant, cost, H); t(k) = toc(t0);
    end
    label = 'full'; if sparse > 0, label = sprintf('fitc%d', sparse); end
    printf('%-10s %6d   %-8.6f %8.1f\n', label, n, J, 1000 * median(t));
    if sparse == 0
      % pilco's trained hyper-parameters and its J, for pilco-host's evaluation of the same J
      % (core/examples/peer_j.rs)
      cases{end + 1} = struct('n', n, 'hyp', dyn.hyp, 'J', J, 'ms', 1000 * median(t));
    end
  end
end
out = getenv('HYP_OUT');
if ~isempty(out)
  f = fopen(out, 'w'); fprintf(f, '%s', jsonencode(cases)); fclose(f);
end
