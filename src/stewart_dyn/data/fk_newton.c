/* Newton forward kinematics of a 6-UPS platform (stewart_dyn.fk_native).
 *
 * Appended to the CasADi-generated stewart_fk_eval(q, geometry) -> (l, J): the leg lengths
 * l_j = |p + R b_j - a_j| (m) and their Jacobian J = dl/dq (6 x 6, column-major) of the pose
 * q = [x, y, z, alpha, beta, gamma] (m, rad). The same rules as the Python
 * stewart_dyn.kinematics.forward_kinematics:
 *   a leg length outside its stroke (1e-12 m slack)     -> STEWART_FK_WORKSPACE,
 *   cond_2 J = s_max / s_min > singular_condition at an
 *   iterate, or an exactly singular LU pivot            -> STEWART_FK_SINGULAR,
 *   (the SVD runs at the start and where the Weyl bounds |s_i(J) - s_i(J_prev)| <=
 *   |J - J_prev|_F carried from the last SVD do not certify
 *   cond_2 J <= STEWART_FK_CERTIFY x singular_condition, as in the Python solver)
 *   no max_j |l_j(q) - l*_j| < tol in max_iterations    -> STEWART_FK_NOT_CONVERGED,
 *   a non-finite Jacobian (a diverging iterate)         -> STEWART_FK_DIVERGED.
 * Reentrant: all work arrays are on the stack (sizes from the generator, STEWART_FK_SZ_*).
 */
#include <math.h>
#include <string.h>
#include "stewart_fk.h"

/* Leg lengths l (6) and Jacobian J (36, column-major) at the pose q. */
static int stewart_fk_legs(const double* q, const double* geometry, double* l, double* J) {
  const casadi_real* arg[STEWART_FK_SZ_ARG + 1];
  casadi_real* res[STEWART_FK_SZ_RES + 1];
  casadi_int iw[STEWART_FK_SZ_IW + 1];
  casadi_real w[STEWART_FK_SZ_W + 1];
  arg[0] = q;
  arg[1] = geometry;
  res[0] = l;
  res[1] = J;
  return stewart_fk_eval(arg, res, iw, w, 0);
}

/* s = {s_max, s_min} of the 6 x 6 column-major J: one-sided Jacobi (Hestenes)
 * orthogonalises the columns by plane rotations; the singular values are then the
 * column norms. */
static void stewart_fk_singular_range(const double* J, double* range) {
  double A[36], smax = 0.0, smin = INFINITY;
  int sweep, p, r, i, rotated = 1;
  memcpy(A, J, sizeof A);
  for (sweep = 0; sweep < 60 && rotated; ++sweep) {
    rotated = 0;
    for (p = 0; p < 5; ++p) {
      for (r = p + 1; r < 6; ++r) {
        double alpha = 0.0, beta = 0.0, gamma = 0.0, zeta, t, c, s;
        for (i = 0; i < 6; ++i) {
          alpha += A[i + 6 * p] * A[i + 6 * p];
          beta += A[i + 6 * r] * A[i + 6 * r];
          gamma += A[i + 6 * p] * A[i + 6 * r];
        }
        if (!(fabs(gamma) > 1e-15 * sqrt(alpha * beta))) continue;
        rotated = 1;
        zeta = (beta - alpha) / (2.0 * gamma);
        t = copysign(1.0, zeta) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
        c = 1.0 / sqrt(1.0 + t * t);
        s = c * t;
        for (i = 0; i < 6; ++i) {
          double ap = A[i + 6 * p], ar = A[i + 6 * r];
          A[i + 6 * p] = c * ap - s * ar;
          A[i + 6 * r] = s * ap + c * ar;
        }
      }
    }
  }
  for (p = 0; p < 6; ++p) {
    double n = 0.0;
    for (i = 0; i < 6; ++i) n += A[i + 6 * p] * A[i + 6 * p];
    n = sqrt(n);
    if (n > smax) smax = n;
    if (n < smin) smin = n;
  }
  range[0] = smax;
  range[1] = smin;
}

double stewart_fk_condition(const double* J) {
  double range[2];
  stewart_fk_singular_range(J, range);
  return range[0] / range[1];
}

