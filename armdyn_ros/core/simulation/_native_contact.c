/*
 * The per-step contact problem of armdyn_ros.core.simulation.contact_solver / contact_kernel compiled.
 *
 * solve(a, h, u, b, kinds, rows, lo, hi, mu, modes, dirs,
 *       max_iterations, max_sweeps, velocity_tol, force_tol, hint, z_out, y_out, vp_out,
 *       r_out, tc_out) -> status
 *
 * a      n x n float64: hW = h (M + hB)^-1 (symmetric), C-contiguous
 * h      m x n float64: the constraint rows H, C-contiguous
 * u      n float64: the end velocity without any reaction
 * b      m float64: the constant part of the rows (y = H v+ + b)
 * kinds  nb int64: BOX 0, UNI 1, CONE 2 per block (contact_solver.Block.kind)
 * rows   nb int64: the block's first row
 * lo, hi nb float64: BOX bounds; mu nb float64: CONE Coulomb coefficient
 * modes  nb int64, in/out: the initial guess, on success the solution's modes
 * dirs   nb x 2 float64, in/out: sliding directions (as contact_solver's dirs)
 * hint   the attempt to try first (0 plain, 1 with compliance)
 * z_out, y_out (m), vp_out (n): the reactions z, the row velocities
 *        y = D z + c and v+ = u + hW H^T z (D = H hW H^T, c = H u + b)
 * r_out, tc_out (n): H^T z over the BOX/UNI rows (the joint friction and stop
 *        reaction) and over the CONE rows (the contact joint torques)
 *
 * status: 0 or 1 the active-set attempt that solved (the next hint), 2 solved
 * by projected Gauss-Seidel and polished (hint unchanged), 3 the Gauss-Seidel
 * solution itself (polish failed), 5 the fallback: Gauss-Seidel did not converge
 * within max_sweeps and its last iterate is the answer (the polish failed), -1 a
 * singular linear solve whose minimum-norm solution did not converge (the caller
 * solves the step with the Python implementation).
 *
 * The algorithm is contact_solver.solve's, line for line (active set with the
 * exact direction of one sliding contact by Illinois regula falsi on log
 * lambda, a damped fixed point for several, the compliance retry, PGS and the
 * polish).  Dense solves: a principal block of D (no sliding contact) by
 * Cholesky with diagonal pivoting, its rank deficiency (pivot <= 1e-12 of the
 * largest diagonal entry) by the minimum-norm formula B (B^T B)^-2 B^T; other
 * systems by LU with partial pivoting, a singular one (a pivot <= 1e-12 of the
 * largest entry, or a failed residual check) by the minimum-norm least-squares
 * solution of a one-sided Jacobi SVD (numpy's lstsq, rcond 1e-12).  Results
 * agree with the Python path to rounding.  D is formed symmetric.
 *
 * Step(scene, n, frames, pairs, surfaces, has_limits): one contact step of
 * armdyn_ros.core.simulation.contact_kernel after its Pinocchio calls, the kernel's
 * constants bound once (n joints, F frames, p = F S pairs frame-major, S surfaces;
 * Pinocchio velocity order; world frame).  scene (float64, copied): [lower n, upper n,
 * lever bounds F x n, pair frame p, pair surface p, plane bases^T 9 S, normals 3 S,
 * offsets S, mu S, base rotation 9, base translation 3]; F = p = S = 0 is the joint-only
 * step (friction and stops; scene [lower, upper, base rotation, base translation]).
 * The object holds the warm start, public and in/out (the caller may reset it):
 *   warm    int64 [friction modes n, stop modes 2n (2i lower, 2i+1 upper), pair modes p,
 *           hint 1], -9 where a block was not in the last solved layout (all -9, hint 0
 *           when made);
 *   warm_d  float64 (p, 2): the pairs' slip directions ((1, 0) when made);
 * and the problem's scratch, sized once (the solver's grown to the largest problem seen),
 * so a step allocates nothing.  Settable attributes: h (s, > 0, to be set before the first
 * call), max_iterations, max_sweeps, velocity_tol, force_tol (contact_solver.SolverSettings,
 * whose defaults they start with).
 *
 * step(a, u, x, v, mu, jac, pos, bias, out, free_check) -> (status, budget), the call of
 * step = Step(...):
 * a (n x n) hW; u, x, v, mu (n): free end velocity, start angles and velocities,
 * dry-friction magnitudes (a BOX row for every mu > 0); jac (F x 6 x n) frame Jacobians
 * (LOCAL_WORLD_ALIGNED, linear rows first); pos (F x 3) frame origins; bias (F x 3) the
 * origins' curvature accelerations; out = (vp_out, xp_out, res_out, record_out):
 * vp_out, xp_out (n): v+ and q+ (stuck joints exactly at rest, a joint on a held stop
 * exactly on the limit with v+ = -+distance/h, the held row's own velocity); res_out:
 * [r n, tc n, gaps p, reach F, states p, forces 3p (world), residual 1 (the last sweep's
 * largest change of a status-5 answer, m/s or rad/s; else 0), curvature bound 1
 * (contact_kernel._end_bias, before the stuck joints are set to rest)]; record_out (6n + 8p or None): contact_kernel's record.  Candidates: a stop
 * when x + min/max(h u, 0) reaches it, a pair when gap - h L max(|u|,|v|) <= 0, both
 * grown with the end velocities until they hold (as the Python path).  status as
 * solve's, and 4: no pair within reach at the start while free_check (nothing written
 * but gaps and reach: the caller tries a free step).  budget: the smallest gap minus
 * the largest reach of the step.
 *
 * free_velocity(minv, rhs, v, h, u_out): hW = h M^-1 in place and u = v + hW rhs, the
 * problem's inputs from Pinocchio's M^-1 and the torque without reaction (StickSlipKernel).
 *
 * FreeStep(inner, head, record, owner): ContactKernel.step as one callable (the free steps'
 * budget; see its section below).
 *
 * Plain C99 + the CPython API.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <structmember.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { BOX = 0, UNI = 1, CONE = 2 };
enum { SEP = 0, STICK = 1, SLIDE = 2 };
#define DIR_TOL 1e-6   /* contact_solver.DIR_TOL */

/* ------------------------------------------------------------------ problem */

typedef struct {
    int m, nb;
    const double *D;        /* m x m (the attempt's, compliance included) */
    const double *c;        /* m */
    const long long *kind, *row;
    const double *lo, *hi, *mu;
    long long *modes;
    const long long *partner;  /* nb or NULL: a stop's 2 (friction block) + upper, or -1 */
    double *dirs;           /* nb x 2 */
    int singular;           /* set when a dense solve failed its residual check */
    double last_change;     /* the last Gauss-Seidel sweep's largest change (status 5) */
    /* workspace */
    int *rws;               /* rows of the linear problem (m) */
    int *ncol;              /* entries per column of E (m) */
    int *cidx;              /* m x 3 */
    double *cval;           /* m x 3 */
    double *zfix;           /* m */
    int *slides;            /* nb */
    double *K;              /* m x m */
    double *rhs;            /* m x 3 */
    double *w;              /* m x 3 */
    double *lu;             /* m x m */
    double *Jv;             /* m x m (V of pinv_solve) */
    double *piv_s;          /* m (singular values of pinv_solve) */
    int *piv;               /* m */
    double *Z;              /* m x 3 */
    double *Y;              /* m x 3 */
    double *zsave;          /* 2 m (solve_problem: the Gauss-Seidel answer) */
    double *csave;          /* 2 m + 2 nb (without_compliance: z, y, dirs) */
    long long *msave;       /* nb (without_compliance: the modes) */
    long long *seen;        /* (CYCLE_MEMORY + 2) nb (solve_problem: layouts, before, probe) */
    double *before_dirs;    /* 2 nb (solve_problem: the dirs before a switch) */
} Problem;

static double max_abs(const double *x, int n)
{
    double out = 0.0;
    for (int i = 0; i < n; i++) {
        const double a = fabs(x[i]);
        if (a > out || isnan(a))
            out = a;
        if (isnan(out))
            return out;
    }
    return out;
}

/* Assemble the rows, E (sparse columns) and z_fixed for the current modes.
 * Returns the number of rows/columns; the slides go to pr->slides (count in *nslides). */
static int assemble(Problem *pr, int open_slide, int *nslides)
{
    const int m = pr->m;
    int k = 0, ns = 0;
    for (int i = 0; i < m; i++)
        pr->zfix[i] = 0.0;
    for (int b = 0; b < pr->nb; b++) {
        const int r = (int)pr->row[b];
        const long long mode = pr->modes[b];
        const long long kind = pr->kind[b];
        if (kind == BOX) {
            if (mode == 0) {
                pr->rws[k] = r; pr->ncol[k] = 1; pr->cidx[3 * k] = r; pr->cval[3 * k] = 1.0; k++;
            } else {
                pr->zfix[r] = mode > 0 ? pr->lo[b] : pr->hi[b];
            }
        } else if (kind == UNI) {
            if (mode) {
                pr->rws[k] = r; pr->ncol[k] = 1; pr->cidx[3 * k] = r; pr->cval[3 * k] = 1.0; k++;
            }
        } else if (mode == STICK) {
            for (int j = 0; j < 3; j++) {
                pr->rws[k] = r + j; pr->ncol[k] = 1; pr->cidx[3 * k] = r + j;
                pr->cval[3 * k] = 1.0; k++;
            }
        } else if (mode == SLIDE) {
            pr->slides[ns++] = b;
            pr->rws[k] = r + 2;
            if (b == open_slide) {
                pr->ncol[k] = 1; pr->cidx[3 * k] = r + 2; pr->cval[3 * k] = 1.0;
            } else {
                const double *d = pr->dirs + 2 * b;
                pr->ncol[k] = 3;
                pr->cidx[3 * k] = r; pr->cval[3 * k] = -pr->mu[b] * d[0];
                pr->cidx[3 * k + 1] = r + 1; pr->cval[3 * k + 1] = -pr->mu[b] * d[1];
                pr->cidx[3 * k + 2] = r + 2; pr->cval[3 * k + 2] = 1.0;
            }
            k++;
        }
    }
    *nslides = ns;
    return k;
}

/* The minimum-norm least-squares solution of K w = rhs (numpy's lstsq with rcond
 * 1e-12: singular values below 1e-12 of the largest count as 0), by one-sided
 * (Hestenes) Jacobi: K V = U with orthogonal columns, sigma_j = |U_j|.
 * Returns 0, or -1 if it did not converge. */
static int pinv_solve(Problem *pr, const double *K, const double *rhs, double *w, int k, int nr)
{
    double *a = pr->lu, *v = pr->Jv;
    memcpy(a, K, sizeof(double) * (size_t)k * (size_t)k);
    for (int i = 0; i < k; i++)
        for (int j = 0; j < k; j++)
            v[i * k + j] = i == j ? 1.0 : 0.0;
    int done = 0;
    for (int sweep = 0; sweep < 80 && !done; sweep++) {
        done = 1;
        for (int p = 0; p < k - 1; p++)
            for (int q = p + 1; q < k; q++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (int i = 0; i < k; i++) {
                    const double up = a[i * k + p], uq = a[i * k + q];
                    alpha += up * up;
                    beta += uq * uq;
                    gamma += up * uq;
                }
                if (gamma == 0.0 || fabs(gamma) <= 1e-15 * sqrt(alpha * beta))
                    continue;
                done = 0;
                const double zeta = (beta - alpha) / (2.0 * gamma);
                const double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                const double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
                for (int i = 0; i < k; i++) {
                    const double up = a[i * k + p], uq = a[i * k + q];
                    a[i * k + p] = c * up - s * uq;
                    a[i * k + q] = s * up + c * uq;
                    const double vp = v[i * k + p], vq = v[i * k + q];
                    v[i * k + p] = c * vp - s * vq;
                    v[i * k + q] = s * vp + c * vq;
                }
            }
    }
    if (!done)
        return -1;
    double top = 0.0;
    for (int j = 0; j < k; j++) {
        double norm = 0.0;
        for (int i = 0; i < k; i++)
            norm += a[i * k + j] * a[i * k + j];
        pr->piv_s[j] = sqrt(norm);
        top = fmax(top, pr->piv_s[j]);
    }
    for (int i = 0; i < k * nr; i++)
        w[i] = 0.0;
    for (int j = 0; j < k; j++) {
        const double sig = pr->piv_s[j];
        if (!(sig > 1e-12 * top))
            continue;
        for (int t = 0; t < nr; t++) {
            double proj = 0.0;
            for (int i = 0; i < k; i++)
                proj += a[i * k + j] * rhs[i * nr + t];
            proj /= sig * sig;
            for (int i = 0; i < k; i++)
                w[i * nr + t] += v[i * k + j] * proj;
        }
    }
    return 0;
}

