/* The coarse fit of one data set (inversion.coarse_fits) in one call: each law's bounded linear
 * solve on the bracketing grid of beta, then at the vertex of the parabola through the grid's best
 * point and its neighbours. The same steps, in the same order and arithmetic, as the Python path
 * (BetaProblem.normal and .solve, inversion._grid_parabola), which stays for whatever this leaves
 * to it. rho0 is free (the coarse fits'), no contact shift. */
#include <math.h>
#include <stdint.h>

#include "_kernels.h"

/* Python's max(c, 0.0): a NaN stays NaN */
static double floor0(double c) { return 0.0 > c ? 0.0 : c; }

/* One solve at beta of the normal equations in nb (g6 then h6; of B alone, normal_beta_cols: no
 * shift reads the rest) for one layout; 1 done, 0 the caller decides (the Python path). exact: as
 * BetaProblem.solve's, the exact one through exact_step; out = (chi2, x0, x1, x2). */
static int solve_at(const double *nb, double beta, double yy, const int64_t *idx, int64_t n,
                    const double *lo, const double *hi, int64_t tj, double tan_max,
                    double offset, int exact, double *out) {
    double g[16], h[4], x4[4], cov[9], st[2];
    /* the tie's ratio and offset as BetaProblem gives them (zeros without a tie, as solve_bounded) */
    const double ratio = tj >= 0 ? tan_max * (1 - beta) : 0.0;
    offset = tj >= 0 ? offset : 0.0;
    int ok;
    if (exact) { /* no hint: a coarse fit's first exact solve of its layout */
        int64_t ints[10];
        for (int k = 0; k < 10; k++) ints[k] = -1;
        const int st_e = exact_step(nb, nb + 36, yy, 0.0, idx, n, n, lo, hi, tj, ratio, offset,
                                    ints, g, h, x4, cov, st, ints + n + 1);
        ok = st_e == 1 || st_e == 3 || st_e == 4;
    } else {
        const int st_l = linear_step(nb, nb + 36, yy, 0.0, idx, n, n, lo, hi, tj, ratio, offset,
                                     0, 0, g, h, x4, cov, st);
        ok = st_l == 1 || st_l == 2;
    }
    if (!ok) return 0; /* not positive definite, or a singular face: the Python path decides */
    out[0] = floor0(st[1]);
    for (int k = 0; k < 3; k++) out[1 + k] = x4[k];
    return 1;
}

/* inversion._vertex_of: the vertex of the parabola through three points; 0 if it opens
 * downwards or is flat. */
static int vertex_of(const double *x, const double *y, double *v) {
    const double d01 = (y[1] - y[0]) / (x[1] - x[0]), d12 = (y[2] - y[1]) / (x[2] - x[1]);
    const double a = (d12 - d01) / (x[2] - x[0]);
    if (!(a > 0)) return 0;
    *v = 0.5 * (x[0] + x[1]) - d01 / (2.0 * a);
    return 1;
}

/* pr, p ... n2: the data's normal sums as normal_beta takes them; yy = y.W.y; grid: m betas
 * (m <= 16); per law l < nlaws (<= 2): its unknowns idx[4 l ..] (nidx[l] of them), bounds
 * lo, hi [4 l ..], the tie's unknown tj[l] (-1: none), X <= tan_max (1 - beta) rho_f + offset.
 * out[5 l ..] = (beta, chi2, rho_f, sigma_c, X) of law l's best; evals[0] = the normal equations
 * made. Returns 1, or 0 where a solve needs the Python path (nothing in out is then meant). */
int coarse_fit(const double *pr, const double *p, const double *q, const int64_t *cells,
               int64_t ncells, const double *psi2_w, const double *u2, const double *z2,
               const double *w2, const double *wy2, int64_t n2, double yy, const double *grid,
               int64_t m, int64_t nlaws, const int64_t *idx, const int64_t *nidx,
               const double *lo, const double *hi, const int64_t *tj, double tan_max,
               double offset, double *out, int64_t *evals) {
    double nb[42], fits[2][16][4];
    if (m > 16 || nlaws > 2) return 0;
    int64_t made = 0;
    for (int i = 0; i < m; i++) {
        normal_beta_cols(pr, grid[i], p, q, cells, ncells, psi2_w, u2, z2, w2, wy2, n2, 3, nb);
        made++;
        for (int l = 0; l < nlaws; l++)
            if (!solve_at(nb, grid[i], yy, idx + 4 * l, nidx[l], lo + 4 * l, hi + 4 * l, tj[l],
                          tan_max, offset, 0, fits[l][i]))
                return 0;
    }
    for (int l = 0; l < nlaws; l++) {
        int j = 0; /* np.argmin: the first minimum, or the first NaN */
        for (int i = 0; i < m; i++) {
            if (isnan(fits[l][i][0])) { j = i; break; }
            if (fits[l][i][0] < fits[l][j][0]) j = i;
        }
        const double *best = fits[l][j];
        double bb = grid[j], vf[4];
        if (0 < j && j < m - 1) {
            double x[3], y[3], v;
            for (int k = 0; k < 3; k++) {
                x[k] = log(grid[j - 1 + k]);
                y[k] = fits[l][j - 1 + k][0];
            }
            if (vertex_of(x, y, &v)) {
                double lb = x[0] > v ? x[0] : v; /* min(max(v, x0), x2) */
                lb = x[2] < lb ? x[2] : lb;
                const double beta = exp(lb);
                normal_beta_cols(pr, beta, p, q, cells, ncells, psi2_w, u2, z2, w2, wy2, n2, 3, nb);
                made++;
                if (!solve_at(nb, beta, yy, idx + 4 * l, nidx[l], lo + 4 * l, hi + 4 * l, tj[l],
                              tan_max, offset, 1, vf))
                    return 0;
                if (vf[0] < best[0]) {
                    best = vf;
                    bb = beta;
                }
            }
        }
        out[5 * l] = bb;
        for (int k = 0; k < 4; k++) out[5 * l + 1 + k] = best[k];
    }
    evals[0] = made;
    return 1;
}