/* Whether the iterate's J is singular: cond_2 J > cond_max, decided by the Weyl bounds
 * (bounds = {upper bound of s_max, lower bound of s_min} of J_prev, updated) or an SVD. */
static int stewart_fk_singular(const double* J, const double* J_prev, int first,
                               double* bounds, double cond_max, double* cond) {
  int k;
  if (!first) {
    double step = 0.0;
    for (k = 0; k < 36; ++k) step += (J[k] - J_prev[k]) * (J[k] - J_prev[k]);
    step = sqrt(step);
    bounds[0] += step;
    bounds[1] -= step;
    if (bounds[0] <= STEWART_FK_CERTIFY * cond_max * bounds[1]) return 0;
  }
  stewart_fk_singular_range(J, bounds);
  *cond = bounds[0] / bounds[1];
  return *cond > cond_max;
}

/* x = J^{-1} b by LU with partial pivoting (J column-major, overwritten); 1 if a pivot is 0. */
static int stewart_fk_lu_solve(double* J, const double* b, double* x) {
  int k, i, c, piv;
  memcpy(x, b, 6 * sizeof(double));
  for (k = 0; k < 6; ++k) {
    piv = k;
    for (i = k + 1; i < 6; ++i)
      if (fabs(J[i + 6 * k]) > fabs(J[piv + 6 * k])) piv = i;
    if (J[piv + 6 * k] == 0.0) return 1;
    if (piv != k) {
      double t;
      for (c = 0; c < 6; ++c) {
        t = J[k + 6 * c]; J[k + 6 * c] = J[piv + 6 * c]; J[piv + 6 * c] = t;
      }
      t = x[k]; x[k] = x[piv]; x[piv] = t;
    }
    for (i = k + 1; i < 6; ++i) {
      double m = J[i + 6 * k] / J[k + 6 * k];
      for (c = k + 1; c < 6; ++c) J[i + 6 * c] -= m * J[k + 6 * c];
      x[i] -= m * x[k];
    }
  }
  for (k = 5; k >= 0; --k) {
    for (c = k + 1; c < 6; ++c) x[k] -= J[k + 6 * c] * x[c];
    x[k] /= J[k + 6 * k];
  }
  return 0;
}

int stewart_fk_solve(const double* geometry, const double* l, const double* q0,
                     const double* options, double* q, double* info) {
  const double tol = options[0], cond_max = options[2];
  const long max_iterations = (long)options[1];
  double lq[6], J[36], J_prev[36], bounds[2], res[6], step[6];
  long it;
  int j;
  info[0] = 0.0; info[1] = NAN; info[2] = NAN;
  for (j = 0; j < 6; ++j) {
    const double lo = geometry[STEWART_FK_STROKE + 2 * j], hi = geometry[STEWART_FK_STROKE + 2 * j + 1];
    if (!(l[j] >= lo - 1e-12 && l[j] <= hi + 1e-12)) {
      info[2] = j;
      return STEWART_FK_WORKSPACE;
    }
  }
  memcpy(q, q0, 6 * sizeof(double));
  for (it = 0;; ++it) {
    double worst = 0.0;
    if (stewart_fk_legs(q, geometry, lq, J)) return STEWART_FK_DIVERGED;
    for (j = 0; j < 6; ++j) {
      res[j] = lq[j] - l[j];
      if (!(fabs(res[j]) <= worst)) worst = fabs(res[j]);   /* NaN propagates */
    }
    info[0] = (double)it;
    info[1] = worst;
    if (worst < tol) return STEWART_FK_OK;
    if (it >= max_iterations) return STEWART_FK_NOT_CONVERGED;
    for (j = 0; j < 36; ++j)
      if (!isfinite(J[j])) return STEWART_FK_DIVERGED;
    if (stewart_fk_singular(J, J_prev, it == 0, bounds, cond_max, &info[2]))
      return STEWART_FK_SINGULAR;
    memcpy(J_prev, J, sizeof J);
    if (stewart_fk_lu_solve(J, res, step)) return STEWART_FK_SINGULAR;
    for (j = 0; j < 6; ++j) q[j] -= step[j];
  }
}