/* K w = rhs for a symmetric positive semidefinite K (its lower triangle is read)
 * by Cholesky with diagonal pivoting, K = B B^T, B = P L (k x r): stops when the
 * largest remaining pivot is <= 1e-12 of K's largest diagonal entry.  Full rank:
 * the solution; rank r < k: the minimum-norm least-squares solution
 * K^+ rhs = B (B^T B)^-2 B^T rhs.  Returns 0, or -1 when K is not positive
 * semidefinite to rounding (a negative or non-finite pivot). */
static int psd_solve(Problem *pr, const double *K, const double *rhs, double *w, int k, int nr)
{
    double *L = pr->lu;       /* k x k, column j of B in row-major L[i*k + j] */
    double *d = pr->piv_s;    /* remaining diagonal */
    int *perm = pr->piv;
    double top = 0.0;
    for (int i = 0; i < k; i++) {
        perm[i] = i;
        d[i] = K[i * k + i];
        if (!isfinite(d[i]))
            return -1;
        top = fmax(top, d[i]);
        for (int j = 0; j < k; j++)
            L[i * k + j] = 0.0;
    }
    int r = 0;
    for (; r < k; r++) {
        int p = r;
        for (int i = r + 1; i < k; i++)
            if (d[perm[i]] > d[perm[p]])
                p = i;
        const int t = perm[r]; perm[r] = perm[p]; perm[p] = t;
        const int pi = perm[r];
        const double pivot = d[pi];
        if (!(pivot > 1e-12 * top))
            break;
        const double root = sqrt(pivot);
        L[pi * k + r] = root;
        for (int a = r + 1; a < k; a++) {
            const int ia = perm[a];
            const int lo_i = ia > pi ? ia : pi, hi_i = ia > pi ? pi : ia;
            double acc = K[lo_i * k + hi_i];   /* lower triangle */
            for (int c = 0; c < r; c++)
                acc -= L[ia * k + c] * L[pi * k + c];
            L[ia * k + r] = acc / root;
            d[ia] -= L[ia * k + r] * L[ia * k + r];
        }
    }
    for (int i = r; i < k; i++)
        if (d[perm[i]] < -1e-9 * top)
            return -1;
    /* G = B^T B (r x r), Cholesky of G, then w = B G^-1 G^-1 B^T rhs */
    double *G = pr->Jv;
    for (int a = 0; a < r; a++)
        for (int b = 0; b <= a; b++) {
            double acc = 0.0;
            for (int i = 0; i < k; i++)
                acc += L[i * k + a] * L[i * k + b];
            G[a * k + b] = acc;
        }
    for (int a = 0; a < r; a++) {   /* in place: lower Cholesky factor of G */
        for (int b = 0; b <= a; b++) {
            double acc = G[a * k + b];
            for (int c = 0; c < b; c++)
                acc -= G[a * k + c] * G[b * k + c];
            if (a == b) {
                if (!(acc > 0.0))
                    return -1;
                G[a * k + a] = sqrt(acc);
            } else {
                G[a * k + b] = acc / G[b * k + b];
            }
        }
    }
    double *y = pr->Y;   /* r values per right-hand side (Y holds 3 m) */
    for (int t = 0; t < nr; t++) {
        for (int a = 0; a < r; a++) {
            double acc = 0.0;
            for (int i = 0; i < k; i++)
                acc += L[i * k + a] * rhs[i * nr + t];
            y[a] = acc;
        }
        for (int pass = 0; pass < 2; pass++) {   /* y <- G^-1 y twice (G = C C^T) */
            for (int a = 0; a < r; a++) {
                double acc = y[a];
                for (int c = 0; c < a; c++)
                    acc -= G[a * k + c] * y[c];
                y[a] = acc / G[a * k + a];
            }
            for (int a = r - 1; a >= 0; a--) {
                double acc = y[a];
                for (int c = a + 1; c < r; c++)
                    acc -= G[c * k + a] * y[c];
                y[a] = acc / G[a * k + a];
            }
        }
        for (int i = 0; i < k; i++) {
            double acc = 0.0;
            for (int a = 0; a < r; a++)
                acc += L[i * k + a] * y[a];
            w[i * nr + t] = acc;
        }
    }
    return 0;
}

/* K w = rhs (k x k, nr right-hand sides, row-major k x nr) by LU with partial
 * pivoting.  Numerically singular K (a pivot <= 1e-12 of K's largest entry, or a
 * result failing |K w - rhs| <= 1e-9 (1 + max|rhs|)) as contact_solver._solve_lin:
 * the minimum-norm solution; pr->singular is set if that does not converge (the
 * caller then leaves the step to the Python implementation). */
static void solve_lin(Problem *pr, const double *K, const double *rhs, double *w, int k, int nr,
                      int symmetric)
{
    if (symmetric) {   /* a principal block of D: positive semidefinite */
        if (psd_solve(pr, K, rhs, w, k, nr) == 0) {
            int finite = 1;
            for (int i = 0; i < k * nr; i++)
                finite = finite && isfinite(w[i]);
            if (finite)
                return;
        }
    }
    double *lu = pr->lu;
    int *piv = pr->piv;
    double kmax = 0.0;
    for (int i = 0; i < k * k; i++)
        kmax = fmax(kmax, fabs(K[i]));
    memcpy(lu, K, sizeof(double) * (size_t)k * (size_t)k);
    memcpy(w, rhs, sizeof(double) * (size_t)k * (size_t)nr);
    int ok = 1;
    for (int j = 0; j < k && ok; j++) {
        int p = j;
        double best = fabs(lu[j * k + j]);
        for (int i = j + 1; i < k; i++) {
            const double a = fabs(lu[i * k + j]);
            if (a > best) { best = a; p = i; }
        }
        piv[j] = p;
        if (p != j) {
            for (int t = 0; t < k; t++) {
                const double s = lu[j * k + t]; lu[j * k + t] = lu[p * k + t]; lu[p * k + t] = s;
            }
            for (int t = 0; t < nr; t++) {
                const double s = w[j * nr + t]; w[j * nr + t] = w[p * nr + t]; w[p * nr + t] = s;
            }
        }
        const double pivot = lu[j * k + j];
        if (!(fabs(pivot) > 1e-12 * kmax)) {
            ok = 0;
            break;
        }
        for (int i = j + 1; i < k; i++) {
            const double f = lu[i * k + j] / pivot;
            if (f == 0.0)
                continue;
            lu[i * k + j] = f;
            for (int t = j + 1; t < k; t++)
                lu[i * k + t] -= f * lu[j * k + t];
            for (int t = 0; t < nr; t++)
                w[i * nr + t] -= f * w[j * nr + t];
        }
    }
    if (ok) {
        for (int i = k - 1; i >= 0; i--) {
            for (int t = 0; t < nr; t++) {
                double acc = w[i * nr + t];
                for (int j = i + 1; j < k; j++)
                    acc -= lu[i * k + j] * w[j * nr + t];
                w[i * nr + t] = acc / lu[i * k + i];
            }
        }
        double res = 0.0, scale = 0.0;
        for (int i = 0; i < k && ok; i++)
            for (int t = 0; t < nr; t++) {
                if (!isfinite(w[i * nr + t])) {
                    ok = 0;
                    break;
                }
                scale = fmax(scale, fabs(rhs[i * nr + t]));
            }
        for (int i = 0; i < k && ok; i++)
            for (int t = 0; t < nr; t++) {
                double acc = -rhs[i * nr + t];
                for (int j = 0; j < k; j++)
                    acc += K[i * k + j] * w[j * nr + t];
                res = fmax(res, fabs(acc));
            }
        if (ok && res <= 1e-9 * (1.0 + scale))
            return;
    }
    if (pinv_solve(pr, K, rhs, w, k, nr) != 0)
        pr->singular = 1;
}

/* y = D z + c */
static void residual(const Problem *pr, const double *z, double *y)
{
    const int m = pr->m;
    for (int i = 0; i < m; i++) {
        double acc = 0.0;
        const double *Di = pr->D + (size_t)i * m;
        for (int j = 0; j < m; j++)
            acc += Di[j] * z[j];
        y[i] = acc + pr->c[i];
    }
}

/* z = z_fixed + E w for the k columns (w column `col` of a k x nr matrix). */
static void expand(const Problem *pr, int k, const double *w, int nr, int col, double *z)
{
    for (int i = 0; i < pr->m; i++)
        z[i] = pr->zfix[i];
    for (int j = 0; j < k; j++)
        for (int e = 0; e < pr->ncol[j]; e++)
            z[pr->cidx[3 * j + e]] += pr->cval[3 * j + e] * w[j * nr + col];
}

/* K = D[rows] E (k x k) and rhs = -(D[rows] z_fixed + c[rows]) */
static void reduced(Problem *pr, int k)
{
    const int m = pr->m;
    for (int i = 0; i < k; i++) {
        const double *Di = pr->D + (size_t)pr->rws[i] * m;
        for (int j = 0; j < k; j++) {
            double acc = 0.0;
            for (int e = 0; e < pr->ncol[j]; e++)
                acc += Di[pr->cidx[3 * j + e]] * pr->cval[3 * j + e];
            pr->K[i * k + j] = acc;
        }
        double acc = 0.0;
        for (int j = 0; j < m; j++)
            acc += Di[j] * pr->zfix[j];
        pr->rhs[i] = -(acc + pr->c[pr->rws[i]]);
    }
}

static void zt_of(const double P[2], const double Q[2][2], double lam, double zt[2])
{
    const double a = Q[0][0] + lam, b = Q[0][1], d = Q[1][1] + lam;
    const double det = a * d - b * b;
    zt[0] = -(d * P[0] - b * P[1]) / det;
    zt[1] = -(a * P[1] - b * P[0]) / det;
}

static double g_of(const double P[2], const double Q[2][2], double mu, double p0,
                   const double q[2], double lam, double zt[2])
{
    zt_of(P, Q, lam, zt);
    return hypot(zt[0], zt[1]) - mu * (p0 + (q[0] * zt[0] + q[1] * zt[1]));
}

/* contact_solver._one_slide: z of one sliding contact (block bs), exact direction. */
static void one_slide(Problem *pr, int bs, int k, double *z)
{
    const int m = pr->m, r = (int)pr->row[bs];
    for (int i = 0; i < k; i++) {
        const double *Di = pr->D + (size_t)pr->rws[i] * m;
        for (int j = 0; j < k; j++) {
            double acc = 0.0;
            for (int e = 0; e < pr->ncol[j]; e++)
                acc += Di[pr->cidx[3 * j + e]] * pr->cval[3 * j + e];
            pr->K[i * k + j] = acc;
        }
        double acc = 0.0;
        for (int j = 0; j < m; j++)
            acc += Di[j] * pr->zfix[j];
        pr->rhs[3 * i] = -(acc + pr->c[pr->rws[i]]);
        pr->rhs[3 * i + 1] = -Di[r];
        pr->rhs[3 * i + 2] = -Di[r + 1];
    }
    solve_lin(pr, pr->K, pr->rhs, pr->w, k, 3, 0);
    if (pr->singular)
        return;
    double *Z = pr->Z, *Y = pr->Y;
    for (int i = 0; i < m; i++) {
        Z[3 * i] = pr->zfix[i];
        Z[3 * i + 1] = 0.0;
        Z[3 * i + 2] = 0.0;
    }
    for (int j = 0; j < k; j++)
        for (int e = 0; e < pr->ncol[j]; e++) {
            const int t = pr->cidx[3 * j + e];
            const double v = pr->cval[3 * j + e];
            Z[3 * t] += v * pr->w[3 * j];
            Z[3 * t + 1] += v * pr->w[3 * j + 1];
            Z[3 * t + 2] += v * pr->w[3 * j + 2];
        }
    Z[3 * r + 1] += 1.0;
    Z[3 * (r + 1) + 2] += 1.0;
    for (int i = r; i < r + 2; i++) {   /* only the tangential rows of Y are used */
        const double *Di = pr->D + (size_t)i * m;
        double a0 = 0.0, a1 = 0.0, a2 = 0.0;
        for (int j = 0; j < m; j++) {
            a0 += Di[j] * Z[3 * j];
            a1 += Di[j] * Z[3 * j + 1];
            a2 += Di[j] * Z[3 * j + 2];
        }
        Y[3 * i] = a0 + pr->c[i];
        Y[3 * i + 1] = a1;
        Y[3 * i + 2] = a2;
    }
    const double P[2] = {Y[3 * r], Y[3 * (r + 1)]};
    double Q[2][2] = {{Y[3 * r + 1], Y[3 * r + 2]}, {Y[3 * (r + 1) + 1], Y[3 * (r + 1) + 2]}};
    const double p0 = Z[3 * (r + 2)];
    const double q[2] = {Z[3 * (r + 2) + 1], Z[3 * (r + 2) + 2]};
    const double off = 0.5 * (Q[0][1] + Q[1][0]);
    Q[0][0] = 0.5 * (Q[0][0] + Q[0][0]);
    Q[1][1] = 0.5 * (Q[1][1] + Q[1][1]);
    Q[0][1] = Q[1][0] = off;
    const double mu = pr->mu[bs];
    double zt[2] = {0.0, 0.0}, tmp[2];
    double scale = fabs(Q[0][0]) + fabs(Q[1][1]);
    if (!(scale > 1e-300))
        scale = 1e-300;
    const double lo = 1e-14 * scale;
    double hi = scale;
    double ghi = g_of(P, Q, mu, p0, q, hi, tmp);
    while (ghi > 0.0 && hi < 1e30 * scale) {
        hi *= 1e3;
        ghi = g_of(P, Q, mu, p0, q, hi, tmp);
    }
    const double glo = g_of(P, Q, mu, p0, q, lo, tmp);
    if (glo > 0.0 && ghi <= 0.0) {
        double a = log(lo), bb = log(hi), fa = glo, fb = ghi;
        for (int it = 0; it < 100; it++) {
            const double t = fb != fa ? bb - fb * (bb - a) / (fb - fa) : 0.5 * (a + bb);
            const double ft = g_of(P, Q, mu, p0, q, exp(t), zt);
            if (ft == 0.0 || fabs(bb - a) < 1e-15 * fmax(1.0, fabs(t)))
                break;
            if (ft * fb < 0.0) {
                a = bb; fa = fb;
                bb = t; fb = ft;
            } else {
                bb = t; fb = ft;
                fa *= 0.5;
            }
            if (fabs(ft) <= 1e-14 * (1.0 + mu * fabs(p0)))
                break;
        }
    } else if (mu == 0.0 || ghi > 0.0) {
        zt[0] = zt[1] = 0.0;
    } else {
        zt_of(P, Q, lo, zt);
    }
    for (int i = 0; i < m; i++)
        z[i] = Z[3 * i] + Z[3 * i + 1] * zt[0] + Z[3 * i + 2] * zt[1];
}

