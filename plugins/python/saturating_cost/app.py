"""saturating-cost-py: pilco's saturating cost (`lossSat`) in Python — `pilco-host new cost NAME
--lang python` starts from this file —
``c(x) = 1 − exp(−(x − z)ᵀ W (x − z) / 2)`` with W = diag(1/scale²)/width² over the augmented
state, an angle itself weighted 0 (its sine and cosine carry it), and its exact mean and
variance under x ~ N(m, s) with their Jacobians. Pure Python: the D x D algebra (D is small) is
written out below.

Build, check and learn (README.md): ``./build.sh``, ``pilco-host conform saturating_cost_py.wasm``,
``pilco-host run --plant PLANT.wasm --cost saturating_cost_py.wasm``.
"""

import math

import pilco_sdk as pilco
from pilco_sdk.settings import number, positive


def solve_right(w, a):
    """W A⁻¹ for D x D matrices as rows (Gauss–Jordan on Aᵀ with partial pivoting), and det A."""
    d = len(a)
    # X A = W  <=>  Aᵀ Xᵀ = Wᵀ
    m = [[a[j][i] for j in range(d)] + [w[k][i] for k in range(d)] for i in range(d)]
    det = 1.0
    for c in range(d):
        p = max(range(c, d), key=lambda r: abs(m[r][c]))
        if m[p][c] == 0.0:
            raise ValueError("a singular matrix (I + S W)")
        if p != c:
            m[c], m[p] = m[p], m[c]
            det = -det
        det *= m[c][c]
        inv = 1.0 / m[c][c]
        m[c] = [v * inv for v in m[c]]
        for r in range(d):
            if r != c and m[r][c] != 0.0:
                f = m[r][c]
                m[r] = [v - f * u for v, u in zip(m[r], m[c])]
    xt = [row[d:] for row in m]
    return [[xt[j][i] for j in range(d)] for i in range(d)], det


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(len(b))) for j in range(len(b[0]))] for i in range(len(a))]


class Saturating(pilco.Cost):
    name = "saturating-cost-py"
    version = "0.1.0"
    description = "1 - exp(-(x - z)' W (x - z) / 2), W = diag(1/scale^2)/width^2; exact moments (pilco lossSat)"
    range = (0.0, 1.0)
    settings = [number("width", 1.0, "", "sigma_c in units of the task's scales, > 0", check=positive)]

    def bind(self, ctx):
        d = ctx.state_dim
        angles = {e.source for e in ctx.entries if e.kind != "value"}
        self.z = list(ctx.target)
        self.w = [
            [
                1.0 / (ctx.scales[i] ** 2 * self.width**2)
                if i == j and not (ctx.entries[i].kind == "value" and ctx.entries[i].source in angles)
                else 0.0
                for j in range(d)
            ]
            for i in range(d)
        ]

    def eval(self, x):
        r = [a - b for a, b in zip(x, self.z)]
        q = sum(r[i] * self.w[i][j] * r[j] for i in range(len(r)) for j in range(len(r)))
        return 1.0 - math.exp(-q / 2.0)

    def expected(self, m, s, want_jacobians):
        d, w = len(m), self.w
        r = [a - b for a, b in zip(m, self.z)]
        eye = [[1.0 if i == j else 0.0 for j in range(d)] for i in range(d)]
        sw = matmul(s, w)
        # iSpW = W (I + S W)⁻¹, i2SpW = W (I + 2 S W)⁻¹ (pilco's names)
        ispw, det1 = solve_right(w, [[eye[i][j] + sw[i][j] for j in range(d)] for i in range(d)])
        i2spw, det2 = solve_right(w, [[eye[i][j] + 2.0 * sw[i][j] for j in range(d)] for i in range(d)])
        q1 = [sum(ispw[i][j] * r[j] for j in range(d)) for i in range(d)]  # iSpW r
        q2 = [sum(i2spw[i][j] * r[j] for j in range(d)) for i in range(d)]
        neg_l = math.exp(-sum(a * b for a, b in zip(r, q1)) / 2.0) / math.sqrt(det1)  # −L
        r2 = math.exp(-sum(a * b for a, b in zip(r, q2))) / math.sqrt(det2)
        mean, var = 1.0 - neg_l, r2 - neg_l * neg_l
        if not want_jacobians:
            return pilco.Moments(mean, var)
        # L = −neg_l: dL/dm = −L rᵀ iSpW, dL/ds = L (iSpW r rᵀ − I) iSpW / 2 (lossSat)
        big_l = -neg_l
        dl_dm = [-big_l * q1[i] for i in range(d)]
        dl_ds = [[big_l * (q1[i] * q1[j] - ispw[i][j]) / 2.0 for j in range(d)] for i in range(d)]
        dr2_dm = [-2.0 * r2 * q2[i] for i in range(d)]
        dr2_ds = [[r2 * (2.0 * q2[i] * q2[j] - i2spw[i][j]) for j in range(d)] for i in range(d)]
        dv_dm = [dr2_dm[i] - 2.0 * big_l * dl_dm[i] for i in range(d)]
        dv_ds = [[dr2_ds[i][j] - 2.0 * big_l * dl_ds[i][j] for j in range(d)] for i in range(d)]
        return pilco.Moments(mean, var, dl_dm, dl_ds, dv_dm, dv_ds)


Cost = pilco.export_cost(Saturating)
