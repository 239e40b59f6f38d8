/* The exact bounded solve of the linear soil parameters in C (linsolve.solve_bounded's steps,
 * through kernels.bounded_solve): each face of the box and of the phi tie by Gaussian
 * elimination. One of the kernels' sources, see _kernels.c. */
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "_kernels.h"

/* Gaussian elimination with partial pivoting of the n x (n + 1) augmented matrix m (row-major),
 * the steps of linsolve._gauss in the same order; 0 if a pivot is under 1e-300 (singular). */
static int gauss(double *m, int n, double *x) {
    const int w = n + 1;
    for (int c = 0; c < n; c++) {
        int p = c;
        double best = fabs(m[c * w + c]);
        for (int r = c + 1; r < n; r++)
            if (fabs(m[r * w + c]) > best) {
                best = fabs(m[r * w + c]);
                p = r;
            }
        if (best < 1e-300) return 0;
        if (p != c)
            for (int k = 0; k < w; k++) {
                double t = m[c * w + k];
                m[c * w + k] = m[p * w + k];
                m[p * w + k] = t;
            }
        double piv = m[c * w + c];
        for (int r = c + 1; r < n; r++) {
            double f = m[r * w + c] / piv;
            if (f != 0.0)
                for (int k = c; k < w; k++) m[r * w + k] -= f * m[c * w + k];
        }
    }
    for (int r = n - 1; r >= 0; r--) {
        double acc = 0.0;
        for (int k = r + 1; k < n; k++) acc += m[r * w + k] * x[k];
        x[r] = (m[r * w + n] - acc) / m[r * w + r];
    }
    return 1;
}

/* The face's system (linsolve._on_face): stationarity rows of g, h; a held unknown's row fixes
 * it at its bound; an active tie x[tj] = ratio x[0] + offset replaces x[tj]'s row and adds it,
 * times ratio, to x[0]'s. 0 if the face holds an unknown at an infinite bound. */
static int face_system(const double *g, const double *h, const double *lo, const double *hi,
                       int n, const int64_t *state, int tie_on, int64_t tj, double ratio,
                       double offset, double *m) {
    const int w = n + 1;
    for (int r = 0; r < n; r++) {
        for (int c = 0; c < n; c++) m[r * w + c] = g[r * n + c];
        m[r * w + n] = h[r];
    }
    if (tie_on && !state[0]) {
        for (int c = 0; c < n; c++) m[c] = m[c] + ratio * m[tj * w + c];
        m[n] += ratio * m[tj * w + n];
    }
    for (int k = 0; k < n; k++)
        if (state[k]) {
            double b = state[k] == 1 ? lo[k] : hi[k];
            if (!isfinite(b)) return 0;
            for (int c = 0; c < n; c++) m[k * w + c] = c == k ? 1.0 : 0.0;
            m[k * w + n] = b;
        }
    if (tie_on) {
        for (int c = 0; c < n; c++) m[tj * w + c] = 0.0;
        m[tj * w + tj] = 1.0;
        m[tj * w + 0] = -ratio;
        m[tj * w + n] = offset;
    }
    return 1;
}

static int feasible(const double *x, const double *lo, const double *hi, int n, int64_t tj,
                    double ratio, double offset) {
    for (int k = 0; k < n; k++)
        if (x[k] < lo[k] - 1e-9 * (1 + fabs(lo[k])) || x[k] > hi[k] + 1e-9 * (1 + fabs(hi[k])))
            return 0;
    if (tj >= 0 && x[tj] > (ratio * x[0] + offset) * (1 + 1e-9) + 1e-12) return 0;
    return 1;
}

/* The minimiser on one face if it is the optimum (feasible, and the KKT conditions hold: every
 * held bound and the tie pushed against, never pulled), as linsolve._on_face decides; its chi2 in
 * *chi2. 0 if it is not. */
static int on_face(const double *g, const double *h, double yy, const double *lo, const double *hi,
                   int n, int64_t tj, double ratio, double offset, const int64_t *state,
                   int tie_on, double *x, double *chi2) {
    double m[20];
    if (tie_on && (tj < 0 || state[tj])) return 0;
    if (!face_system(g, h, lo, hi, n, state, tie_on, tj, ratio, offset, m)) return 0;
    if (!gauss(m, n, x)) return 0;
    for (int k = 0; k < n; k++) /* a held unknown is its bound, not a rounding off it */
        if (state[k]) x[k] = state[k] == 1 ? lo[k] : hi[k];
    if (!feasible(x, lo, hi, n, tj, ratio, offset)) return 0;
    double gx[4], eff[4], big = 0.0;
    for (int r = 0; r < n; r++) {
        double acc = 0.0, mag = 0.0;
        for (int c = 0; c < n; c++) acc += g[r * n + c] * x[c];
        for (int c = 0; c < n; c++) mag += fabs(g[r * n + c] * x[c]);
        mag += fabs(h[r]);
        if (r == 0 || mag > big) big = mag;
        gx[r] = acc;
        eff[r] = acc - h[r];
    }
    double scale = 1e-9 * (1.0 + big);
    if (tie_on) {
        double lam = -eff[tj];
        if (lam < -scale) return 0;
        eff[tj] = 0.0;
        eff[0] -= ratio * lam;
    }
    for (int k = 0; k < n; k++)
        if ((state[k] == 1 && eff[k] < -scale) || (state[k] == 2 && eff[k] > scale)) return 0;
    double xh = 0.0, xg = 0.0;
    for (int k = 0; k < n; k++) xh += x[k] * h[k];
    for (int k = 0; k < n; k++) xg += x[k] * gx[k];
    *chi2 = yy - 2.0 * xh + xg;
    return 1;
}