/* contact_solver._linear: z, y for the current modes (directions updated). */
static void linear(Problem *pr, double *z, double *y)
{
    const int m = pr->m;
    int ns;
    int k = assemble(pr, -1, &ns);
    if (k == 0) {
        memcpy(z, pr->zfix, sizeof(double) * (size_t)m);
        residual(pr, z, y);
        return;
    }
    if (ns == 0) {
        reduced(pr, k);
        solve_lin(pr, pr->K, pr->rhs, pr->w, k, 1, 1);
        if (pr->singular)
            return;
        expand(pr, k, pr->w, 1, 0, z);
        residual(pr, z, y);
        return;
    }
    if (ns == 1) {
        const int bs = pr->slides[0];
        k = assemble(pr, bs, &ns);
        one_slide(pr, bs, k, z);
        if (pr->singular)
            return;
        residual(pr, z, y);
        const int r = (int)pr->row[bs];
        const double norm = hypot(y[r], y[r + 1]);
        if (norm > 0.0) {
            pr->dirs[2 * bs] = y[r] / norm;
            pr->dirs[2 * bs + 1] = y[r + 1] / norm;
        }
        return;
    }
    for (int it = 0; it < 50; it++) {
        reduced(pr, k);
        solve_lin(pr, pr->K, pr->rhs, pr->w, k, 1, 0);
        if (pr->singular)
            return;
        expand(pr, k, pr->w, 1, 0, z);
        residual(pr, z, y);
        int moved = 0;
        for (int s = 0; s < ns; s++) {
            const int b = pr->slides[s], r = (int)pr->row[b];
            const double norm = hypot(y[r], y[r + 1]);
            if (norm > 0.0) {
                double *d = pr->dirs + 2 * b;
                const double n0 = y[r] / norm, n1 = y[r + 1] / norm;
                if (fabs(n0 - d[0]) + fabs(n1 - d[1]) > 1e-13)
                    moved = 1;
                d[0] = 0.5 * (d[0] + n0);
                d[1] = 0.5 * (d[1] + n1);
                double nd = hypot(d[0], d[1]);
                if (nd == 0.0)
                    nd = 1.0;
                d[0] /= nd;
                d[1] /= nd;
            }
        }
        if (!moved)
            break;
        k = assemble(pr, -1, &ns);
    }
}

/* contact_solver._switch */
static int switch_modes(Problem *pr, const double *z, const double *y, double vtol, double ftol)
{
    int ok = 1;
    for (int b = 0; b < pr->nb; b++) {
        const int r = (int)pr->row[b];
        const long long mode = pr->modes[b];
        const long long kind = pr->kind[b];
        if (kind == BOX) {
            const double zi = z[r], yi = y[r];
            if (mode == 0) {
                if (zi > pr->hi[b] + ftol) pr->modes[b] = -1;
                else if (zi < pr->lo[b] - ftol) pr->modes[b] = 1;
                else continue;
            } else if (mode > 0) {
                if (yi >= -vtol) continue;
                pr->modes[b] = 0;
            } else {
                if (yi <= vtol) continue;
                pr->modes[b] = 0;
            }
        } else if (kind == UNI) {
            if (mode) {
                /* held: z >= 0 and y = 0; y > 0 means contradicting rows: release */
                if (z[r] >= -ftol && y[r] <= 100.0 * vtol) continue;
                pr->modes[b] = 0;
            } else {
                if (y[r] >= -vtol) continue;
                pr->modes[b] = 1;
            }
        } else {
            const double zt0 = z[r], zt1 = z[r + 1], zn = z[r + 2];
            double *d = pr->dirs + 2 * b;
            if (mode == SEP) {
                if (y[r + 2] >= -vtol) continue;
                pr->modes[b] = STICK;
            } else if (mode == STICK) {
                const double zt = hypot(zt0, zt1);
                if (zn < -ftol) {
                    pr->modes[b] = SEP;
                } else if (zt > pr->mu[b] * zn + ftol) {
                    pr->modes[b] = SLIDE;
                    d[0] = -zt0 / zt;
                    d[1] = -zt1 / zt;
                } else {
                    continue;
                }
            } else {
                if (zn < -ftol) pr->modes[b] = SEP;
                else if (y[r] * d[0] + y[r + 1] * d[1] <= vtol) pr->modes[b] = STICK;
                else {
                    /* the friction opposes the slip found (several sliding contacts: the
                     * directions' fixed point may not have converged yet): else not solved */
                    const double yt = hypot(y[r], y[r + 1]);
                    if (fabs(y[r] / yt - d[0]) + fabs(y[r + 1] / yt - d[1]) <= DIR_TOL)
                        continue;
                }
            }
        }
        ok = 0;
    }
    return ok;
}

/* contact_solver._pgs on pr->D (compliance included); z in/out, y out. 1 if converged;
 * pr->last_change: the last sweep's largest change (velocity units). */
static int pgs(Problem *pr, double *z, double *y, int sweeps, double tol)
{
    pr->last_change = INFINITY;
    const int m = pr->m;
    const double *D = pr->D;
    residual(pr, z, y);
#define UPDATE(rr, delta) do { const double *col_ = D + (size_t)(rr) * m; \
        for (int i_ = 0; i_ < m; i_++) y[i_] += col_[i_] * (delta); } while (0)
    for (int sw = 0; sw < sweeps; sw++) {
        double change = 0.0;
        for (int b = 0; b < pr->nb; b++) {
            const int r = (int)pr->row[b];
            if (pr->kind[b] != CONE) {
                const double dii = D[(size_t)r * m + r];
                if (dii <= 0.0)
                    continue;
                double nw = z[r] - y[r] / dii;
                if (pr->kind[b] == BOX)
                    nw = fmin(fmax(nw, pr->lo[b]), pr->hi[b]);
                else
                    nw = fmax(nw, 0.0);
                const double delta = nw - z[r];
                if (delta != 0.0) {
                    z[r] = nw;
                    UPDATE(r, delta);
                    change = fmax(change, fabs(delta) * dii);
                }
                continue;
            }
            const int rn = r + 2;
            const double dnn = D[(size_t)rn * m + rn];
            const double nw = fmax(z[rn] - y[rn] / dnn, 0.0);
            const double delta = nw - z[rn];
            if (delta != 0.0) {
                z[rn] = nw;
                UPDATE(rn, delta);
                change = fmax(change, fabs(delta) * dnn);
            }
            const double dtt = fmax(D[(size_t)r * m + r], D[(size_t)(r + 1) * m + r + 1]);
            double a = z[r] - y[r] / dtt, bb = z[r + 1] - y[r + 1] / dtt;
            const double radius = pr->mu[b] * z[rn];
            const double norm = hypot(a, bb);
            if (norm > radius) {
                const double s = norm > 0.0 ? radius / norm : 0.0;
                a *= s;
                bb *= s;
            }
            const double news[2] = {a, bb};
            for (int t = 0; t < 2; t++) {
                const double dl = news[t] - z[r + t];
                if (dl != 0.0) {
                    z[r + t] = news[t];
                    UPDATE(r + t, dl);
                    change = fmax(change, fabs(dl) * dtt);
                }
            }
        }
        pr->last_change = change;
        if (change <= tol)
            return 1;
    }
#undef UPDATE
    return 0;
}

/* contact_solver._modes_of */
static void modes_of(Problem *pr, const double *z, const double *y, double vtol, double ftol)
{
    for (int b = 0; b < pr->nb; b++) {
        const int r = (int)pr->row[b];
        double *d = pr->dirs + 2 * b;
        d[0] = 1.0;
        d[1] = 0.0;
        if (pr->kind[b] == BOX) {
            pr->modes[b] = fabs(y[r]) <= vtol ? 0 : (y[r] > 0.0 ? 1 : -1);
        } else if (pr->kind[b] == UNI) {
            pr->modes[b] = z[r] > ftol ? 1 : 0;
        } else {
            const double yt = hypot(y[r], y[r + 1]);
            if (z[r + 2] <= ftol) {
                pr->modes[b] = SEP;
            } else if (yt <= vtol) {
                pr->modes[b] = STICK;
            } else {
                pr->modes[b] = SLIDE;
                d[0] = y[r] / yt;
                d[1] = y[r + 1] / yt;
            }
        }
    }
}

/* contact_solver._pair_stops: a held stop's joint slides into it (its friction at the
 * bound opposing that motion, not held with it). */
static void pair_stops(Problem *pr)
{
    if (pr->partner == NULL)
        return;
    for (int b = 0; b < pr->nb; b++) {
        const long long pt = pr->partner[b];
        if (pt >= 0 && pr->modes[b] == 1 && pr->modes[pt >> 1] == 0)
            pr->modes[pt >> 1] = (pt & 1) ? 1 : -1;
    }
}

#define EXACT_ITERATIONS 8   /* contact_solver.EXACT_ITERATIONS */

/* contact_solver._without_compliance: the modes found on Dx (pr->D) solved again on D
 * itself (held rows then at y = 0 to rounding, every other reaction off the compliance's
 * O(eps |z|)); z, y and the modes replaced when they hold there, else left as they were. */
static int without_compliance(Problem *pr, const double *D, double *z, double *y,
                              double vtol, double ftol_rel)
{
    const int m = pr->m, nb = pr->nb;
    const double *Dx = pr->D;
    double *save = pr->csave;
    long long *msave = pr->msave;
    memcpy(save, z, sizeof(double) * (size_t)m);
    memcpy(save + m, y, sizeof(double) * (size_t)m);
    memcpy(save + 2 * m, pr->dirs, sizeof(double) * 2 * (size_t)nb);
    memcpy(msave, pr->modes, sizeof(long long) * (size_t)nb);
    pr->D = D;
    int ok = 0;
    for (int it = 0; it < EXACT_ITERATIONS && !ok; it++) {
        pair_stops(pr);
        linear(pr, z, y);
        if (pr->singular)
            break;
        int finite = 1;
        for (int i = 0; finite && i < m; i++)
            finite = isfinite(z[i]);
        if (!finite)
            break;
        ok = switch_modes(pr, z, y, vtol, ftol_rel * (1.0 + max_abs(z, m)));
    }
    if (!ok) {
        memcpy(z, save, sizeof(double) * (size_t)m);
        memcpy(y, save + m, sizeof(double) * (size_t)m);
        memcpy(pr->dirs, save + 2 * m, sizeof(double) * 2 * (size_t)nb);
        memcpy(pr->modes, msave, sizeof(long long) * (size_t)nb);
        pr->D = Dx;
        pr->singular = 0;
    }
    return ok;
}

