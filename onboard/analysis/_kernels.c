/* The inversion's inner loops in C (pure functions on arrays, no Python API): loaded with ctypes by
 * onboard/analysis/kernels.py, which holds the same computations in numpy for a build without a
 * compiler (and the tests hold the two equal). At 23 x 6 arrays numpy's per-call cost is most of
 * the time of each; here each is one call of a few microseconds.
 *
 * Arrays are C-contiguous doubles (cells: int64 pairs, idx4: int64). Units as in kernels.py.
 * The other sources: _faces.c (the exact bounded solve), _onset.c (the onset fit's costs),
 * _step.c and _coarse.c (whole steps in one call); _kernels.h declares what they share.
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "_kernels.h"

#define ROWS 23

void coefficients(const double *pr, double beta, double *out);

int soilprobe_kernels_version(void) { return 10; }

/* Psi (n x 23), the beta-independent columns of [B | dB/dz]: stage 1 rows [i1, i2), stage 2
 * [i2, i3), stage 3 and 4 from i3; the aftbody's area c_aft min(u, lp) where u = z - lc > 0. */
void psi_columns(const double *z, const double *v, const double *a, int64_t n, double lc,
                 double lp, double c_aft, int64_t i1, int64_t i2, int64_t i3, double *psi) {
    memset(psi, 0, sizeof(double) * (size_t)n * ROWS);
    for (int64_t i = 0; i < n; i++) {
        double zi = z[i], v2 = v[i] * v[i], ai = a[i];
        double *row = psi + i * ROWS;
        if (i >= i1 && i < i2) {
            double zz = zi * zi;
            row[0] = 3.0 * zz * v2 + zz * zi * ai;
            row[1] = zz;
            row[2] = zz * zi;
            row[3] = 6.0 * zi * v2 + 3.0 * zz * ai;
            row[4] = zi;
        } else if (i >= i2 && i < i3) {
            double u = zi - lc, up = 1.0;
            for (int k = 0; k < 4; k++) {
                if (k < 3) row[5 + k] = up * v2;
                row[8 + k] = up * ai;
                up *= u;
            }
            row[20] = zi * zi;
            row[21] = zi * zi * zi;
            row[22] = zi;
        } else if (i >= i3) {
            row[12] = v2;
            row[13] = ai;
            row[14] = 1.0;
            row[15] = zi;
        }
        double u = zi - lc;
        if (u > 0.0) {
            double aft = c_aft * (u < lp ? u : lp), daft = u < lp ? c_aft : 0.0;
            row[16] = aft;
            row[17] = zi * aft;
            row[18] = daft;
            row[19] = zi * daft;
        }
    }
}

static void fill_m(const int64_t *cells, const double *values, int64_t ncells, double *m) {
    memset(m, 0, sizeof(double) * ROWS * 6);
    for (int64_t k = 0; k < ncells; k++) m[cells[2 * k] * 6 + cells[2 * k + 1]] = values[k];
}

/* A4's frustum term f and its slope fp at one stage-2 row (fr: e0, e1, d0, d1, s0, s1, c, ckg). */
static void frustum_at(const double *fr, double u, double *f, double *fp) {
    double le = fr[0] + fr[1] * u, ld = fr[2] + fr[3] * u, side = fr[4] + fr[5] * u;
    double root = sqrt(le * le + ld * ld);
    *f = side * root;
    *fp = fr[5] * root + side * (fr[1] * le + fr[3] * ld) / root;
}

/* B^T W B (6 x 6, g6) and B^T W y (6, h6) at one beta: M from values at cells, P = Psi^T W Psi
 * (23 x 23), q = Psi^T W y, and the frustum term on the n2 stage-2 rows; of the first nc columns
 * of [B | dB/dz] only (3: B alone, what a fit without the contact shift reads; the rest zero).
 * Each entry is the same sum, in the same order, whatever nc. */
