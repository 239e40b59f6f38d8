/* The exact linear solve at one beta (BetaProblem.solve without the covariance) in one call: the
 * linear step, and where it meets a bound the face solver on the cut system, with the face the
 * last solve of this layout ended on tried first. The same arithmetic as the two calls the Python
 * path makes (kernels.linear_step, then linsolve.solve_bounded's compiled search). */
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