#define CYCLE_MEMORY 16   /* contact_solver.CYCLE_MEMORY */

/* contact_solver._break_cycle: after a switch from `before' (modes, dirs) to pr's, if the
 * new layout (its stops paired) is one of the last CYCLE_MEMORY solved, only the first
 * switched block switches (Murty's least-index rule); `seen' holds count of them, ring. */
static void break_cycle(Problem *pr, const long long *before, const double *before_dirs,
                        const long long *seen, int count, long long *probe)
{
    const int nb = pr->nb;
    long long *modes = pr->modes;
    memcpy(probe, modes, sizeof(long long) * (size_t)nb);
    pr->modes = probe;
    pair_stops(pr);
    pr->modes = modes;
    int hit = 0;
    for (int k = 0; k < count && k < CYCLE_MEMORY && !hit; k++)
        hit = memcmp(seen + (size_t)k * nb, probe, sizeof(long long) * (size_t)nb) == 0;
    if (!hit)
        return;
    for (int b = 0; b < nb; b++)
        if (modes[b] != before[b]) {
            const long long mode = modes[b];
            const double d0 = pr->dirs[2 * b], d1 = pr->dirs[2 * b + 1];
            memcpy(modes, before, sizeof(long long) * (size_t)nb);
            memcpy(pr->dirs, before_dirs, sizeof(double) * 2 * (size_t)nb);
            modes[b] = mode;
            pr->dirs[2 * b] = d0;
            pr->dirs[2 * b + 1] = d1;
            return;
        }
}

/* contact_solver._solve on D, c: returns the status of the module doc. */
static int solve_problem(Problem *pr, const double *D, double *Dx, int max_it, int max_sweeps,
                         double vtol_rel, double ftol_rel, int hint, double *z, double *y,
                         long long *guess_modes, double *guess_dirs)
{
    const int m = pr->m, nb = pr->nb;
    const double vtol = vtol_rel * (1.0 + max_abs(pr->c, m));
    double dmax = 0.0;
    for (int i = 0; i < m; i++) {
        const double di = D[(size_t)i * m + i];
        if (di > dmax || isnan(di))
            dmax = di;
    }
    const double eps = 1e-9 * dmax;
    memcpy(guess_modes, pr->modes, sizeof(long long) * (size_t)nb);
    memcpy(guess_dirs, pr->dirs, sizeof(double) * 2 * (size_t)nb);
    memcpy(Dx, D, sizeof(double) * (size_t)m * (size_t)m);
    for (int i = 0; i < m; i++)
        Dx[(size_t)i * m + i] += eps;
    int have_z = 0;
    const int order[2] = {hint == 1 ? 1 : 0, hint == 1 ? 0 : 1};
    /* the last CYCLE_MEMORY layouts solved, the modes and dirs before a switch, a probe */
    long long *seen = pr->seen;
    double *before_dirs = pr->before_dirs;
    long long *before = seen + (size_t)CYCLE_MEMORY * nb, *probe = before + nb;
    for (int a = 0; a < 2; a++) {
        const int attempt = order[a];
        pr->D = attempt ? Dx : D;
        memcpy(pr->modes, guess_modes, sizeof(long long) * (size_t)nb);
        memcpy(pr->dirs, guess_dirs, sizeof(double) * 2 * (size_t)nb);
        for (int it = 0; it < max_it; it++) {
            pair_stops(pr);
            memcpy(seen + (size_t)(it % CYCLE_MEMORY) * nb, pr->modes,
                   sizeof(long long) * (size_t)nb);
            linear(pr, z, y);
            if (pr->singular)
                return -1;
            have_z = 1;
            const double ftol = ftol_rel * (1.0 + max_abs(z, m));
            memcpy(before, pr->modes, sizeof(long long) * (size_t)nb);
            memcpy(before_dirs, pr->dirs, sizeof(double) * 2 * (size_t)nb);
            if (switch_modes(pr, z, y, vtol, ftol)) {
                if (attempt)
                    without_compliance(pr, D, z, y, vtol, ftol_rel);
                return attempt;
            }
            break_cycle(pr, before, before_dirs, seen, it + 1, probe);
        }
    }
    pr->D = Dx;
    int finite = have_z;
    for (int i = 0; finite && i < m; i++)
        finite = isfinite(z[i]);
    double *zp = pr->Z, *yp = pr->Y;   /* m each (Z, Y hold 3 m) */
    for (int i = 0; i < m; i++)
        zp[i] = finite ? z[i] : 0.0;
    for (int b = 0; b < nb; b++)
        if (pr->kind[b] == BOX) {
            const int r = (int)pr->row[b];
            zp[r] = fmin(fmax(zp[r], pr->lo[b]), pr->hi[b]);
        }
    /* the polish below uses Z, Y as scratch in one_slide: keep the PGS result apart */
    double *zs = zp + m, *ys = yp + m;
    /* not converged: its best iterate is the answer (status 5) unless the polish solves */
    const int converged = pgs(pr, zp, yp, max_sweeps, 1e-11 * (1.0 + max_abs(pr->c, m)));
    memcpy(zs, zp, sizeof(double) * (size_t)m);
    memcpy(ys, yp, sizeof(double) * (size_t)m);
    double ftol = ftol_rel * (1.0 + max_abs(zs, m));
    double *zsave = pr->zsave;
    memcpy(zsave, zs, sizeof(double) * (size_t)m);
    memcpy(zsave + m, ys, sizeof(double) * (size_t)m);
    modes_of(pr, zsave, zsave + m, 100 * vtol, ftol);
    for (int it = 0; it < 4; it++) {
        pair_stops(pr);
        linear(pr, z, y);
        if (pr->singular)
            return -1;
        ftol = ftol_rel * (1.0 + max_abs(z, m));
        if (switch_modes(pr, z, y, vtol, ftol)) {
            without_compliance(pr, D, z, y, vtol, ftol_rel);
            return 2;
        }
    }
    /* the polish on D itself (with the compliance a held stop's y = -eps z can flip
     * the sliding friction of its joint back and forth) */
    modes_of(pr, zsave, zsave + m, 100 * vtol, ftol);
    memcpy(z, zsave, sizeof(double) * (size_t)m);
    memcpy(y, zsave + m, sizeof(double) * (size_t)m);
    if (without_compliance(pr, D, z, y, vtol, ftol_rel))
        return 2;
    return converged ? 3 : 5;
}

/* ------------------------------------------------------------------ buffers */

static int is_kind(const Py_buffer *view, char code, Py_ssize_t size)
{
    const char *f = view->format;
    if (view->itemsize != size || f == NULL)
        return 0;
    if (f[0] == '@' || f[0] == '=' || f[0] == '<')
        f++;
    if (code == 'q')
        return (f[0] == 'q' || f[0] == 'l') && f[1] == '\0';
    return f[0] == code && f[1] == '\0';
}

/* A C-contiguous view of exactly `count` items of type `code` ('d' float64, 'q' int64). */
static int get_array(PyObject *obj, Py_buffer *view, Py_ssize_t count, char code,
                     int writable, const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError, "%s: expected a %sC-contiguous %s array of %zd values",
                     name, writable ? "writable " : "", code == 'd' ? "float64" : "int64",
                     count);
        return -1;
    }
    if (!is_kind(view, code, code == 'd' ? (Py_ssize_t)sizeof(double)
                                         : (Py_ssize_t)sizeof(long long))
        || view->len != count * view->itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd %s values", name, count,
                     code == 'd' ? "float64" : "int64");
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* The scratch memory of solve_core, grown to the largest problem seen and then reused:
 * a Step holds one for its life (nothing allocated per step), solve() one per call. */
typedef struct {
    size_t doubles, ints, longs;   /* capacities */
    double *work;
    int *iwork;
    long long *lwork;
} Workspace;

/* Room for a problem of n joints, m rows and nb blocks; -1 when out of memory. */
static int reserve(Workspace *ws, int n, int m, int nb)
{
    const size_t mm = (size_t)m, nn = (size_t)n, bb = (size_t)nb;
    const size_t doubles = mm * nn + 5 * mm * mm + 22 * mm + 6 * bb + 8;
    const size_t ints = mm * 6 + bb + 8, longs = (4 + CYCLE_MEMORY) * bb + 2;
    if (doubles > ws->doubles) {
        free(ws->work);
        ws->work = malloc(sizeof(double) * doubles);
        ws->doubles = ws->work != NULL ? doubles : 0;
    }
    if (ints > ws->ints) {
        free(ws->iwork);
        ws->iwork = malloc(sizeof(int) * ints);
        ws->ints = ws->iwork != NULL ? ints : 0;
    }
    if (longs > ws->longs) {
        free(ws->lwork);
        ws->lwork = malloc(sizeof(long long) * longs);
        ws->longs = ws->lwork != NULL ? longs : 0;
    }
    return ws->work != NULL && ws->iwork != NULL && ws->lwork != NULL ? 0 : -1;
}

static void release_workspace(Workspace *ws)
{
    free(ws->work);
    free(ws->iwork);
    free(ws->lwork);
    *ws = (Workspace){0};
}

/* The whole problem from hW (a), H, u, b: D, c, the solve, v+, r, tc.  Returns the
 * status of the module doc, or -3 when out of memory (no Python error set). */
static int solve_core(Workspace *ws, int n, int m, int nb, const double *A, const double *H,
                      const double *u, const double *b, const long long *kind,
                      const long long *row, const double *lo, const double *hi,
                      const double *mu, long long *modes, const long long *partner,
                      double *dirs, int max_it, int max_sweeps, double vtol, double ftol,
                      int hint, double *z, double *y, double *vp, double *rr, double *tc,
                      double *residual)
{
    const size_t mm = (size_t)m, nn = (size_t)n;
    int status = -3;
    if (reserve(ws, n, m, nb) == 0) {
        int *iwork = ws->iwork;
        long long *gm = ws->lwork;          /* nb + 1: the guess */
        double *AHt = ws->work;             /* n x m */
        double *D = AHt + nn * mm;          /* m x m */
        double *Dx = D + mm * mm;
        double *K = Dx + mm * mm;
        double *lu = K + mm * mm;
        double *Jv = lu + mm * mm;
        double *c = Jv + mm * mm;           /* m */
        double *zfix = c + mm;
        double *sv = zfix + mm;
        double *cval = sv + mm;             /* 3 m each */
        double *rhs = cval + 3 * mm;
        double *w = rhs + 3 * mm;
        double *Z = w + 3 * mm;
        double *Y = Z + 3 * mm;
        double *gd = Y + 3 * mm;            /* 2 nb */
        double *zsave = gd + 2 * (size_t)nb;   /* 2 m */
        double *csave = zsave + 2 * mm;     /* 2 m + 2 nb */
        double *before_dirs = csave + 2 * mm + 2 * (size_t)nb;   /* 2 nb */
        for (size_t i = 0; i < nn; i++)
            for (size_t r = 0; r < mm; r++) {
                double acc = 0.0;
                for (size_t j = 0; j < nn; j++)
                    acc += A[i * nn + j] * H[r * nn + j];
                AHt[i * mm + r] = acc;
            }
        for (size_t r = 0; r < mm; r++) {
            for (size_t s = 0; s <= r; s++) {   /* D symmetric: one triangle, mirrored */
                double acc = 0.0;
                for (size_t j = 0; j < nn; j++)
                    acc += H[r * nn + j] * AHt[j * mm + s];
                D[r * mm + s] = D[s * mm + r] = acc;
            }
            double acc = 0.0;
            for (size_t j = 0; j < nn; j++)
                acc += H[r * nn + j] * u[j];
            c[r] = acc + b[r];
        }
        Problem pr = {
            .m = m, .nb = nb, .D = D, .c = c, .kind = kind, .row = row, .lo = lo, .hi = hi,
            .mu = mu, .modes = modes, .partner = partner, .dirs = dirs, .singular = 0, .rws = iwork,
            .ncol = iwork + mm, .cidx = iwork + 2 * mm, .cval = cval, .zfix = zfix,
            .slides = iwork + 5 * mm, .K = K, .rhs = rhs, .w = w, .lu = lu, .Jv = Jv,
            .piv_s = sv, .piv = iwork + 5 * mm + nb, .Z = Z, .Y = Y, .last_change = 0.0,
            .zsave = zsave, .csave = csave, .msave = gm + nb + 1,
            .seen = gm + 2 * nb + 1, .before_dirs = before_dirs,
        };
        /* the guess is restored on failure (the Python path starts from it) */
        status = solve_problem(&pr, D, Dx, max_it > 0 ? max_it : 0, max_sweeps, vtol, ftol,
                               hint, z, y, gm, gd);
        *residual = status == 5 ? pr.last_change : 0.0;
        if (status < 0) {
            memcpy(modes, gm, sizeof(long long) * (size_t)nb);
            memcpy(dirs, gd, sizeof(double) * 2 * (size_t)nb);
        } else {
            for (size_t i = 0; i < nn; i++) {
                double acc = 0.0;
                for (size_t r = 0; r < mm; r++)
                    acc += AHt[i * mm + r] * z[r];
                vp[i] = u[i] + acc;
                rr[i] = 0.0;
                tc[i] = 0.0;
            }
            for (int bl = 0; bl < nb; bl++) {
                const int cone = kind[bl] == CONE;
                const size_t r0 = (size_t)row[bl], r1 = r0 + (cone ? 3 : 1);
                double *dst = cone ? tc : rr;
                for (size_t r = r0; r < r1; r++)
                    if (z[r] != 0.0)
                        for (size_t i = 0; i < nn; i++)
                            dst[i] += H[r * nn + i] * z[r];
            }
        }
    }
    return status;
}