/* min yy - 2 x.h + x.G.x over n <= 4 unknowns within lo..hi and, if tj >= 0, the tie
 * x[tj] <= ratio x[0] + offset (linsolve.solve_bounded, exact): the face ``hint`` (n states, then
 * the tie's flag; a state of -1: none) first, then the face the unconstrained minimiser violates,
 * then the lowest feasible minimiser over every face. Writes x (n), chi2 and the face (n + 1) and
 * returns 1 (a face by its KKT conditions), 2 (the lowest feasible face), 3 (the unconstrained
 * minimum is feasible: no face), 0 (no feasible face: x the box point nearest zero, no face) or -1
 * (a face was singular: the caller decides, as linsolve does). */
int bounded_solve(const double *g, const double *h, double yy, const double *lo, const double *hi,
                  int64_t n, int64_t tj, double ratio, double offset, const int64_t *hint,
                  double *x, double *chi2, int64_t *face) {
    const int nn = (int)n;
    double m[20], xu[4];
    int have_xu = face_system(g, h, lo, hi, nn, (const int64_t[4]){0, 0, 0, 0}, 0, tj, ratio,
                              offset, m) && gauss(m, nn, xu);
    if (have_xu) {
        int inside = 1;
        for (int k = 0; k < nn; k++)
            if (!(xu[k] >= lo[k] && xu[k] <= hi[k])) inside = 0;
        if (tj >= 0 && !(xu[tj] <= ratio * xu[0] + offset)) inside = 0;
        if (inside) {
            double xh = 0.0;
            for (int k = 0; k < nn; k++) {
                x[k] = xu[k];
                xh += xu[k] * h[k];
            }
            *chi2 = yy - xh;
            return 3;
        }
    }
    if (hint[0] >= 0 && on_face(g, h, yy, lo, hi, nn, tj, ratio, offset, hint, (int)hint[nn], x,
                                chi2)) {
        for (int k = 0; k <= nn; k++) face[k] = hint[k];
        return 1;
    }
    if (have_xu) {
        int64_t st[5];
        for (int k = 0; k < nn; k++) st[k] = xu[k] < lo[k] ? 1 : xu[k] > hi[k] ? 2 : 0;
        st[nn] = tj >= 0 && xu[tj] > ratio * xu[0] + offset;
        if (on_face(g, h, yy, lo, hi, nn, tj, ratio, offset, st, (int)st[nn], x, chi2)) {
            for (int k = 0; k <= nn; k++) face[k] = st[k];
            return 1;
        }
    }
    /* every face, in itertools.product's order (the first unknown slowest); its tie off, then on */
    int choices[4][3], nch[4], total = 1;
    for (int k = 0; k < nn; k++) {
        nch[k] = 0;
        choices[k][nch[k]++] = 0;
        if (isfinite(lo[k])) choices[k][nch[k]++] = 1;
        if (isfinite(hi[k])) choices[k][nch[k]++] = 2;
        total *= nch[k];
    }
    double best = INFINITY, xf[4];
    int found = 0;
    for (int code = 0; code < total; code++) {
        int64_t st[4];
        for (int k = nn - 1, rest = code; k >= 0; k--) {
            st[k] = choices[k][rest % nch[k]];
            rest /= nch[k];
        }
        for (int on = 0; on < (tj >= 0 && st[tj] == 0 ? 2 : 1); on++) {
            face_system(g, h, lo, hi, nn, st, on, tj, ratio, offset, m);
            if (!gauss(m, nn, xf)) return -1;
            /* a held unknown is its bound (elimination may leave it a rounding off: a sigma_c
             * of -3e-14 Pa, where linsolve's stacked LU solve gives 0) */
            for (int kk = 0; kk < nn; kk++)
                if (st[kk]) xf[kk] = st[kk] == 1 ? lo[kk] : hi[kk];
            if (!feasible(xf, lo, hi, nn, tj, ratio, offset)) continue;
            double c2 = yy, xh = 0.0, xgx = 0.0;
            for (int a = 0; a < nn; a++) {
                xh += xf[a] * h[a];
                for (int b = 0; b < nn; b++) xgx += xf[a] * g[a * nn + b] * xf[b];
            }
            c2 = yy - 2.0 * xh + xgx;
            if (c2 < best) {
                best = c2;
                found = 1;
                for (int k = 0; k < nn; k++) {
                    x[k] = xf[k];
                    face[k] = st[k];
                }
                face[nn] = on;
            }
        }
    }
    if (found) {
        *chi2 = best;
        return 2;
    }
    double xh = 0.0, xgx = 0.0;
    for (int k = 0; k < nn; k++) x[k] = fmin(fmax(0.0, lo[k]), hi[k]);
    for (int a = 0; a < nn; a++) {
        xh += x[a] * h[a];
        for (int b = 0; b < nn; b++) xgx += x[a] * g[a * nn + b] * x[b];
    }
    *chi2 = yy - 2.0 * xh + xgx;
    return 0;
}