void normal_cols(const double *p, const double *q, const int64_t *cells, const double *values,
                 int64_t ncells, const double *psi2_w, const double *u2, const double *z2,
                 const double *w2, const double *wy2, int64_t n2, const double *fr, int nc,
                 double *g6, double *h6) {
    double m[ROWS * 6], pm[ROWS * 6], pe[ROWS * 6];
    fill_m(cells, values, ncells, m);
    /* P M over M's nonzero entries only, column by column, each sum in ascending row order: the
     * terms a dense product adds beyond these are exact zeros, so the sums are the dense ones to
     * the bit, for a quarter of the work */
    int nz[6], rows_nz[6][ROWS];
    double vals_nz[6][ROWS];
    for (int j = 0; j < nc; j++) {
        nz[j] = 0;
        for (int s = 0; s < ROWS; s++)
            if (m[s * 6 + j] != 0.0) {
                rows_nz[j][nz[j]] = s;
                vals_nz[j][nz[j]++] = m[s * 6 + j];
            }
    }
    memset(pm, 0, sizeof pm);
    for (int j = 0; j < nc; j++)
        for (int k = 0; k < nz[j]; k++) {
            /* the rows' sums are independent: innermost, they do not wait on each other */
            const double *ps = p + rows_nz[j][k], v = vals_nz[j][k];
            for (int r = 0; r < ROWS; r++) pm[r * 6 + j] += ps[r * ROWS] * v;
        }
    memset(g6, 0, sizeof(double) * 36);
    memset(h6, 0, sizeof(double) * 6);
    for (int r = 0; r < ROWS; r++)
        for (int i = 0; i < nc; i++) {
            double mri = m[r * 6 + i];
            if (mri == 0.0) continue;
            h6[i] += mri * q[r];
            for (int j = 0; j < nc; j++) g6[i * 6 + j] += mri * pm[r * 6 + j];
        }
    if (n2 == 0) return;
    static const int cols[4] = {1, 2, 4, 5};
    const int ncol = nc == 6 ? 4 : 2; /* the frustum's columns among the first nc */
    double c = fr[6], ckg = fr[7];
    memset(pe, 0, sizeof pe);
    double ee[36];
    memset(ee, 0, sizeof ee);
    for (int64_t i = 0; i < n2; i++) {
        double f, fp, zi = z2[i];
        frustum_at(fr, u2[i], &f, &fp);
        double e[6] = {0.0, c * f, ckg * zi * f, 0.0, c * fp, ckg * (zi * fp + f)};
        const double *prow = psi2_w + i * ROWS;
        for (int r = 0; r < ROWS; r++) {
            double a = prow[r];
            if (a == 0.0) continue;
            for (int k = 0; k < ncol; k++) pe[r * 6 + cols[k]] += a * e[cols[k]];
        }
        for (int k = 0; k < ncol; k++) {
            int ak = cols[k];
            h6[ak] += e[ak] * wy2[i];
            for (int l = 0; l < ncol; l++) ee[ak * 6 + cols[l]] += e[ak] * w2[i] * e[cols[l]];
        }
    }
    for (int r = 0; r < ROWS; r++)
        for (int i = 0; i < nc; i++) {
            double mri = m[r * 6 + i];
            if (mri == 0.0) continue;
            for (int k = 0; k < ncol; k++) {
                int j = cols[k];
                double v = mri * pe[r * 6 + j];
                g6[i * 6 + j] += v;
                g6[j * 6 + i] += v;
            }
        }
    for (int k = 0; k < 36; k++) g6[k] += ee[k];
}

void normal_step(const double *p, const double *q, const int64_t *cells, const double *values,
                 int64_t ncells, const double *psi2_w, const double *u2, const double *z2,
                 const double *w2, const double *wy2, int64_t n2, const double *fr, double *g6,
                 double *h6) {
    normal_cols(p, q, cells, values, ncells, psi2_w, u2, z2, w2, wy2, n2, fr, 6, g6, h6);
}

