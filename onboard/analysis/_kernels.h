/* Declarations shared by the kernels' C sources (_kernels.c, _faces.c, _onset.c, _step.c,
 * _coarse.c); see kernels.py. */
#ifndef SOILPROBE_KERNELS_H
#define SOILPROBE_KERNELS_H
#include <stdint.h>

void normal_beta(const double *pr, double beta, const double *p, const double *q,
                 const int64_t *cells, int64_t ncells, const double *psi2_w, const double *u2,
                 const double *z2, const double *w2, const double *wy2, int64_t n2, double *out);
void normal_beta_cols(const double *pr, double beta, const double *p, const double *q,
                      const int64_t *cells, int64_t ncells, const double *psi2_w, const double *u2,
                      const double *z2, const double *w2, const double *wy2, int64_t n2, int nc,
                      double *out);
int linear_step(const double *g6, const double *h6, double yy, double rho_f, const int64_t *idx4,
                int64_t n, int64_t n0, const double *lo, const double *hi, int64_t tj,
                double ratio, double offset, int exact, int want_cov, double *g, double *h,
                double *x4, double *cov, double *out);
int exact_step(const double *g6, const double *h6, double yy, double rho_f, const int64_t *idx4,
               int64_t n, int64_t n0, const double *lo, const double *hi, int64_t tj,
               double ratio, double offset, const int64_t *hint, double *g, double *h,
               double *x4, double *cov, double *out, int64_t *face);
int bounded_solve(const double *g, const double *h, double yy, const double *lo, const double *hi,
                  int64_t n, int64_t tj, double ratio, double offset, const int64_t *hint,
                  double *x, double *chi2, int64_t *face);

#endif