/* Views of the arguments of one call, released together. */
typedef struct {
    Py_buffer views[40];
    int count;
} Views;

static void release_all(Views *vs)
{
    for (int i = 0; i < vs->count; i++)
        PyBuffer_Release(&vs->views[i]);
    vs->count = 0;
}

static void *view_of(Views *vs, PyObject *obj, Py_ssize_t count, char code, int writable,
                     const char *name)
{
    if (get_array(obj, &vs->views[vs->count], count, code, writable, name) != 0)
        return NULL;
    return vs->views[vs->count++].buf;
}

static Py_ssize_t length_of(PyObject *obj, Py_ssize_t itemsize)
{
    Py_buffer probe;
    if (PyObject_GetBuffer(obj, &probe, PyBUF_ND) != 0)
        return -1;
    const Py_ssize_t len = probe.len / itemsize;
    PyBuffer_Release(&probe);
    return len;
}

#define NARGS 21

static PyObject *solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != NARGS) {
        PyErr_Format(PyExc_TypeError, "solve: expected %d arguments, got %zd", NARGS, nargs);
        return NULL;
    }
    const long max_it = PyLong_AsLong(args[11]);
    const long max_sweeps = PyLong_AsLong(args[12]);
    const double vtol = PyFloat_AsDouble(args[13]);
    const double ftol = PyFloat_AsDouble(args[14]);
    const long hint = PyLong_AsLong(args[15]);
    if (PyErr_Occurred())
        return NULL;
    const Py_ssize_t n = length_of(args[2], sizeof(double));
    const Py_ssize_t m = length_of(args[3], sizeof(double));
    const Py_ssize_t nb = length_of(args[4], sizeof(long long));
    if (n < 0 || m < 0 || nb < 0)
        return NULL;
    Views vs = {.count = 0};
    const double *A = view_of(&vs, args[0], n * n, 'd', 0, "a");
    const double *H = A ? view_of(&vs, args[1], m * n, 'd', 0, "h") : NULL;
    const double *u = H ? view_of(&vs, args[2], n, 'd', 0, "u") : NULL;
    const double *b = u ? view_of(&vs, args[3], m, 'd', 0, "b") : NULL;
    const long long *kind = b ? view_of(&vs, args[4], nb, 'q', 0, "kinds") : NULL;
    const long long *row = kind ? view_of(&vs, args[5], nb, 'q', 0, "rows") : NULL;
    const double *lo = row ? view_of(&vs, args[6], nb, 'd', 0, "lo") : NULL;
    const double *hi = lo ? view_of(&vs, args[7], nb, 'd', 0, "hi") : NULL;
    const double *mu = hi ? view_of(&vs, args[8], nb, 'd', 0, "mu") : NULL;
    long long *modes = mu ? view_of(&vs, args[9], nb, 'q', 1, "modes") : NULL;
    double *dirs = modes ? view_of(&vs, args[10], 2 * nb, 'd', 1, "dirs") : NULL;
    double *z = dirs ? view_of(&vs, args[16], m, 'd', 1, "z_out") : NULL;
    double *y = z ? view_of(&vs, args[17], m, 'd', 1, "y_out") : NULL;
    double *vp = y ? view_of(&vs, args[18], n, 'd', 1, "vp_out") : NULL;
    double *rr = vp ? view_of(&vs, args[19], n, 'd', 1, "r_out") : NULL;
    double *tc = rr ? view_of(&vs, args[20], n, 'd', 1, "tc_out") : NULL;
    PyObject *result = NULL;
    if (tc != NULL) {
        int bad = 0;
        for (Py_ssize_t i = 0; i < nb; i++)
            if (row[i] < 0 || row[i] + (kind[i] == CONE ? 3 : 1) > m)
                bad = 1;
        if (bad) {
            PyErr_SetString(PyExc_ValueError, "rows: a block's rows lie outside the m rows of h");
        } else {
            double resid = 0.0;
            Workspace ws = {0};
            const int status = solve_core(&ws, (int)n, (int)m, (int)nb, A, H, u, b, kind, row, lo, hi,
                                          mu, modes, NULL, dirs, (int)max_it, (int)max_sweeps, vtol,
                                          ftol, (int)hint, z, y, vp, rr, tc, &resid);
            release_workspace(&ws);
            result = status == -3 ? PyErr_NoMemory() : PyLong_FromLong(status);
        }
    }
    release_all(&vs);
    return result;
}

/* -------------------------------------------------------------------- Step */

#define ABSENT (-9)

/* Step(scene, n, frames, pairs, surfaces, has_limits): a kernel's constants, warm start and
 * scratch, bound once (see the module doc). */
typedef struct {
    PyObject_HEAD
    vectorcallfunc vectorcall;
    Py_ssize_t n, F, p, S;   /* joints, frames, pairs (frame-major, p = F S), surfaces */
    int has_limits;
    double h, vtol, ftol;    /* settable: h, velocity_tol, force_tol */
    int max_it, max_sweeps;  /* settable: max_iterations, max_sweeps */
    double *dbuf;            /* the blocks the arrays below are carved from */
    long long *lbuf;
    unsigned char *flags;
    double *scene;           /* a copy of the scene array; its parts: */
    const double *lower, *upper, *lever, *bases_t, *normals, *offsets, *smu, *base_r, *base_t;
    long long *pframe, *psurf;   /* per pair its frame and surface */
    /* the warm start: numpy arrays (public attributes warm, warm_d), held for the object's life */
    PyObject *warm_obj, *warm_d_obj;
    Py_buffer warm_view, warm_d_view;
    int views;
    long long *warm_f, *warm_s, *warm_c, *hint;   /* parts of warm */
    double *warm_d;
    /* the layout of the step's problem, room for every candidate (3n + 3p rows, 3n + p
     * blocks); key: the joint of a friction box, 2i + side of a stop, the pair of a cone */
    unsigned char *stop_lo, *stop_hi, *active;
    double *H, *b, *z, *y, *blo, *bhi, *bmu, *dirs;
    long long *kind, *row, *modes, *key, *partner;
    int m, nb;               /* rows and blocks of the current layout */
    Workspace ws;
} Step;

/* One call's quantities: the inputs, the outputs, and the parts of res_out. */
typedef struct {
    const double *A, *u, *x, *v, *mu, *jac, *pos, *bias;
    double *vp, *xp, *record;
    double *rr, *tc, *gaps, *reach, *state, *force, *resid;
} StepIO;

/* The first candidates: a stop when x + min/max(h u, 0) reaches it; per frame its reach
 * h sum_j L_j max(|u_j|, |v_j|); per pair its gap, a candidate when gap - reach <= 0.
 * Returns whether any pair is a candidate. */
static int first_candidates(Step *st, const StepIO *io)
{
    const Py_ssize_t n = st->n;
    const size_t nn = (size_t)n, pp = (size_t)st->p;
    const double h = st->h;
    memset(st->stop_lo, 0, nn + 1);
    memset(st->stop_hi, 0, nn + 1);
    memset(st->active, 0, pp + 1);
    if (st->has_limits)
        for (size_t i = 0; i < nn; i++) {
            const double hu = h * io->u[i];
            if (io->x[i] + fmin(hu, 0.0) <= st->lower[i]) st->stop_lo[i] = 1;
            if (io->x[i] + fmax(hu, 0.0) >= st->upper[i]) st->stop_hi[i] = 1;
        }
    for (Py_ssize_t f = 0; f < st->F; f++) {
        double acc = 0.0;
        for (size_t j = 0; j < nn; j++)
            acc += st->lever[f * n + j] * fmax(fabs(io->u[j]), fabs(io->v[j]));
        io->reach[f] = acc * h;
    }
    int any = 0;
    for (size_t k = 0; k < pp; k++) {
        const double *pf = io->pos + 3 * st->pframe[k], *nv = st->normals + 3 * st->psurf[k];
        io->gaps[k] = pf[0] * nv[0] + pf[1] * nv[1] + pf[2] * nv[2] - st->offsets[st->psurf[k]];
        if (io->gaps[k] - io->reach[st->pframe[k]] <= 0.0) {
            st->active[k] = 1;
            any = 1;
        }
    }
    return any;
}

/* The friction boxes of the layout: per joint with mu_i > 0 a BOX row e_i, bounds -/+ mu_i;
 * its mode the warm start's, else the sign of v_i. */
static void layout_friction(Step *st, const StepIO *io)
{
    const size_t nn = (size_t)st->n;
    double *H = st->H;
    for (size_t i = 0; i < nn; i++)
        if (io->mu[i] > 0.0) {
            const int m = st->m, nb = st->nb;
            for (size_t j = 0; j < nn; j++) H[m * nn + j] = 0.0;
            H[m * nn + i] = 1.0;
            st->b[m] = 0.0;
            st->kind[nb] = BOX; st->row[nb] = m; st->blo[nb] = -io->mu[i]; st->bhi[nb] = io->mu[i];
            st->bmu[nb] = 0.0; st->key[nb] = (long long)i; st->partner[nb] = -1;
            st->modes[nb] = st->warm_f[i] != ABSENT ? st->warm_f[i]
                            : (io->v[i] == 0.0 ? 0 : (io->v[i] > 0.0 ? 1 : -1));
            st->dirs[2 * nb] = 1.0; st->dirs[2 * nb + 1] = 0.0;
            st->m++; st->nb++;
        }
}

/* The stops of the layout (joint-major, lower first): per candidate a UNI row -side e_i
 * (side -1 lower, +1 upper), b = max(distance to the limit, 0) / h, partnered with the
 * joint's friction box; its mode the warm start's, else held (1) when b = 0. */
static void layout_stops(Step *st, const StepIO *io)
{
    const size_t nn = (size_t)st->n;
    double *H = st->H;
    for (size_t i = 0; i < nn; i++)
        for (int side = 0; side < 2; side++) {
            if (!(side ? st->stop_hi[i] : st->stop_lo[i]))
                continue;
            const int m = st->m, nb = st->nb;
            for (size_t j = 0; j < nn; j++) H[m * nn + j] = 0.0;
            H[m * nn + i] = side ? -1.0 : 1.0;
            const double dist = side ? st->upper[i] - io->x[i] : io->x[i] - st->lower[i];
            st->b[m] = fmax(dist, 0.0) / st->h;
            st->kind[nb] = UNI; st->row[nb] = m;
            st->blo[nb] = st->bhi[nb] = st->bmu[nb] = 0.0;
            st->key[nb] = 2 * (long long)i + side;
            st->partner[nb] = -1;
            for (int bl = 0; bl < nb; bl++)   /* the friction block of joint i */
                if (st->kind[bl] == BOX && st->key[bl] == (long long)i)
                    st->partner[nb] = 2 * (long long)bl + side;
            st->modes[nb] = st->warm_s[2 * i + side] != ABSENT ? st->warm_s[2 * i + side]
                            : (st->b[m] == 0.0 ? 1 : 0);
            st->dirs[2 * nb] = 1.0; st->dirs[2 * nb + 1] = 0.0;
            st->m++; st->nb++;
        }
}

/* The contacts of the layout: per candidate pair a CONE block of rows [t1, t2, n] =
 * bases_t J (the frame's linear rows), b_n = gap / h + h/2 n.bias; its mode and slip
 * direction the warm start's, else sticking when the gap is closed, separated if not. */