/* B x at every row (out, n) from Psi (n x 23), M, and the frustum term on rows i2 .. i2 + n2. */
void model_accel(const double *psi, int64_t n, const int64_t *cells, const double *values,
                 int64_t ncells, int64_t i2, const double *u2, const double *z2, int64_t n2,
                 const double *fr, const double *x, double *out) {
    double mx[ROWS];
    memset(mx, 0, sizeof mx);
    for (int64_t k = 0; k < ncells; k++) {
        int64_t col = cells[2 * k + 1];
        if (col < 3) mx[cells[2 * k]] += values[k] * x[col];
    }
    for (int64_t i = 0; i < n; i++) {
        const double *row = psi + i * ROWS;
        double acc = 0.0;
        for (int r = 0; r < ROWS; r++) acc += row[r] * mx[r];
        out[i] = acc;
    }
    for (int64_t i = 0; i < n2; i++) {
        double f, fp;
        frustum_at(fr, u2[i], &f, &fp);
        out[i2 + i] += fr[6] * f * x[1] + fr[7] * z2[i] * f * x[2];
    }
}

/* Lower Cholesky factor of the n x n a into low; 0 if a is not positive definite. */
static int cholesky(const double *a, int n, double *low) {
    memset(low, 0, sizeof(double) * (size_t)(n * n));
    for (int i = 0; i < n; i++)
        for (int j = 0; j <= i; j++) {
            double acc = a[i * n + j];
            for (int k = 0; k < j; k++) acc -= low[i * n + k] * low[j * n + k];
            if (i == j) {
                if (!(acc > 1e-14 * fabs(a[i * n + i]))) return 0;
                low[i * n + i] = sqrt(acc);
            } else {
                low[i * n + j] = acc / low[j * n + j];
            }
        }
    return 1;
}

