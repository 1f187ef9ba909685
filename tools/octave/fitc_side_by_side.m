% FITC with optimised inducing inputs, side by side (issue 13, item 3): pilco-matlab's own
% training (gp/train.m: hyper-parameters by the full GP, then the inducing inputs optimised
% under FITC's marginal likelihood, starting from a random subset) and its predictions
% (gp/gp1.m) on the data of pilco-core's `fitc_accuracy` bench — the default study's 600
% transitions (core/benches/data/study-seed1.json), trained on the first 480 (12 episodes) and
% tested on the last 120. Predictions at the test inputs (zero input covariance) with the
% model's uncertainty plus the noise sn², as the bench does. Prints NLPD (nats, mean over the
% test points with a positive variance), RMSE and the number of non-positive variances per
% output, and the training time; compare with `cargo bench -p pilco-core --bench
% fitc_accuracy` (farthest-point inducing inputs, not optimised).
%
% Usage (pilco-matlab obtained separately, e.g. a clone of github.com/UCL-SML/pilco-matlab;
% nothing is fetched here), from this repository's root:
%   PILCO_MATLAB=/path/to/pilco-matlab octave-cli tools/octave/fitc_side_by_side.m
% Optional: ITER="300 500" (pilco's scenarios' trainOpt: line searches for the full GP and
% for the inducing inputs; the first sparse training runs 3× the second), SIZES="50 100 200",
% FIXTURE=file (default the study's; the bench's pendulum transitions, split the same way —
% the first 480 and the last 120 of 600 random ones — with
% `FITC_EXPORT=/tmp/pendulum.json cargo bench -p pilco-core --bench fitc_accuracy`; or the
% cart-pole run's core/tests/data/cart_pole_transitions.json, the bench's third table: the
% first 480 of 640 and the last 160). One NLPD and one RMSE column per output.

1; % a script file
warning('off', 'all');
root = getenv('PILCO_MATLAB');
if isempty(root), error('set PILCO_MATLAB to a pilco-matlab checkout'); end
for d = {'base', 'util', 'gp'}
  addpath(fullfile(root, d{1}));
end
iter = str2num(getenv('ITER')); if isempty(iter), iter = [300 500]; end
sizes = str2num(getenv('SIZES')); if isempty(sizes), sizes = [50 100 200]; end
fixture = getenv('FIXTURE');
if isempty(fixture), fixture = 'core/benches/data/study-seed1.json'; end
fx = jsondecode(fileread(fixture));
X = fx.inputs; Y = fx.targets;
ntr = 480; [n, D] = size(X); E = size(Y, 2);
Xtr = X(1:ntr, :); Ytr = Y(1:ntr, :); Xte = X(ntr+1:n, :); Yte = Y(ntr+1:n, :);
printf('train on %d transitions, test on %d; line searches [%d %d]\n', ntr, n - ntr, iter);
printf('%s\n| model |%s%s variance <= 0 | training (s) |\n', fixture, ...
       sprintf(' NLPD %d |', 1:E), sprintf(' RMSE %d |', 1:E));
printf('|---|%s---|---|\n', repmat('---|', 1, 2 * E));
for M = [0 sizes]
  rand('twister', 1); randn('state', 1);              % train.m's random initial subset
  dyn = struct('inputs', Xtr, 'targets', Ytr);
  if M > 0, dyn.induce = zeros(M, 0, 1); end         % no field: the full GP
  t0 = tic;
  evalc('dyn = train(dyn, [], iter);');               % its progress chatter captured
  secs = toc(t0);
  clear gp1;                                          % gp1 caches per model
  nlpd = zeros(1, E); sse = zeros(1, E); bad = zeros(1, E);
  for i = 1:(n - ntr)
    [Mi, Si] = gp1(dyn, Xte(i, :)', zeros(D));
    for a = 1:E
      v = Si(a, a) + exp(2 * dyn.hyp(D + 2, a));
      r = Yte(i, a) - Mi(a);
      if v > 0, nlpd(a) += 0.5 * log(2 * pi * v) + r^2 / (2 * v); else bad(a) += 1; end
      sse(a) += r^2;
    end
  end
  nlpd = nlpd ./ (n - ntr - bad); rmse = sqrt(sse / (n - ntr));
  if M == 0, label = 'full GP'; else label = sprintf('FITC, %d optimised inducing', M); end
  printf('| %s |%s%s %d | %.1f |\n', label, sprintf(' %.3f |', nlpd), ...
         sprintf(' %.2e |', rmse), sum(bad), secs);
end
