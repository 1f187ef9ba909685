% pilco-matlab's own learning loop of one of its scenarios (scenarios/<name>/<name>_learn.m:
% the random rollouts, then trainDynModel, learnPolicy, applyController per trial), timed, for
% the side-by-side with pilco-host's plant of the same name (BENCHMARKS.md). It runs the
% package's own settings file (its seed: rand/randn 'seed' 1), without plots, and writes per
% trial the cost sum, the tip's distance to the upright tip over the last second (the largest
% over its steps), and the wall time of the trial (model training + policy learning + rollout).
%
%   SCENARIO   settings / folder / tip
%   cartPole   settings_cp   pole tip (l = 0.5 m), cart at 0          (the default)
%   doublePendulum  settings_dp   outer tip (l1 = l2 = 0.5 m)
%   cartDoublePendulum  settings_cdp  outer tip over x = 0 (l2 = l3 = 0.6 m)
%
% Usage (pilco-matlab obtained separately, e.g. a clone of github.com/UCL-SML/pilco-matlab;
% nothing is fetched by this script). Octave treats `do` as a keyword: in the copy, rename the
% variable `do` to `dout` in base/propagate.m and base/propagated.m first, e.g.
%   sed -i 's/\<do\>/dout/g' base/propagate.m base/propagated.m
% then, from this repository's root:
%   PILCO_MATLAB=/path/to/pilco-matlab SCENARIO=doublePendulum OUT=runs/pilco-matlab-dp.json \
%     octave-cli tools/octave/scenario_learn.m
% (TRIALS=K stops after K learning trials, e.g. to fit a time budget; the default is the
% settings file's N.)

1; % a script file
root = getenv('PILCO_MATLAB');
if isempty(root), error('set PILCO_MATLAB to a pilco-matlab checkout'); end
scenario = getenv('SCENARIO'); if isempty(scenario), scenario = 'cartPole'; end
out = getenv('OUT'); if isempty(out), out = ['pilco-matlab-' scenario '.json']; end
here = pwd;
cd(fullfile(root, 'scenarios', scenario));
switch scenario
  case 'cartPole'
    settings_cp;                  % the package's settings (seeds the generators)
    tip = @(z) sqrt((z(:,1) + 0.5*sin(z(:,4))).^2 + (0.5*cos(z(:,4)) + 0.5).^2);
  case 'doublePendulum'
    settings_dp;
    tip = @(z) sqrt((0.5*sin(z(:,3)) + 0.5*sin(z(:,4))).^2 + ...
                    (0.5*cos(z(:,3)) + 0.5*cos(z(:,4)) - 1).^2);
  case 'cartDoublePendulum'
    settings_cdp;
    tip = @(z) sqrt((z(:,1) - 0.6*sin(z(:,5)) - 0.6*sin(z(:,6))).^2 + ...
                    (0.6*cos(z(:,5)) + 0.6*cos(z(:,6)) - 1.2).^2);
  otherwise
    error('SCENARIO must be cartPole, doublePendulum or cartDoublePendulum, not %s', scenario);
end
last = round(1/dt);               % the steps of the last second
trials_env = getenv('TRIALS'); if ~isempty(trials_env), N = min(N, str2double(trials_env)); end
plotting.verbosity = 0; opt.verbosity = 0;
basename = [scenario '_'];
t_all = tic;
trials = {};
for jj = 1:J
  t0 = tic;
  [xx, yy, realCost{jj}, latent{jj}] = ...
    rollout(gaussian(mu0, S0), struct('maxU',policy.maxU), H, plant, cost);
  x = [x; xx]; y = [y; yy];
  trials{end+1} = struct('trial', 0, 'cost', sum(realCost{jj}), ...
    'tip_last_second', max(tip(latent{jj}(end-last+1:end,:))), 'seconds', toc(t0));
end
mu0Sim(odei,:) = mu0; S0Sim(odei,odei) = S0;
mu0Sim = mu0Sim(dyno); S0Sim = S0Sim(dyno,dyno);
for j = 1:N
  t0 = tic;
  trainDynModel;
  learnPolicy;
  applyController;
  trials{end+1} = struct('trial', j, 'cost', sum(realCost{j+J}), ...
    'tip_last_second', max(tip(latent{j}(end-last+1:end,:))), 'seconds', toc(t0));
  printf('trial %d: cost %.3f, tip within %.3f m over the last second, %.1f s\n', j, ...
    trials{end}.cost, trials{end}.tip_last_second, trials{end}.seconds);
  fflush(stdout);
end
cd(here);
f = fopen(out, 'w');
fprintf(f, '{"source":"pilco-matlab scenarios/%s under GNU Octave %s","total_seconds":%.3f,"trials":[', ...
  scenario, version(), toc(t_all));
for k = 1:numel(trials)
  t = trials{k};
  if k > 1, fprintf(f, ','); end
  fprintf(f, '{"trial":%d,"cost":%.6f,"tip_last_second":%.6f,"seconds":%.3f}', ...
    t.trial, t.cost, t.tip_last_second, t.seconds);
end
fprintf(f, ']}\n');
fclose(f);
printf('wrote %s\n', out);
