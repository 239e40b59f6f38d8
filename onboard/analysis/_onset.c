/* The onset fit's costs over a grid of trial contacts in C (onboard.analysis.onset through
 * kernels.onset_costs): one of the kernels' sources, see _kernels.c. */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "_kernels.h"

/* The onset fit's least-squares cost for each of m trial contacts tcs (onboard.analysis.onset):
 * tau = max(tt - t_c, 0) / scale; free: a = alpha tau^2 + gamma tau^3 + delta tau^4 (any sign);
 * signed: alpha, gamma >= 0, no quartic (the two-column NNLS optimum). out[k] is the residual sum
 * of squares; NaN where the free system is singular (the caller solves those trials itself). */
static double onset_rss(const double *tt, const double *yy, int64_t n, double tc, double scale,
                        const double *c, int k) {
    double rss = 0.0;
    for (int64_t i = 0; i < n; i++) {
        double tau = tt[i] - tc;
        tau = tau > 0.0 ? tau / scale : 0.0;
        double t2 = tau * tau, model = c[0] * t2 + c[1] * t2 * tau;
        if (k > 2) model += c[2] * t2 * t2;
        double r = yy[i] - model;
        rss += r * r;
    }
    return rss;
}

void onset_costs(const double *tt, const double *yy, int64_t n, double scale, const double *tcs,
                 int64_t m, int free_fit, double *out) {
    for (int64_t j = 0; j < m; j++) {
        double g[9] = {0.0}, r[3] = {0.0};
        for (int64_t i = 0; i < n; i++) {
            double tau = tt[i] - tcs[j];
            tau = tau > 0.0 ? tau / scale : 0.0;
            double b[3] = {tau * tau, tau * tau * tau, tau * tau * tau * tau};
            for (int a = 0; a < 3; a++) {
                r[a] += b[a] * yy[i];
                for (int c = 0; c < 3; c++) g[a * 3 + c] += b[a] * b[c];
            }
        }
        if (free_fit) {
            /* Gaussian elimination with partial pivoting, as LAPACK's gesv */
            double a[12];
            for (int row = 0; row < 3; row++) {
                for (int c = 0; c < 3; c++) a[row * 4 + c] = g[row * 3 + c];
                a[row * 4 + 3] = r[row];
            }
            int singular = 0;
            for (int c = 0; c < 3 && !singular; c++) {
                int p = c;
                for (int row = c + 1; row < 3; row++)
                    if (fabs(a[row * 4 + c]) > fabs(a[p * 4 + c])) p = row;
                if (a[p * 4 + c] == 0.0) { singular = 1; break; }
                if (p != c)
                    for (int k = 0; k < 4; k++) {
                        double t = a[c * 4 + k]; a[c * 4 + k] = a[p * 4 + k]; a[p * 4 + k] = t;
                    }
                for (int row = c + 1; row < 3; row++) {
                    double f = a[row * 4 + c] / a[c * 4 + c];
                    for (int k = c; k < 4; k++) a[row * 4 + k] -= f * a[c * 4 + k];
                }
            }
            if (singular) { out[j] = NAN; continue; }
            double coef[3];
            for (int row = 2; row >= 0; row--) {
                double acc = a[row * 4 + 3];
                for (int k = row + 1; k < 3; k++) acc -= a[row * 4 + k] * coef[k];
                coef[row] = acc / a[row * 4 + row];
            }
            out[j] = onset_rss(tt, yy, n, tcs[j], scale, coef, 3);
            continue;
        }
        double g00 = g[0], g01 = g[1], g10 = g[3], g11 = g[4];
        double det = g00 * g11 - g01 * g10;
        double best = INFINITY;
        double both[3] = {(g11 * r[0] - g01 * r[1]) / det, (g00 * r[1] - g10 * r[0]) / det, 0.0};
        if (both[0] >= 0.0 && both[1] >= 0.0 && isfinite(both[0]) && isfinite(both[1]))
            best = onset_rss(tt, yy, n, tcs[j], scale, both, 2);
        double one[3] = {g00 != 0.0 ? fmax(r[0] / g00, 0.0) : 0.0, 0.0, 0.0};
        double two[3] = {0.0, g11 != 0.0 ? fmax(r[1] / g11, 0.0) : 0.0, 0.0};
        if (!isfinite(one[0])) one[0] = 0.0;
        if (!isfinite(two[1])) two[1] = 0.0;
        double c1 = onset_rss(tt, yy, n, tcs[j], scale, one, 2);
        double c2 = onset_rss(tt, yy, n, tcs[j], scale, two, 2);
        if (c1 < best) best = c1;
        if (c2 < best) best = c2;
        out[j] = best;
    }
}
