% Golden vectors for the trigonometric augmentation (pilco-matlab util/gTrig.m).
%
% Usage (from the repository root; pilco-matlab obtained separately, e.g. a clone of
% github.com/UCL-SML/pilco-matlab — nothing is fetched by this script):
%
%   PILCO_MATLAB=/path/to/pilco-matlab octave-cli tools/octave/golden_gtrig.m
%
% Writes gauss/tests/golden/gTrig.json in the conventions of gauss/tests/golden/README.md:
% numbers with %.17g, every array a list of rows, indices 0-based (`idx`).

1; % a script file that defines functions
root = getenv('PILCO_MATLAB');
if isempty(root), error('set PILCO_MATLAB to a pilco-matlab checkout'); end
addpath(fullfile(root, 'util'));

function s = num(x)
  if isnan(x), error('NaN in output'); end
  s = sprintf('%.17g', x);
end

function s = rows(a)
  if isempty(a), s = '[]'; return; end
  parts = cell(1, size(a, 1));
  for r = 1:size(a, 1)
    parts{r} = ['[' strjoin(arrayfun(@num, a(r, :), 'UniformOutput', false), ',') ']'];
  end
  s = ['[' strjoin(parts, ',') ']'];
end

cases = {};
% (m, v, angle indices 1-based, scales)
A = [0.8 0.2 0.3; 0.2 1.5 -0.4; 0.3 -0.4 0.5];
B = [0.9 0.1 -0.2 0.05; 0.1 0.4 0.1 0.0; -0.2 0.1 1.2 0.3; 0.05 0.0 0.3 0.7];
defs = { ...
  {0.4, 0.3, 1, 1}, ...
  {[0.7; -1.2; 2.9], A, [3 2], [1 0.5]}, ...
  {[1.1; -0.3; 3.0; -2.2], B, [2 4 1], [1 2.5 0.75]}, ...
  {[0.3; pi - 0.05], [1e-3 2e-4; 2e-4 4e-4], 2, 1}};
out = {};
for c = 1:numel(defs)
  d = defs{c}; m = d{1}; v = d{2}; i = d{3}; e = d{4};
  [M, V, C, dMdm, dVdm, dCdm, dMdv, dVdv, dCdv] = gTrig(m, v, i, e);
  % gTrig's output covariance V is stored as "S" (and dVd* as dSd*), as for the other blocks
  out{end+1} = sprintf(['{"m":%s,"v":%s,"idx":%s,"e":%s,"M":%s,"S":%s,"C":%s,' ...
    '"dMdm":%s,"dSdm":%s,"dCdm":%s,"dMdv":%s,"dSdv":%s,"dCdv":%s}'], ...
    rows(m), rows(v), rows(i - 1), rows(e(:)'), rows(M), rows(V), rows(C), ...
    rows(dMdm), rows(dVdm), rows(dCdm), rows(dMdv), rows(dVdv), rows(dCdv));
end
f = fopen('gauss/tests/golden/gTrig.json', 'w');
fprintf(f, '{"source":"pilco-matlab util/gTrig.m under GNU Octave %s","cases":[%s]}\n', ...
  version(), strjoin(out, ','));
fclose(f);
printf('wrote gauss/tests/golden/gTrig.json (%d cases)\n', numel(out));