static void layout_pairs(Step *st, const StepIO *io)
{
    const size_t nn = (size_t)st->n, pp = (size_t)st->p;
    const double h = st->h;
    double *H = st->H;
    for (size_t k = 0; k < pp; k++) {
        if (!st->active[k])
            continue;
        const int m = st->m, nb = st->nb;
        const long long f = st->pframe[k], s = st->psurf[k];
        const double *bt = st->bases_t + 9 * s, *J = io->jac + (size_t)f * 6 * nn;
        for (int t = 0; t < 3; t++)
            for (size_t j = 0; j < nn; j++)
                H[(m + t) * nn + j] = bt[3 * t] * J[j] + bt[3 * t + 1] * J[nn + j]
                                      + bt[3 * t + 2] * J[2 * nn + j];
        const double *nv = st->normals + 3 * s, *bv = io->bias + 3 * f;
        /* 1/2 h a_c in the plane's axes: y_t is the step's mean slip (p(q+) - p(q))/h to
         * second order, so a sticking point stays put while the arm turns about it */
        for (int t = 0; t < 2; t++)
            st->b[m + t] = 0.5 * h * (bt[3 * t] * bv[0] + bt[3 * t + 1] * bv[1]
                                      + bt[3 * t + 2] * bv[2]);
        st->b[m + 2] = io->gaps[k] / h + 0.5 * h * (nv[0] * bv[0] + nv[1] * bv[1] + nv[2] * bv[2]);
        st->kind[nb] = CONE; st->row[nb] = m; st->partner[nb] = -1;
        st->blo[nb] = st->bhi[nb] = 0.0; st->bmu[nb] = st->smu[s];
        st->key[nb] = (long long)k;
        if (st->warm_c[k] != ABSENT) {
            st->modes[nb] = st->warm_c[k];
            st->dirs[2 * nb] = st->warm_d[2 * k]; st->dirs[2 * nb + 1] = st->warm_d[2 * k + 1];
        } else {
            st->modes[nb] = io->gaps[k] <= 0.0 ? STICK : SEP;
            st->dirs[2 * nb] = 1.0; st->dirs[2 * nb + 1] = 0.0;
        }
        st->m += 3; st->nb++;
    }
}

/* The warm start of the next solve: this layout's modes (and slip directions) only,
 * ABSENT for every block not in it. */
static void keep_warm(Step *st)
{
    const size_t nn = (size_t)st->n, pp = (size_t)st->p;
    for (size_t i = 0; i < nn; i++) {
        st->warm_f[i] = ABSENT;
        st->warm_s[2 * i] = ABSENT;
        st->warm_s[2 * i + 1] = ABSENT;
    }
    for (size_t k = 0; k < pp; k++)
        st->warm_c[k] = ABSENT;
    for (int bl = 0; bl < st->nb; bl++) {
        const long long kk = st->key[bl];
        if (st->kind[bl] == BOX) st->warm_f[kk] = st->modes[bl];
        else if (st->kind[bl] == UNI) st->warm_s[kk] = st->modes[bl];
        else {
            st->warm_c[kk] = st->modes[bl];
            st->warm_d[2 * kk] = st->dirs[2 * bl];
            st->warm_d[2 * kk + 1] = st->dirs[2 * bl + 1];
        }
    }
}

/* The candidates grown with the end velocities v+: a stop the end angle x + h v+ passes;
 * the reach kept as the largest of h sum L|v+| and before, a pair whose gap it closes.
 * Returns whether any candidate was added. */
static int grow_candidates(Step *st, const StepIO *io)
{
    const Py_ssize_t n = st->n;
    const size_t nn = (size_t)n, pp = (size_t)st->p;
    const double h = st->h;
    int grown = 0;
    if (st->has_limits)
        for (size_t i = 0; i < nn; i++) {
            const double xpi = io->x[i] + h * io->vp[i];
            if (xpi < st->lower[i] && !st->stop_lo[i]) { st->stop_lo[i] = 1; grown = 1; }
            else if (xpi > st->upper[i] && !st->stop_hi[i]) { st->stop_hi[i] = 1; grown = 1; }
        }
    for (Py_ssize_t f = 0; f < st->F; f++) {
        double acc = 0.0;
        for (size_t j = 0; j < nn; j++)
            acc += st->lever[f * n + j] * fabs(io->vp[j]);
        io->reach[f] = fmax(io->reach[f], h * acc);
    }
    for (size_t k = 0; k < pp; k++)
        if (!st->active[k] && io->gaps[k] - io->reach[st->pframe[k]] <= 0.0) {
            st->active[k] = 1;
            grown = 1;
        }
    return grown;
}

/* Layout, solve and warm start, again while the end velocities add candidates.  Returns
 * the last solve's status (0 with no rows: v+ = u), -1 or -3 when a solve failed. */
static int solve_and_grow(Step *st, const StepIO *io)
{
    const size_t nn = (size_t)st->n;
    int status;
    do {
        st->m = st->nb = 0;   /* friction boxes, stops, pairs */
        layout_friction(st, io);
        layout_stops(st, io);
        layout_pairs(st, io);
        if (st->m == 0) {
            for (size_t i = 0; i < nn; i++) { io->vp[i] = io->u[i]; io->rr[i] = 0.0; io->tc[i] = 0.0; }
            status = 0;
            continue;
        }
        status = solve_core(&st->ws, (int)st->n, st->m, st->nb, io->A, st->H, io->u, st->b,
                            st->kind, st->row, st->blo, st->bhi, st->bmu, st->modes,
                            st->partner, st->dirs, st->max_it, st->max_sweeps, st->vtol,
                            st->ftol, (int)st->hint[0], st->z, st->y, io->vp, io->rr, io->tc,
                            io->resid);
        if (status < 0)
            return status;
        if (status <= 1)
            st->hint[0] = status;
        keep_warm(st);
    } while (grow_candidates(st, io));
    return status;
}

/* The end state: contact_kernel._end_bias's bound h^2 max L sum|v+ - v| (sum|v| + sum|v+|)
 * (resid[1]); q+ = x + h v+, a stuck joint at rest where it was, a held stop exactly on
 * its limit; per pair its state and world force (bases z), SEP and 0 when not touching. */
static void end_state(Step *st, const StepIO *io)
{
    const size_t nn = (size_t)st->n, pp = (size_t)st->p;
    const double h = st->h;
    double lmax = 0.0, change = 0.0, speed = 0.0;
    for (Py_ssize_t k = 0; k < st->F * st->n; k++)
        lmax = fmax(lmax, st->lever[k]);
    for (size_t i = 0; i < nn; i++) {
        change += fabs(io->vp[i] - io->v[i]);
        speed += fabs(io->v[i]) + fabs(io->vp[i]);
    }
    io->resid[1] = h * h * lmax * change * speed;
    for (size_t i = 0; i < nn; i++)
        io->xp[i] = io->vp[i] * h + io->x[i];
    for (size_t k = 0; k < pp; k++) {
        io->state[k] = (double)SEP;
        io->force[3 * k] = io->force[3 * k + 1] = io->force[3 * k + 2] = 0.0;
    }
    for (int bl = 0; bl < st->nb; bl++) {
        const long long kk = st->key[bl], mode = st->modes[bl];
        if (st->kind[bl] == BOX) {
            if (mode == 0) { io->vp[kk] = 0.0; io->xp[kk] = io->x[kk]; }
        } else if (st->kind[bl] == UNI) {
            if (mode == 1) {   /* held: y = -+v+ + b = 0 exactly, on the limit */
                io->xp[kk / 2] = kk % 2 ? st->upper[kk / 2] : st->lower[kk / 2];
                io->vp[kk / 2] = kk % 2 ? st->b[st->row[bl]] : -st->b[st->row[bl]];
            }
        } else if (mode != SEP) {
            const double *bt = st->bases_t + 9 * st->psurf[kk], *zc = st->z + st->row[bl];
            io->state[kk] = (double)mode;
            for (int t = 0; t < 3; t++)   /* bases = bases_t^T */
                io->force[3 * kk + t] = bt[t] * zc[0] + bt[3 + t] * zc[1] + bt[6 + t] * zc[2];
        }
    }
}

/* The kernel record (contact_kernel's module doc): [x, v, v+, r, mu, tc], then per pair
 * [state, position (3), force (3), gap], position and force in base frame and axes. */
static void write_record(const Step *st, const StepIO *io)
{
    const size_t nn = (size_t)st->n, pp = (size_t)st->p;
    const double *R = st->base_r, *t = st->base_t;
    double *o = io->record;
    for (size_t i = 0; i < nn; i++) {
        o[i] = io->x[i]; o[nn + i] = io->v[i]; o[2 * nn + i] = io->vp[i];
        o[3 * nn + i] = io->rr[i]; o[4 * nn + i] = io->mu[i]; o[5 * nn + i] = io->tc[i];
    }
    o += 6 * nn;
    for (size_t k = 0; k < pp; k++, o += 8) {
        const double *pf = io->pos + 3 * st->pframe[k], *fk = io->force + 3 * k;
        o[0] = io->state[k];
        for (int j = 0; j < 3; j++) {   /* (p - t) R and f R (row vector times R) */
            o[1 + j] = (pf[0] - t[0]) * R[j] + (pf[1] - t[1]) * R[3 + j] + (pf[2] - t[2]) * R[6 + j];
            o[4 + j] = fk[0] * R[j] + fk[1] * R[3 + j] + fk[2] * R[6 + j];
        }
        o[7] = io->gaps[k];
    }
}

/* One step: candidates, solve-and-grow, end state, record.  Returns the status of the
 * module doc (4: no pair within reach at the start while free_check). */
static int run_step(Step *st, const StepIO *io, int free_check)
{
    io->resid[0] = 0.0;
    io->resid[1] = 0.0;
    if (!first_candidates(st, io) && free_check)
        return 4;
    const int status = solve_and_grow(st, io);
    if (status >= 0) {
        end_state(st, io);
        if (io->record != NULL)
            write_record(st, io);
    }
    return status;
}

/* The step's budget: the smallest gap minus the largest reach (inf when not solved). */
static double budget_of(const Step *st, const StepIO *io, int status)
{
    double budget = INFINITY, far = 0.0;
    if (status >= 0 && status != 4) {
        for (Py_ssize_t k = 0; k < st->p; k++)
            budget = fmin(budget, io->gaps[k]);
        for (Py_ssize_t f = 0; f < st->F; f++)
            far = fmax(far, io->reach[f]);
        budget -= far;
    }
    return budget;
}

#define STEP_ARGS 10
#define STEP_SIGNATURE "step(a, u, x, v, mu, jac, pos, bias, out, free_check)"

/* The views of one call's arrays (the module doc) into io; -1 with a Python error. */
static int step_views(const Step *st, PyObject *const *args, Views *vs, StepIO *io)
{
    const Py_ssize_t n = st->n, F = st->F, p = st->p;
    PyObject *out = args[8];
    if (!PyTuple_Check(out) || PyTuple_GET_SIZE(out) != 4) {
        PyErr_SetString(PyExc_TypeError,
                        "out: expected a tuple (vp_out, xp_out, res_out, record_out or None)");
        return -1;
    }
    PyObject *rec = PyTuple_GET_ITEM(out, 3);
    double *res = NULL;
    if ((io->A = view_of(vs, args[0], n * n, 'd', 0, "a")) == NULL
        || (io->u = view_of(vs, args[1], n, 'd', 0, "u")) == NULL
        || (io->x = view_of(vs, args[2], n, 'd', 0, "x")) == NULL
        || (io->v = view_of(vs, args[3], n, 'd', 0, "v")) == NULL
        || (io->mu = view_of(vs, args[4], n, 'd', 0, "mu")) == NULL
        || (io->jac = view_of(vs, args[5], F * 6 * n, 'd', 0, "jac")) == NULL
        || (io->pos = view_of(vs, args[6], F * 3, 'd', 0, "pos")) == NULL
        || (io->bias = view_of(vs, args[7], F * 3, 'd', 0, "bias")) == NULL
        || (io->vp = view_of(vs, PyTuple_GET_ITEM(out, 0), n, 'd', 1, "vp_out")) == NULL
        || (io->xp = view_of(vs, PyTuple_GET_ITEM(out, 1), n, 'd', 1, "xp_out")) == NULL
        || (res = view_of(vs, PyTuple_GET_ITEM(out, 2), 2 * n + 5 * p + F + 2, 'd', 1,
                          "res_out")) == NULL)
        return -1;
    io->record = NULL;
    if (rec != Py_None
        && (io->record = view_of(vs, rec, 6 * n + 8 * p, 'd', 1, "record_out")) == NULL)
        return -1;
    io->rr = res;
    io->tc = res + n;
    io->gaps = res + 2 * n;
    io->reach = io->gaps + p;
    io->state = io->reach + F;
    io->force = io->state + p;
    io->resid = io->force + 3 * p;
    return 0;
}