static void back(const double *low, int n, const double *b, double *x) {
    double y[4];
    for (int i = 0; i < n; i++) {
        double acc = b[i];
        for (int k = 0; k < i; k++) acc -= low[i * n + k] * y[k];
        y[i] = acc / low[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double acc = y[i];
        for (int k = i + 1; k < n; k++) acc -= low[k * n + i] * x[k];
        x[i] = acc / low[i * n + i];
    }
}

/* The linear solve at one beta (see kernels.linear_step). Writes g (n x n), h (n), x4 (4),
 * cov (3 x 3) and out = (yy, chi2); returns the status: 1 inside, 2 projected, 0 a bound is met
 * (exact), -1 the unshifted system is not positive definite. */
int linear_step(const double *g6, const double *h6, double yy, double rho_f, const int64_t *idx4,
                int64_t n, int64_t n0, const double *lo, const double *hi, int64_t tj,
                double ratio, double offset, int exact, int want_cov, double *g, double *h,
                double *x4, double *cov, double *out) {
    double hl[6];
    for (int r = 0; r < 6; r++) hl[r] = h6[r];
    if (rho_f != 0.0) {
        yy = yy - 2.0 * rho_f * h6[0] + rho_f * rho_f * g6[0];
        for (int r = 0; r < 6; r++) hl[r] = h6[r] - rho_f * g6[r * 6];
    }
    memset(g, 0, sizeof(double) * (size_t)(n * n));
    memset(h, 0, sizeof(double) * (size_t)n);
    memset(x4, 0, sizeof(double) * 4);
    x4[0] = rho_f;
    for (int k = 0; k < 9; k++) cov[k] = NAN;
    out[0] = yy;
    out[1] = NAN;
    for (int a = 0; a < n0; a++) {
        h[a] = hl[idx4[a]];
        for (int b = 0; b < n0; b++) g[a * n + b] = g6[idx4[a] * 6 + idx4[b]];
    }
    double low[16];
    if (n > n0) {
        /* the shift column u = (dB/dz) x0 at the unshifted, unbounded solution x0 */
        double g0[16] = {0.0}, xs[4], x0[3] = {rho_f, 0.0, 0.0};
        for (int a = 0; a < n0; a++)
            for (int b = 0; b < n0; b++) g0[a * n0 + b] = g[a * n + b];
        if (!cholesky(g0, (int)n0, low)) return -1;
        back(low, (int)n0, h, xs);
        for (int a = 0; a < n0; a++) x0[idx4[a]] = xs[a];
        double guu = 0.0, hu = 0.0;
        for (int c = 0; c < 3; c++) {
            hu -= hl[3 + c] * x0[c];
            for (int d = 0; d < 3; d++) guu += x0[c] * g6[(3 + c) * 6 + 3 + d] * x0[d];
        }
        for (int a = 0; a < n0; a++) {
            double gu = 0.0;
            for (int c = 0; c < 3; c++) gu += g6[idx4[a] * 6 + 3 + c] * x0[c];
            g[a * n + n0] = -gu;
            g[n0 * n + a] = -gu;
        }
        g[n0 * n + n0] = guu;
        h[n0] = hu;
    }
    if (!cholesky(g, (int)n, low)) return 0;
    double xu[4];
    back(low, (int)n, h, xu);
    int inside = 1;
    for (int a = 0; a < n; a++)
        if (!(lo[a] <= xu[a] && xu[a] <= hi[a])) inside = 0;
    if (tj >= 0 && xu[tj] > ratio * xu[0] + offset) inside = 0;
    if (inside) {
        double chi2 = yy;
        for (int a = 0; a < n; a++) {
            chi2 -= xu[a] * h[a];
            x4[idx4[a]] = xu[a];
        }
        out[1] = chi2;
        if (want_cov) {
            for (int k = 0; k < 9; k++) cov[k] = 0.0;
            for (int b = 0; b < n; b++) {
                double e[4] = {0.0, 0.0, 0.0, 0.0}, col[4];
                e[b] = 1.0;
                back(low, (int)n, e, col);
                for (int a = 0; a < n; a++)
                    if (idx4[a] < 3 && idx4[b] < 3) cov[idx4[a] * 3 + idx4[b]] = col[a];
            }
        }
        return 1;
    }
    if (exact) return 0;
    /* a feasible point whose chi2 bounds the optimum's: enough to bracket a search */
    double xc[4];
    for (int a = 0; a < n; a++) xc[a] = fmin(fmax(xu[a], lo[a]), hi[a]);
    if (tj >= 0) xc[tj] = fmin(xc[tj], ratio * xc[0] + offset);
    double chi2 = yy;
    for (int a = 0; a < n; a++) {
        chi2 -= 2.0 * xc[a] * h[a];
        for (int b = 0; b < n; b++) chi2 += xc[a] * g[a * n + b] * xc[b];
        x4[idx4[a]] = xc[a];
    }
    out[1] = chi2;
    return 2;
}

/* M's 32 values at normal._M_CELLS, then the 8 constants of A4's frustum term, at beta
 * (normal.Coefficients.at of geometry.Constants.of, the same expressions in the same order) for
 * a probe given as pr = (theta rad, radius m, mass kg, mu, K0 g). */
void coefficients(const double *pr, double beta, double *out) {
    const double th = pr[0], rp = pr[1], mp = pr[2], fric = pr[3], kg = pr[4];
    const double pi = 3.141592653589793; /* math.pi */
    const double s = sin(th), c = cos(th), t = tan(th);
    const double q = sqrt(beta);
    const double lc = rp / t;
    const double k = (c / s) * (1.0 - q) / q;
    const double b1 = (pi * s * s / 3.0) * (1.0 / beta - (q - s * s) / (q * c * c));
    const double rmax = rp / q;
    const double z_c = (lc / (c * c)) * (1.0 - s * s / q);
    const double z3_depth = -z_c;
    const double v3a7 = (pi / 3.0) * (lc * (rmax * rmax + rmax * rp) + z3_depth * (rp * rp + rmax * rp));
    const double a3 = pi * rmax * sqrt(rmax * rmax + z_c * z_c);
    const double f3 = pi * rp * rp * (1.0 / beta - 1.0);
    const double ar = s * c / q, a3z = 1.0 - s * s / q, a4z = s * s / q;
    const double a1c = pi * ar * hypot(ar, a3z) + pi * (t + ar) * hypot(t - ar, a4z);
    /* geometry._stage2_polynomials */
    const double p3 = pi / 3.0;
    const double a0 = ar * lc, a1 = ar;
    const double g0 = a3z * lc, g1 = a3z;
    double c0 = a0 * a0, c1 = 2 * a0 * a1, c2 = a1 * a1;
    const double cone[4] = {g0 * c0, g0 * c1 + g1 * c0, g0 * c2 + g1 * c1, g1 * c2};
    const double e0 = lc - g0, e1 = (1.0 - 1.0 / q) - g1;
    c0 = a0 * a0 + rp * rp + a0 * rp;
    c1 = 2 * a0 * a1 + 2 * rp * k + a0 * k + a1 * rp;
    c2 = a1 * a1 + k * k + a1 * k;
    const double fr[4] = {e0 * c0, e0 * c1 + e1 * c0, e0 * c2 + e1 * c1, e1 * c2};
    const double h1 = (1.0 - q) / q;
    const double ring[4] = {0.0, h1 * 3 * rp * rp, h1 * 3 * rp * k, h1 * k * k};
    const double v0 = p3 * (cone[0] + fr[0] + ring[0]) - p3 * lc * rp * rp;
    const double v1 = p3 * (cone[1] + fr[1] + ring[1]);
    const double v2 = p3 * (cone[2] + fr[2] + ring[2]);
    const double v3 = p3 * (cone[3] + fr[3] + ring[3]);
    const double t1 = v1 + p3 * 3 * rp * rp - pi * rp * rp;
    const double t2 = v2 + p3 * 3 * rp * k;
    const double t3 = v3 + p3 * k * k;
    const double pc3 = v3, pc2 = v2, pc1 = v1, pc0 = v0; /* Constants.v2c */
    const double pf2 = 3 * t3, pf1 = 2 * t2, pf0 = t1;   /* Constants.f2c */
    /* normal.Coefficients.at */
    const double kk = sin(th) + fric * cos(th);
    const double mu = fric / mp;
    const double k0 = kk * s / mp;
    const double k1 = kk / mp;
    const double s1 = k1 * a1c, s3 = k1 * a3;
    const double s2c = k1 * pi * ar * hypot(ar, a3z);
    const double v[40] = {
        k0 * b1, k0 * pf0, k0 * pf1, k0 * pf2, k0 * pc0, k0 * pc1, k0 * pc2, k0 * pc3, k0 * f3,
        k0 * v3a7,
        k0 * b1, k0 * pf1, 2.0 * k0 * pf2, k0 * pc1, 2.0 * k0 * pc2, 3.0 * k0 * pc3,
        s1, s3, mu, kg * s1, kg * s3, kg * mu, 2.0 * s1, mu, 3.0 * kg * s1, kg * s3, kg * mu, kg * mu,
        s2c, kg * s2c, 2.0 * s2c, 3.0 * kg * s2c,
        rp - ar * lc, k - ar, lc * (1.0 - a3z), (1.0 - 1.0 / q) - a3z,
        rp + ar * lc, k + ar, pi * k1, pi * k1 * kg,
    };
    memcpy(out, v, sizeof v);
}

/* coefficients() at beta, then normal_step() with them: the normal equations at one trial beta
 * in one call; out = g6 (36), then h6 (6). */
void normal_beta(const double *pr, double beta, const double *p, const double *q,
                 const int64_t *cells, int64_t ncells, const double *psi2_w, const double *u2,
                 const double *z2, const double *w2, const double *wy2, int64_t n2, double *out) {
    normal_beta_cols(pr, beta, p, q, cells, ncells, psi2_w, u2, z2, w2, wy2, n2, 6, out);
}

/* normal_beta of the first nc columns only (normal_cols) */
void normal_beta_cols(const double *pr, double beta, const double *p, const double *q,
                      const int64_t *cells, int64_t ncells, const double *psi2_w, const double *u2,
                      const double *z2, const double *w2, const double *wy2, int64_t n2, int nc,
                      double *out) {
    double coef[40];
    coefficients(pr, beta, coef);
    normal_cols(p, q, cells, coef, ncells, psi2_w, u2, z2, w2, wy2, n2, coef + ncells, nc, out,
                out + 36);
}