/* Running sums for the normal sums of any leading or trailing run of a data set's n rows: row i
 * of head holds, over rows 0 .. i-1, P = Psi^T W Psi (23 x 23), q = Psi^T W y (23) and y.W.y;
 * row i of tail the same over rows i .. n-1. Both (n + 1) x RUN_ROW; psi_w is Psi W, wy W y. */
#define RUN_ROW (23 * 23 + 23 + 1)
void run_sums(const double *psi, const double *psi_w, const double *y, const double *wy,
              int64_t n, double *head, double *tail) {
    for (int k = 0; k < RUN_ROW; k++) head[k] = tail[n * RUN_ROW + k] = 0.0;
    for (int pass = 0; pass < 2; pass++)
        for (int64_t s = 0; s < n; s++) {
            const int64_t i = pass ? n - 1 - s : s; /* head: forward; tail: backward */
            const double *a = psi + i * 23, *b = psi_w + i * 23;
            const double *prev = pass ? tail + (i + 1) * RUN_ROW : head + i * RUN_ROW;
            double *next = pass ? tail + i * RUN_ROW : head + (i + 1) * RUN_ROW;
            for (int r = 0; r < 23; r++)
                for (int c = 0; c < 23; c++) next[r * 23 + c] = prev[r * 23 + c] + a[r] * b[c];
            for (int r = 0; r < 23; r++) next[529 + r] = prev[529 + r] + b[r] * y[i];
            next[552] = prev[552] + wy[i] * y[i];
        }
}

/* The coarse fits of k runs of one data set's rows (the layers of the two-layer scan's trial
 * interfaces), each a head (starts[r] = 0) or a tail (stops[r] = n), and the law each layer
 * takes (layers._best_law): laws 0 (frictional) and 1 (cohesive), the frictional one where its
 * chi2 is finite and the cohesive fit is weaker than softest_pa, else the least finite chi2.
 * head, tail: run_sums; the data's stage-2 rows are s2a .. s2b - 1 (their psi2_w, u2, z2, w2,
 * wy2); the rest as coarse_fit's. out[6 r ..] = (law or -1, beta, chi2, rho_f, sigma_c, X);
 * ok[r] = 1, or 0 where the run needs the Python path. */
void coarse_runs(const double *pr, const double *head, const double *tail, int64_t n,
                 const int64_t *cells, int64_t ncells, const double *psi2_w, const double *u2,
                 const double *z2, const double *w2, const double *wy2, int64_t s2a, int64_t s2b,
                 const double *grid, int64_t m, const int64_t *idx, const int64_t *nidx,
                 const double *lo, const double *hi, const int64_t *tj, double tan_max,
                 double offset, double softest_pa, const int64_t *starts, const int64_t *stops,
                 int64_t k, double *out, int64_t *ok) {
    for (int64_t r = 0; r < k; r++) {
        const int64_t a = starts[r], b = stops[r];
        double *o = out + 6 * r;
        ok[r] = 0;
        if (!(0 <= a && a < b && b <= n) || (a != 0 && b != n)) continue;
        const double *row = a == 0 ? head + b * RUN_ROW : tail + a * RUN_ROW;
        const int64_t a2 = a > s2a ? a : s2a, b2 = b < s2b ? b : s2b;
        const int64_t i0 = a2 - s2a, n2 = b2 > a2 ? b2 - a2 : 0;
        double fits[10];
        int64_t evals;
        if (!coarse_fit(pr, row, row + 529, cells, ncells, psi2_w + i0 * 23, u2 + i0, z2 + i0,
                        w2 + i0, wy2 + i0, n2, row[552], grid, m, 2, idx, nidx, lo, hi, tj,
                        tan_max, offset, fits, &evals))
            continue;
        const double *fric = fits, *coh = fits + 5;
        int law = -1;
        if (isfinite(fric[1]) && coh[3] < softest_pa) law = 0;
        else if (isfinite(fric[1]) && (!isfinite(coh[1]) || !(coh[1] < fric[1]))) law = 0;
        else if (isfinite(coh[1])) law = 1;
        o[0] = law;
        if (law >= 0)
            for (int c = 0; c < 5; c++) o[1 + c] = fits[5 * law + c];
        ok[r] = 1;
    }
}
