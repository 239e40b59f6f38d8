/* The exact linear solve at one beta (BetaProblem.solve without the covariance) in one call: the
 * linear step, and where it meets a bound the face solver on the cut system, with the face the
 * last solve of this layout ended on tried first. The same arithmetic as the two calls the Python
 * path makes (kernels.linear_step, then linsolve.solve_bounded's compiled search). And a search's
 * trial beta whole: its normal equations, then that solve (beta_step). */
#include <stdint.h>

#include "_kernels.h"

/* Arguments as linear_step's (exact, no covariance); hint: the face to try first (n states then
 * the tie's flag; -1: none); face: where the face found is written (n + 1). Writes x4 and
 * out = (yy, chi2) and returns 1 (inside), 3 (on a face: face written), 4 (the face solver found
 * no face, or the unconstrained minimum after all: face not written), or what linear_step
 * returned where the caller must decide (0: a singular face; -1: the unshifted system). */
int exact_step(const double *g6, const double *h6, double yy, double rho_f, const int64_t *idx4,
               int64_t n, int64_t n0, const double *lo, const double *hi, int64_t tj,
               double ratio, double offset, const int64_t *hint, double *g, double *h,
               double *x4, double *cov, double *out, int64_t *face) {
    int status = linear_step(g6, h6, yy, rho_f, idx4, n, n0, lo, hi, tj, ratio, offset, 1, 0, g,
                             h, x4, cov, out);
    if (status != 0) return status;
    double x[4], chi2;
    int st = bounded_solve(g, h, out[0], lo, hi, n, tj, tj >= 0 ? ratio : 0.0,
                           tj >= 0 ? offset : 0.0, hint, x, &chi2, face);
    if (st < 0) return 0;
    for (int a = 0; a < 4; a++) x4[a] = 0.0;
    x4[0] = rho_f;
    for (int a = 0; a < n; a++) x4[idx4[a]] = x[a];
    out[1] = chi2;
    return st == 1 || st == 2 ? 3 : 4;
}

/* One trial beta of a search in one call (BetaProblem.fit_at): normal_beta's g6 and h6 into
 * buf[0:42], then on them exact_step (mode 0) or linear_step, exact, with the covariance
 * (mode 1). After the 42, buf is laid out as kernels.step_buffer lays out a step's outputs
 * (g n x n, h n, x4 4, cov 9, (yy, chi2)); ints holds the hint (n + 1), then the face found
 * (n + 1). Returns what the step returned. The arithmetic is the two calls' (normal_beta, then
 * the step): the same to the bit. */
int beta_step(const double *pr, double beta, const double *p, const double *q,
              const int64_t *cells, int64_t ncells, const double *psi2_w, const double *u2,
              const double *z2, const double *w2, const double *wy2, int64_t n2, double yy,
              double rho_f, const int64_t *idx4, int64_t n, int64_t n0, const double *lo,
              const double *hi, int64_t tj, double ratio, double offset, int mode,
              int64_t *ints, double *buf) {
    double *nb = buf, *g = buf + 42, *h = g + n * n, *x4 = h + n, *cov = x4 + 4, *out = cov + 9;
    normal_beta(pr, beta, p, q, cells, ncells, psi2_w, u2, z2, w2, wy2, n2, nb);
    if (mode == 1)
        return linear_step(nb, nb + 36, yy, rho_f, idx4, n, n0, lo, hi, tj, ratio, offset, 1, 1,
                           g, h, x4, cov, out);
    return exact_step(nb, nb + 36, yy, rho_f, idx4, n, n0, lo, hi, tj, ratio, offset, ints, g, h,
                      x4, cov, out, ints + n + 1);
}
