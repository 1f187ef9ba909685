% pilco-matlab's own cart-pole learning (scenarios/cartPole/cartPole_learn.m), timed, for the
% side-by-side with `pilco-host run --plant cart_pole.wasm` (BENCHMARKS.md). It runs the
% package's own settings_cp (its seed: rand/randn 'seed' 1), without plots, and writes per
% trial the cost sum, the pole tip's distance to the upright tip over the last second, and the
% wall time of the trial (model training + policy learning + rollout).
%
% Usage (pilco-matlab obtained separately, e.g. a clone of github.com/UCL-SML/pilco-matlab;
% nothing is fetched by this script). Octave treats `do` as a keyword: in the copy, rename the
% variable `do` to `dout` in base/propagate.m and base/propagated.m first, e.g.
%   sed -i 's/\<do\>/dout/g' base/propagate.m base/propagated.m
% then, from this repository's root:
%   PILCO_MATLAB=/path/to/pilco-matlab OUT=runs/pilco-matlab-cartpole.json \
%     octave-cli tools/octave/cartpole_learn.m

1; % a script file
root = getenv('PILCO_MATLAB');
if isempty(root), error('set PILCO_MATLAB to a pilco-matlab checkout'); end
out = getenv('OUT'); if isempty(out), out = 'pilco-matlab-cartpole.json'; end
here = pwd;
cd(fullfile(root, 'scenarios', 'cartPole'));
settings_cp;                      % the package's settings (seeds the generators)
plotting.verbosity = 0; opt.verbosity = 0;
basename = 'cartPole_';
t_all = tic;
tip = @(z) sqrt((z(:,1) + 0.5*sin(z(:,4))).^2 + (0.5*cos(z(:,4)) + 0.5).^2);
trials = {};
for jj = 1:J
  t0 = tic;
  [xx, yy, realCost{jj}, latent{jj}] = ...
    rollout(gaussian(mu0, S0), struct('maxU',policy.maxU), H, plant, cost);
  x = [x; xx]; y = [y; yy];
  trials{end+1} = struct('trial', 0, 'cost', sum(realCost{jj}), ...
    'tip_last_second', max(tip(latent{jj}(end-9:end,:))), 'seconds', toc(t0));
end
mu0Sim(odei,:) = mu0; S0Sim(odei,odei) = S0;
mu0Sim = mu0Sim(dyno); S0Sim = S0Sim(dyno,dyno);
for j = 1:N
  t0 = tic;
  trainDynModel;
  learnPolicy;
  applyController;
  trials{end+1} = struct('trial', j, 'cost', sum(realCost{j+J}), ...
    'tip_last_second', max(tip(latent{j}(end-9:end,:))), 'seconds', toc(t0));
  printf('trial %d: cost %.3f, tip within %.3f m over the last second, %.1f s\n', j, ...
    trials{end}.cost, trials{end}.tip_last_second, trials{end}.seconds);
  fflush(stdout);
end
cd(here);
f = fopen(out, 'w');
fprintf(f, '{"source":"pilco-matlab scenarios/cartPole under GNU Octave %s","total_seconds":%.3f,"trials":[', ...
  version(), toc(t_all));
for k = 1:numel(trials)
  t = trials{k};
  if k > 1, fprintf(f, ','); end
  fprintf(f, '{"trial":%d,"cost":%.6f,"tip_last_second":%.6f,"seconds":%.3f}', ...
    t.trial, t.cost, t.tip_last_second, t.seconds);
end
fprintf(f, ']}\n');
fclose(f);
printf('wrote %s\n', out);