/* Step.__call__: STEP_SIGNATURE -> (status, budget) (the module doc). */
static PyObject *step_call(PyObject *callable, PyObject *const *args, size_t nargsf,
                           PyObject *kwnames)
{
    Step *st = (Step *)callable;
    const Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    if (nargs != STEP_ARGS || (kwnames != NULL && PyTuple_GET_SIZE(kwnames) > 0)) {
        PyErr_Format(PyExc_TypeError, STEP_SIGNATURE ": expected %d positional arguments, "
                     "got %zd", STEP_ARGS, nargs);
        return NULL;
    }
    if (st->scene == NULL) {
        PyErr_SetString(PyExc_TypeError, "Step: not initialised");
        return NULL;
    }
    if (!(st->h > 0.0) || !isfinite(st->h)) {
        PyErr_SetString(PyExc_ValueError, "Step.h: expected a finite step > 0 s");
        return NULL;
    }
    const int free_check = PyObject_IsTrue(args[9]);
    if (free_check < 0)
        return NULL;
    Views vs = {.count = 0};
    StepIO io;
    if (step_views(st, args, &vs, &io) != 0) {
        release_all(&vs);
        return NULL;
    }
    const int status = run_step(st, &io, free_check);
    const double budget = budget_of(st, &io, status);
    release_all(&vs);
    if (status == -3)
        return PyErr_NoMemory();
    return Py_BuildValue("(id)", status, budget);
}

static void step_release(Step *st)
{
    if (st->views > 0)
        PyBuffer_Release(&st->warm_view);
    if (st->views > 1)
        PyBuffer_Release(&st->warm_d_view);
    st->views = 0;
    Py_CLEAR(st->warm_obj);
    Py_CLEAR(st->warm_d_obj);
    free(st->dbuf);
    free(st->lbuf);
    free(st->flags);
    st->dbuf = st->scene = NULL;
    st->lbuf = NULL;
    st->flags = NULL;
    release_workspace(&st->ws);
}

/* The scene's copy and the layout's arrays (room for every candidate: 3n + 3p rows,
 * 3n + p blocks), carved from three blocks. */
static int step_alloc(Step *st, size_t count)
{
    const size_t nn = (size_t)st->n, pp = (size_t)st->p;
    const size_t mmax = 3 * nn + 3 * pp, bmax = 3 * nn + pp;
    st->dbuf = malloc(sizeof(double) * (count + mmax * nn + 3 * mmax + 5 * bmax + 8));
    st->lbuf = malloc(sizeof(long long) * (5 * bmax + 2 * pp + 7));
    st->flags = calloc(2 * nn + pp + 3, 1);
    if (st->dbuf == NULL || st->lbuf == NULL || st->flags == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    double **dparts[] = {&st->H, &st->b, &st->z, &st->y, &st->blo, &st->bhi, &st->bmu, &st->dirs};
    const size_t dsizes[] = {mmax * nn, mmax, mmax, mmax, bmax, bmax, bmax, 2 * bmax};
    double *d = st->scene = st->dbuf;
    d += count;
    for (int i = 0; i < 8; i++, d++) {
        *dparts[i] = d;
        d += dsizes[i];
    }
    long long **lparts[] = {&st->kind, &st->row, &st->modes, &st->key, &st->partner,
                            &st->pframe, &st->psurf};
    long long *l = st->lbuf;
    for (int i = 0; i < 7; i++, l++) {
        *lparts[i] = l;
        l += i < 5 ? bmax : pp;
    }
    st->stop_lo = st->flags;
    st->stop_hi = st->stop_lo + nn + 1;
    st->active = st->stop_hi + nn + 1;
    return 0;
}

/* The scene copied and cut into its parts, the pairs' frame and surface indices checked. */
static int step_scene(Step *st, PyObject *scene)
{
    const Py_ssize_t n = st->n, F = st->F, p = st->p, S = st->S;
    const Py_ssize_t count = 2 * n + F * n + 2 * p + 14 * S + 12;
    Py_buffer view;
    if (get_array(scene, &view, count, 'd', 0, "scene") != 0)
        return -1;
    if (step_alloc(st, (size_t)count) != 0) {
        PyBuffer_Release(&view);
        return -1;
    }
    memcpy(st->scene, view.buf, sizeof(double) * (size_t)count);
    PyBuffer_Release(&view);
    st->lower = st->scene;
    st->upper = st->lower + n;
    st->lever = st->upper + n;
    const double *pf_d = st->lever + F * n, *ps_d = pf_d + p;
    st->bases_t = ps_d + p;
    st->normals = st->bases_t + 9 * S;
    st->offsets = st->normals + 3 * S;
    st->smu = st->offsets + S;
    st->base_r = st->smu + S;
    st->base_t = st->base_r + 9;
    for (Py_ssize_t k = 0; k < p; k++) {
        st->pframe[k] = (long long)pf_d[k];
        st->psurf[k] = (long long)ps_d[k];
        if (!(pf_d[k] >= 0.0 && pf_d[k] < (double)F && ps_d[k] >= 0.0 && ps_d[k] < (double)S)) {
            PyErr_SetString(PyExc_ValueError, "scene: pair_frame/pair_surface index out of range");
            return -1;
        }
    }
    return 0;
}

/* The warm start (numpy arrays, public): every block ABSENT, hint 0, slip directions (1, 0). */
static int step_warm(Step *st)
{
    const Py_ssize_t n = st->n, p = st->p;
    PyObject *numpy = PyImport_ImportModule("numpy");
    if (numpy == NULL)
        return -1;
    st->warm_obj = PyObject_CallMethod(numpy, "empty", "ns", 3 * n + p + 1, "int64");
    st->warm_d_obj = st->warm_obj == NULL ? NULL
                     : PyObject_CallMethod(numpy, "empty", "((nn))", p, (Py_ssize_t)2);
    Py_DECREF(numpy);
    if (st->warm_d_obj == NULL
        || get_array(st->warm_obj, &st->warm_view, 3 * n + p + 1, 'q', 1, "warm") != 0)
        return -1;
    st->views = 1;
    if (get_array(st->warm_d_obj, &st->warm_d_view, 2 * p, 'd', 1, "warm_d") != 0)
        return -1;
    st->views = 2;
    st->warm_f = st->warm_view.buf;
    st->warm_s = st->warm_f + n;
    st->warm_c = st->warm_s + 2 * n;
    st->hint = st->warm_c + p;
    st->warm_d = st->warm_d_view.buf;
    for (Py_ssize_t i = 0; i < 3 * n + p; i++)
        st->warm_f[i] = ABSENT;
    st->hint[0] = 0;
    for (Py_ssize_t k = 0; k < p; k++) {
        st->warm_d[2 * k] = 1.0;
        st->warm_d[2 * k + 1] = 0.0;
    }
    return 0;
}

static int step_init(PyObject *obj, PyObject *args, PyObject *kwds)
{
    Step *st = (Step *)obj;
    static char *names[] = {"scene", "n", "frames", "pairs", "surfaces", "has_limits", NULL};
    PyObject *scene;
    Py_ssize_t n, F, p, S;
    int has_limits;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "Onnnnp:Step", names, &scene, &n, &F, &p, &S,
                                     &has_limits))
        return -1;
    if (n < 0 || F < 0 || p < 0 || S < 0 || (p > 0 && (F == 0 || S == 0))) {
        PyErr_SetString(PyExc_ValueError, "Step: expected counts n, frames, pairs, surfaces "
                                          ">= 0 (pairs only with frames and surfaces)");
        return -1;
    }
    step_release(st);
    st->n = n;
    st->F = F;
    st->p = p;
    st->S = S;
    st->has_limits = has_limits;
    if (step_scene(st, scene) != 0 || step_warm(st) != 0) {
        step_release(st);
        return -1;
    }
    return 0;
}

static void step_dealloc(PyObject *obj)
{
    step_release((Step *)obj);
    Py_TYPE(obj)->tp_free(obj);
}

static PyObject *step_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    (void)args;
    (void)kwds;
    Step *st = (Step *)type->tp_alloc(type, 0);   /* zeroed: h = 0 until set */
    if (st != NULL) {
        st->max_it = 60;   /* contact_solver.SolverSettings' defaults */
        st->max_sweeps = 3000;
        st->vtol = 1e-10;
        st->ftol = 1e-9;
        st->vectorcall = step_call;
    }
    return (PyObject *)st;
}

/* ---------------------------------------------------------------- FreeStep */

/* FreeStep(inner, head, record, owner): contact_kernel.ContactKernel.step (its Python
 * path, line for line) as one callable, so that a step far from every surface costs the plain
 * stick-slip step plus one C call:
 *
 *   step(tau, out=None): while left > 0: saved = inner.save(); inner.step(tau) (with
 *   out, a row of the kernel's record floats: inner.step(tau, scratch) and the
 *   scratch's head floats copied to out[:head]);
 *   speed = sum |v+_i| of the new current velocity (inner.v) in index order;
 *   left -= speed; if still > 0 that is the step, else owner.spent(tau, out, saved,
 *   speed).  With left <= 0 at the call: owner.checked(tau, out).  Only public names of
 *   StickSlipKernel's step API (v, velocity_buffers, save, step) and of ContactKernel.
 *
 * left (float, read/write): the budget in units of h max L (contact_kernel's _budget).
 * The owner (the ContactKernel holding this object as its step) is held by a weak
 * reference, so that a kernel is freed when its last user lets go (no cycle). */
typedef struct {
    PyObject_HEAD
    PyObject *inner;
    PyObject *inner_step;
    PyObject *owner;     /* weak reference */
    PyObject *scratch;
    Py_ssize_t head, record;   /* the inner step's record and the kernel's, floats */
    double left;
    vectorcallfunc vectorcall;
    /* exports held for the object's life: the scratch and the inner kernel's two
     * velocity buffers (_pair[0][2], _pair[1][2]; they alternate, never reallocated) */
    Py_buffer scratch_view, vel_view[2];
    int views;   /* how many of the three are held */
} FreeStep;

static PyObject *str_v, *str_buffers, *str_save, *str_step, *str_spent, *str_checked;

/* speed = sum |v+_i| (index order, as Python's sum) of the inner kernel's current
 * velocity, inner.v (public): one of the two buffers of inner.velocity_buffers held since
 * __init__ (the kernel swaps them and never replaces them); anything else is refused. */
static int current_speed(FreeStep *self, double *speed)
{
    PyObject *vel = PyObject_GetAttr(self->inner, str_v);
    if (vel == NULL)
        return -1;
    Py_DECREF(vel);   /* only compared, not used: the kernel holds it */
    for (int k = 0; vel != NULL && k < 2; k++)
        if (self->vel_view[k].obj == vel) {
            const double *v = (const double *)self->vel_view[k].buf;
            const Py_ssize_t n = self->vel_view[k].len / (Py_ssize_t)sizeof(double);
            double sum = 0.0;
            for (Py_ssize_t i = 0; i < n; i++)
                sum += fabs(v[i]);
            *speed = sum;
            return 0;
        }
    PyErr_SetString(PyExc_TypeError, "FreeStep: inner.v is not one of the kernel's two "
                                     "velocity buffers");
    return -1;
}

/* owner.<name>(*args) (args[0] is a free slot for the owner); NULL and an error when the
 * owner is gone. */
static PyObject *call_owner(FreeStep *self, PyObject *name, PyObject **args, size_t nargs)
{
    PyObject *owner;
#if PY_VERSION_HEX >= 0x030D0000
    if (PyWeakref_GetRef(self->owner, &owner) < 0)
        return NULL;
#else
    owner = PyWeakref_GetObject(self->owner);   /* borrowed; Py_None once gone */
    if (owner == NULL)
        return NULL;
    if (owner == Py_None)
        owner = NULL;
    else
        Py_INCREF(owner);
#endif
    if (owner == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "FreeStep: its ContactKernel no longer exists");
        return NULL;
    }
    args[0] = owner;
    PyObject *res = PyObject_VectorcallMethod(name, args, nargs, NULL);
    Py_DECREF(owner);
    return res;
}

static PyObject *free_step_call(PyObject *callable, PyObject *const *args, size_t nargsf,
                                PyObject *kwnames)
{
    FreeStep *self = (FreeStep *)callable;
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    Py_ssize_t nkw = kwnames == NULL ? 0 : PyTuple_GET_SIZE(kwnames);
    PyObject *tau, *out = Py_None;
    if (nargs < 1 || nargs + nkw > 2
        || (nkw == 1 && (!PyUnicode_Check(PyTuple_GET_ITEM(kwnames, 0))
                         || PyUnicode_CompareWithASCIIString(PyTuple_GET_ITEM(kwnames, 0),
                                                             "out") != 0))) {
        PyErr_SetString(PyExc_TypeError, "step(tau, out=None)");
        return NULL;
    }
    tau = args[0];
    if (nargs + nkw == 2)
        out = args[1];
    if (!(self->left > 0.0)) {
        PyObject *call[3] = {NULL, tau, out};
        return call_owner(self, str_checked, call, 3);
    }
    Py_buffer dst;   /* checked before the step changes anything */
    if (out != Py_None && get_array(out, &dst, self->record, 'd', 1, "out") != 0)
        return NULL;
    PyObject *carry = PyObject_CallMethodNoArgs(self->inner, str_save);   /* undo token */
    PyObject *res = NULL;
    if (carry != NULL) {
        PyObject *call[2] = {tau, self->scratch};
        res = PyObject_Vectorcall(self->inner_step, call, out == Py_None ? 1 : 2, NULL);
    }
    if (out != Py_None) {
        if (res != NULL)
            memcpy(dst.buf, self->scratch_view.buf, (size_t)self->head * sizeof(double));
        PyBuffer_Release(&dst);
    }
    if (res == NULL) {
        Py_XDECREF(carry);
        return NULL;
    }
    Py_DECREF(res);
    double speed = 0.0;
    if (current_speed(self, &speed) != 0) {
        Py_DECREF(carry);
        return NULL;
    }
    double left = self->left - speed;
    if (left > 0.0) {
        self->left = left;
        Py_DECREF(carry);
        Py_RETURN_NONE;
    }
    PyObject *speed_obj = PyFloat_FromDouble(speed);
    if (speed_obj == NULL) {
        Py_DECREF(carry);
        return NULL;
    }
    PyObject *rest[5] = {NULL, tau, out, carry, speed_obj};
    res = call_owner(self, str_spent, rest, 5);
    Py_DECREF(speed_obj);
    Py_DECREF(carry);
    return res;
}

static PyObject *free_step_unset(PyObject *callable, PyObject *const *args, size_t nargsf,
                                 PyObject *kwnames)
{
    (void)callable; (void)args; (void)nargsf; (void)kwnames;
    PyErr_SetString(PyExc_TypeError, "FreeStep: not initialised");
    return NULL;
}

static int free_step_clear(PyObject *obj)
{
    FreeStep *self = (FreeStep *)obj;
    if (self->views > 0)
        PyBuffer_Release(&self->scratch_view);
    for (int k = 0; k + 1 < self->views; k++)
        PyBuffer_Release(&self->vel_view[k]);
    self->views = 0;
    self->vectorcall = free_step_unset;
    Py_CLEAR(self->inner);
    Py_CLEAR(self->inner_step);
    Py_CLEAR(self->owner);
    Py_CLEAR(self->scratch);
    return 0;
}

static int free_step_init(PyObject *obj, PyObject *args, PyObject *kwds)
{
    FreeStep *self = (FreeStep *)obj;
    static char *names[] = {"inner", "head", "record", "owner", NULL};
    PyObject *inner, *owner;
    Py_ssize_t head, record;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OnnO:FreeStep", names, &inner, &head, &record,
                                     &owner))
        return -1;
    if (head < 1 || record < head) {
        PyErr_SetString(PyExc_ValueError, "FreeStep: 1 <= head <= record expected");
        return -1;
    }
    free_step_clear(obj);
    self->owner = PyWeakref_NewRef(owner, NULL);
    self->inner_step = PyObject_GetAttr(inner, str_step);
    /* the inner kernel's record of one step: numpy.zeros(head) */
    PyObject *numpy = PyImport_ImportModule("numpy");
    self->scratch = numpy == NULL ? NULL : PyObject_CallMethod(numpy, "zeros", "n", head);
    Py_XDECREF(numpy);
    if (self->owner == NULL || self->inner_step == NULL || self->scratch == NULL) {
        free_step_clear(obj);
        return -1;
    }
    if (PyObject_GetBuffer(self->scratch, &self->scratch_view,
                           PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) != 0) {
        free_step_clear(obj);
        return -1;
    }
    self->views = 1;
    PyObject *pair = PyObject_GetAttr(inner, str_buffers);   /* inner.velocity_buffers */
    int wrong = 0;
    for (int k = 0; pair != NULL && PyTuple_Check(pair) && k < 2 && k < PyTuple_GET_SIZE(pair);
         k++) {
        if (PyObject_GetBuffer(PyTuple_GET_ITEM(pair, k), &self->vel_view[k],
                               PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0)
            break;
        self->views++;
        if (!is_kind(&self->vel_view[k], 'd', (Py_ssize_t)sizeof(double))) {
            wrong = 1;
            break;
        }
    }
    Py_XDECREF(pair);
    if (wrong || self->views != 3) {
        PyErr_Clear();
        PyErr_SetString(PyExc_TypeError,
                        "FreeStep: inner.velocity_buffers must be the kernel's two float64 buffers");
        free_step_clear(obj);
        return -1;
    }
    Py_INCREF(inner);
    self->inner = inner;
    self->head = head;
    self->record = record;
    self->left = -INFINITY;
    self->vectorcall = free_step_call;
    return 0;
}

static int free_step_traverse(PyObject *obj, visitproc visit, void *arg)
{
    FreeStep *self = (FreeStep *)obj;
    Py_VISIT(self->inner);
    Py_VISIT(self->inner_step);
    Py_VISIT(self->owner);
    Py_VISIT(self->scratch);
    return 0;
}

static void free_step_dealloc(PyObject *obj)
{
    PyObject_GC_UnTrack(obj);
    free_step_clear(obj);
    Py_TYPE(obj)->tp_free(obj);
}

static PyObject *free_step_new(PyTypeObject *type, PyObject *args, PyObject *kwds)
{
    (void)args;
    (void)kwds;
    FreeStep *self = (FreeStep *)type->tp_alloc(type, 0);
    if (self != NULL) {
        self->left = -INFINITY;
        self->vectorcall = free_step_unset;   /* until __init__ */
    }
    return (PyObject *)self;
}

static PyMemberDef free_step_members[] = {
    {"left", T_DOUBLE, offsetof(FreeStep, left), 0,
     "the budget in units of h max L (<= 0: the next step checks contacts)"},
    {NULL, 0, 0, 0, NULL},
};

static PyTypeObject FreeStepType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "armdyn_ros.core.simulation._native_contact.FreeStep",
    .tp_basicsize = sizeof(FreeStep),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_GC | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_doc = "FreeStep(inner, head, record, owner): ContactKernel.step compiled (see this "
              "file).",
    .tp_new = free_step_new,
    .tp_init = free_step_init,
    .tp_dealloc = free_step_dealloc,
    .tp_traverse = free_step_traverse,
    .tp_clear = free_step_clear,
    .tp_call = PyVectorcall_Call,
    .tp_vectorcall_offset = offsetof(FreeStep, vectorcall),
    .tp_members = free_step_members,
};

static PyMemberDef step_members[] = {
    {"h", T_DOUBLE, offsetof(Step, h), 0, "the step (s); set before the first call"},
    {"max_iterations", T_INT, offsetof(Step, max_it), 0,
     "active-set mode switches (contact_solver.SolverSettings)"},
    {"max_sweeps", T_INT, offsetof(Step, max_sweeps), 0, "projected Gauss-Seidel sweeps"},
    {"velocity_tol", T_DOUBLE, offsetof(Step, vtol), 0, "relative to 1 + max |c|"},
    {"force_tol", T_DOUBLE, offsetof(Step, ftol), 0, "relative to 1 + max |z|"},
    {"warm", T_OBJECT, offsetof(Step, warm_obj), READONLY,
     "int64 [friction modes n, stop modes 2n, pair modes p, hint 1], -9 where absent "
     "(in/out, the caller may reset it)"},
    {"warm_d", T_OBJECT, offsetof(Step, warm_d_obj), READONLY,
     "float64 (pairs, 2): the pairs' slip directions (in/out)"},
    {"n", T_PYSSIZET, offsetof(Step, n), READONLY, "joints"},
    {"frames", T_PYSSIZET, offsetof(Step, F), READONLY, "contact frames"},
    {"pairs", T_PYSSIZET, offsetof(Step, p), READONLY, "(frame, surface) pairs"},
    {"surfaces", T_PYSSIZET, offsetof(Step, S), READONLY, "contact surfaces"},
    {NULL, 0, 0, 0, NULL},
};

static PyTypeObject StepType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "armdyn_ros.core.simulation._native_contact.Step",
    .tp_basicsize = sizeof(Step),
    .tp_flags = Py_TPFLAGS_DEFAULT | Py_TPFLAGS_HAVE_VECTORCALL,
    .tp_doc = "Step(scene, n, frames, pairs, surfaces, has_limits): one contact step of a "
              "kernel, its constants bound once;\n" STEP_SIGNATURE " -> (status, budget) "
              "(see this file).",
    .tp_new = step_new,
    .tp_init = step_init,
    .tp_dealloc = step_dealloc,
    .tp_call = PyVectorcall_Call,
    .tp_vectorcall_offset = offsetof(Step, vectorcall),
    .tp_members = step_members,
};

/* ---------------------------------------------------------------- free_velocity */

/* free_velocity(minv, rhs, v, h, u_out): the inputs of a step's problem from M^-1 and
 * the joint torque without reaction (rhs = tau - B v - b(q, v) + sum J^T w): minv scaled
 * in place to hW = h minv, u_out = v + hW rhs (the end velocity without any reaction). */
static PyObject *free_velocity(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "free_velocity: expected 5 arguments, got %zd", nargs);
        return NULL;
    }
    const double h = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred())
        return NULL;
    const Py_ssize_t n = length_of(args[2], sizeof(double));
    if (n < 0)
        return NULL;
    Views vs = {.count = 0};
    double *A = view_of(&vs, args[0], n * n, 'd', 1, "minv");
    const double *rhs = A ? view_of(&vs, args[1], n, 'd', 0, "rhs") : NULL;
    const double *v = rhs ? view_of(&vs, args[2], n, 'd', 0, "v") : NULL;
    double *u = v ? view_of(&vs, args[4], n, 'd', 1, "u_out") : NULL;
    if (u != NULL)
        for (Py_ssize_t i = 0; i < n; i++) {
            double acc = 0.0;
            double *Ai = A + i * n;
            for (Py_ssize_t j = 0; j < n; j++) {
                Ai[j] *= h;
                acc += Ai[j] * rhs[j];
            }
            u[i] = v[i] + acc;
        }
    release_all(&vs);
    if (u == NULL)
        return NULL;
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"solve", (PyCFunction)(void (*)(void))solve, METH_FASTCALL,
     "solve(a, h, u, b, kinds, rows, lo, hi, mu, modes, dirs, max_iterations, max_sweeps,\n"
     "      velocity_tol, force_tol, hint, z_out, y_out, vp_out, r_out, tc_out) -> status\n\n"
     "The step's constraint problem of armdyn_ros.core.simulation.contact_solver (see this file)."},
    {"free_velocity", (PyCFunction)(void (*)(void))free_velocity, METH_FASTCALL,
     "free_velocity(minv, rhs, v, h, u_out) -> None\n\n"
     "minv scaled in place to h minv; u_out = v + h minv rhs (see this file)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native_contact",
    "Compiled per-step constraint solve of armdyn_ros.core.simulation.contact_solver.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__native_contact(void)
{
    str_v = PyUnicode_InternFromString("v");
    str_buffers = PyUnicode_InternFromString("velocity_buffers");
    str_save = PyUnicode_InternFromString("save");
    str_step = PyUnicode_InternFromString("step");
    str_spent = PyUnicode_InternFromString("spent");
    str_checked = PyUnicode_InternFromString("checked");
    if (str_v == NULL || str_buffers == NULL || str_save == NULL || str_step == NULL
        || str_spent == NULL || str_checked == NULL)
        return NULL;
    if (PyType_Ready(&FreeStepType) < 0 || PyType_Ready(&StepType) < 0)
        return NULL;
    PyObject *mod = PyModule_Create(&module);
    if (mod == NULL)
        return NULL;
    Py_INCREF(&FreeStepType);
    if (PyModule_AddObject(mod, "FreeStep", (PyObject *)&FreeStepType) < 0) {
        Py_DECREF(&FreeStepType);
        Py_DECREF(mod);
        return NULL;
    }
    Py_INCREF(&StepType);
    if (PyModule_AddObject(mod, "Step", (PyObject *)&StepType) < 0) {
        Py_DECREF(&StepType);
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
