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
 * step(a, u, x, v, mu, jac, pos, scene, bias, warm, warm_d, vp_out, xp_out, res_out,
 *      record_out, frames, pairs, surfaces, has_limits, h, free_check,
 *      max_iterations, max_sweeps, velocity_tol, force_tol) -> (status, budget)
 *
 * One contact step of armdyn_ros.core.simulation.contact_kernel after its Pinocchio calls
 * (n joints, F frames, p = F S pairs frame-major, S surfaces; Pinocchio
 * velocity order; world frame):
 * a (n x n) hW; u, x, v, mu (n): free end velocity, start angles and
 * velocities, dry-friction magnitudes (a BOX row for every mu > 0); jac
 * (F x 6 x n) frame Jacobians (LOCAL_WORLD_ALIGNED, linear rows first); pos
 * (F x 3) frame origins; scene: [lower n, upper n, lever bounds F x n, pair
 * frame p, pair surface p, plane bases^T 9 S, normals 3 S, offsets S, mu S,
 * base rotation 9, base translation 3]; bias (F x 3) the origins' curvature
 * accelerations; warm (int64, in/out) [friction modes n, stop modes 2n (2i
 * lower, 2i+1 upper), pair modes p, hint 1], -9 where a block was not in the
 * last solved layout, warm_d (p x 2) slip directions; vp_out, xp_out (n): v+
 * and q+ (stuck joints exactly at rest, a joint on a held stop exactly on the limit
 * with v+ = -+distance/h, the held row's own velocity);
 * res_out: [r n, tc n, gaps p, reach F, states p, forces 3p (world), residual 1 (the
 * last sweep's largest change of a status-5 answer, m/s or rad/s; else 0), curvature
 * bound 1 (contact_kernel._end_bias, before the stuck joints are set to rest)];
 * record_out (6n + 8p or None): contact_kernel's record.  Candidates: a stop
 * when x + min/max(h u, 0) reaches it, a pair when gap - h L max(|u|,|v|) <= 0,
 * both grown with the end velocities until they hold (as the Python path).
 * status as solve's, and 4: no pair within reach at the start while
 * free_check (nothing written but gaps and reach: the caller tries a free
 * step).  budget: the smallest gap minus the largest reach of the step.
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
    double *save = malloc(sizeof(double) * (2 * (size_t)m + 2 * (size_t)nb + 1));
    long long *msave = malloc(sizeof(long long) * ((size_t)nb + 1));
    if (save == NULL || msave == NULL) {
        free(save);
        free(msave);
        return 0;
    }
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
    free(save);
    free(msave);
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
    long long *seen = malloc(sizeof(long long) * ((size_t)(CYCLE_MEMORY + 2) * nb + 1));
    double *before_dirs = malloc(sizeof(double) * (2 * (size_t)nb + 1));
    if (seen == NULL || before_dirs == NULL) {
        free(seen);
        free(before_dirs);
        return -3;
    }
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
            if (pr->singular) {
                free(seen);
                free(before_dirs);
                return -1;
            }
            have_z = 1;
            const double ftol = ftol_rel * (1.0 + max_abs(z, m));
            memcpy(before, pr->modes, sizeof(long long) * (size_t)nb);
            memcpy(before_dirs, pr->dirs, sizeof(double) * 2 * (size_t)nb);
            if (switch_modes(pr, z, y, vtol, ftol)) {
                free(seen);
                free(before_dirs);
                if (attempt)
                    without_compliance(pr, D, z, y, vtol, ftol_rel);
                return attempt;
            }
            break_cycle(pr, before, before_dirs, seen, it + 1, probe);
        }
    }
    free(seen);
    free(before_dirs);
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
    double *zsave = malloc(sizeof(double) * 2 * (size_t)m);
    if (zsave == NULL)
        return -1;
    memcpy(zsave, zs, sizeof(double) * (size_t)m);
    memcpy(zsave + m, ys, sizeof(double) * (size_t)m);
    modes_of(pr, zsave, zsave + m, 100 * vtol, ftol);
    for (int it = 0; it < 4; it++) {
        pair_stops(pr);
        linear(pr, z, y);
        if (pr->singular) {
            free(zsave);
            return -1;
        }
        ftol = ftol_rel * (1.0 + max_abs(z, m));
        if (switch_modes(pr, z, y, vtol, ftol)) {
            free(zsave);
            without_compliance(pr, D, z, y, vtol, ftol_rel);
            return 2;
        }
    }
    /* the polish on D itself (with the compliance a held stop's y = -eps z can flip
     * the sliding friction of its joint back and forth) */
    modes_of(pr, zsave, zsave + m, 100 * vtol, ftol);
    memcpy(z, zsave, sizeof(double) * (size_t)m);
    memcpy(y, zsave + m, sizeof(double) * (size_t)m);
    free(zsave);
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

/* The whole problem from hW (a), H, u, b: D, c, the solve, v+, r, tc.  Returns the
 * status of the module doc, or -3 when out of memory (no Python error set). */
static int solve_core(int n, int m, int nb, const double *A, const double *H, const double *u,
                      const double *b, const long long *kind, const long long *row,
                      const double *lo, const double *hi, const double *mu, long long *modes,
                      const long long *partner,
                      double *dirs, int max_it, int max_sweeps, double vtol, double ftol,
                      int hint, double *z, double *y, double *vp, double *rr, double *tc,
                      double *residual)
{
    const size_t mm = (size_t)m, nn = (size_t)n;
    const size_t doubles = mm * nn + 5 * mm * mm + 18 * mm + 2 * (size_t)nb + 8;
    const size_t ints = mm * 6 + (size_t)nb + 8;
    double *work = malloc(sizeof(double) * doubles);
    int *iwork = malloc(sizeof(int) * ints);
    long long *gm = malloc(sizeof(long long) * ((size_t)nb + 1));
    int status = -3;
    if (work != NULL && iwork != NULL && gm != NULL) {
        double *AHt = work;                 /* n x m */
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
    free(work);
    free(iwork);
    free(gm);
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
            const int status = solve_core((int)n, (int)m, (int)nb, A, H, u, b, kind, row, lo, hi,
                                          mu, modes, NULL, dirs, (int)max_it, (int)max_sweeps, vtol,
                                          ftol, (int)hint, z, y, vp, rr, tc, &resid);
            result = status == -3 ? PyErr_NoMemory() : PyLong_FromLong(status);
        }
    }
    release_all(&vs);
    return result;
}

#define ABSENT (-9)
#define STEP_ARGS 25

/* step(...): the step's problem from the Pinocchio quantities (see contact_kernel). */
static PyObject *step(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != STEP_ARGS) {
        PyErr_Format(PyExc_TypeError, "step: expected %d arguments, got %zd", STEP_ARGS, nargs);
        return NULL;
    }
    const Py_ssize_t F = PyLong_AsSsize_t(args[15]);
    const Py_ssize_t p = PyLong_AsSsize_t(args[16]);
    const Py_ssize_t S = PyLong_AsSsize_t(args[17]);
    const int has_limits = PyObject_IsTrue(args[18]);
    const double h = PyFloat_AsDouble(args[19]);
    const int free_check = PyObject_IsTrue(args[20]);
    const long max_it = PyLong_AsLong(args[21]);
    const long max_sweeps = PyLong_AsLong(args[22]);
    const double vtol = PyFloat_AsDouble(args[23]);
    const double ftol = PyFloat_AsDouble(args[24]);
    if (PyErr_Occurred() || has_limits < 0 || free_check < 0)
        return NULL;
    const Py_ssize_t n = length_of(args[1], sizeof(double));
    if (n < 0)
        return NULL;
    if (F < 0 || p < 0 || S < 0 || (p > 0 && (F == 0 || S == 0))) {
        PyErr_SetString(PyExc_ValueError, "frames, pairs, surfaces: expected counts >= 0");
        return NULL;
    }
    Views vs = {.count = 0};
    const double *A = view_of(&vs, args[0], n * n, 'd', 0, "a");
    const double *u = A ? view_of(&vs, args[1], n, 'd', 0, "u") : NULL;
    const double *x = u ? view_of(&vs, args[2], n, 'd', 0, "x") : NULL;
    const double *v = x ? view_of(&vs, args[3], n, 'd', 0, "v") : NULL;
    const double *jmu = v ? view_of(&vs, args[4], n, 'd', 0, "mu") : NULL;
    const double *jac = jmu ? view_of(&vs, args[5], F * 6 * n, 'd', 0, "jac") : NULL;
    const double *pos = jac ? view_of(&vs, args[6], F * 3, 'd', 0, "pos") : NULL;
    const double *stat = pos ? view_of(&vs, args[7], 2 * n + F * n + 2 * p + 14 * S + 12, 'd',
                                       0, "scene") : NULL;
    const double *bias = stat ? view_of(&vs, args[8], F * 3, 'd', 0, "bias") : NULL;
    long long *warm = bias ? view_of(&vs, args[9], 3 * n + p + 1, 'q', 1, "warm") : NULL;
    double *warm_d = warm ? view_of(&vs, args[10], 2 * p, 'd', 1, "warm_d") : NULL;
    double *vp = warm_d ? view_of(&vs, args[11], n, 'd', 1, "vp_out") : NULL;
    double *xp = vp ? view_of(&vs, args[12], n, 'd', 1, "xp_out") : NULL;
    double *res = xp ? view_of(&vs, args[13], 2 * n + 5 * p + F + 2, 'd', 1, "res_out") : NULL;
    double *record = NULL;
    if (res != NULL && args[14] != Py_None)
        record = view_of(&vs, args[14], 6 * n + 8 * p, 'd', 1, "record_out");
    if (res == NULL || (record == NULL && args[14] != Py_None)) {
        release_all(&vs);
        return NULL;
    }
    const double *lower = stat, *upper = stat + n, *lever = stat + 2 * n;
    const double *pf_d = lever + F * n, *ps_d = pf_d + p, *bases_t = ps_d + p;
    const double *normals = bases_t + 9 * S, *offsets = normals + 3 * S, *smu = offsets + S;
    const double *base_r = smu + S, *base_t = base_r + 9;
    long long *warm_f = warm, *warm_s = warm + n, *warm_c = warm + 3 * n, *hint = warm_c + p;
    double *rr = res, *tc = res + n, *gaps = res + 2 * n, *reach = gaps + p;
    double *state = reach + F, *force = state + p, *resid = force + 3 * p;
    *resid = 0.0;
    resid[1] = 0.0;
    long long *pframe = malloc(sizeof(long long) * ((size_t)p + 1));
    long long *psurf = malloc(sizeof(long long) * ((size_t)p + 1));
    if (pframe == NULL || psurf == NULL) {
        free(pframe);
        free(psurf);
        release_all(&vs);
        return PyErr_NoMemory();
    }
    for (Py_ssize_t k = 0; k < p; k++) {
        pframe[k] = (long long)pf_d[k];
        psurf[k] = (long long)ps_d[k];
    }
    for (Py_ssize_t k = 0; k < p; k++)
        if (pframe[k] < 0 || pframe[k] >= F || psurf[k] < 0 || psurf[k] >= S) {
            free(pframe);
            free(psurf);
            release_all(&vs);
            PyErr_SetString(PyExc_ValueError, "pair_frame/pair_surface: index out of range");
            return NULL;
        }
    const size_t nn = (size_t)n, pp = (size_t)p;
    const size_t mmax = nn + 2 * nn + 3 * pp, bmax = nn + 2 * nn + pp;
    /* stop candidates per (joint, side): 1 lower, 2 upper; pair candidates */
    unsigned char *stop_lo = calloc(nn + 1, 1), *stop_hi = calloc(nn + 1, 1);
    unsigned char *active = calloc(pp + 1, 1);
    double *H = malloc(sizeof(double) * (mmax * nn + 1));
    double *b = malloc(sizeof(double) * (mmax + 1));
    double *z = malloc(sizeof(double) * (mmax + 1));
    double *y = malloc(sizeof(double) * (mmax + 1));
    double *blo = malloc(sizeof(double) * (bmax + 1));
    double *bhi = malloc(sizeof(double) * (bmax + 1));
    double *bmu = malloc(sizeof(double) * (bmax + 1));
    double *dirs = malloc(sizeof(double) * (2 * bmax + 1));
    long long *kind = malloc(sizeof(long long) * (bmax + 1));
    long long *row = malloc(sizeof(long long) * (bmax + 1));
    long long *modes = malloc(sizeof(long long) * (bmax + 1));
    long long *key = malloc(sizeof(long long) * (bmax + 1));   /* joint, stop 2i+side, pair */
    long long *partner = malloc(sizeof(long long) * (bmax + 1));   /* contact_solver.Block */
    int status = -3;
    if (stop_lo && stop_hi && active && H && b && z && y && blo && bhi && bmu && dirs && kind
        && row && modes && key && partner) {
        if (has_limits)
            for (size_t i = 0; i < nn; i++) {
                const double hu = h * u[i];
                if (x[i] + fmin(hu, 0.0) <= lower[i]) stop_lo[i] = 1;
                if (x[i] + fmax(hu, 0.0) >= upper[i]) stop_hi[i] = 1;
            }
        for (Py_ssize_t f = 0; f < F; f++) {
            double acc = 0.0;
            for (size_t j = 0; j < nn; j++)
                acc += lever[f * n + j] * fmax(fabs(u[j]), fabs(v[j]));
            reach[f] = acc * h;
        }
        int any = 0;
        for (size_t k = 0; k < pp; k++) {
            const double *pf = pos + 3 * pframe[k], *nv = normals + 3 * psurf[k];
            gaps[k] = pf[0] * nv[0] + pf[1] * nv[1] + pf[2] * nv[2] - offsets[psurf[k]];
            if (gaps[k] - reach[pframe[k]] <= 0.0) {
                active[k] = 1;
                any = 1;
            }
        }
        int m = 0, nb = 0;
        status = 4;   /* no pair within reach at the start: the caller tries a free step */
        if (!any && free_check)
            goto finish;
        for (;;) {
            /* the layout: friction boxes, stops (joint-major, lower first), pairs */
            m = 0;
            nb = 0;
            for (size_t i = 0; i < nn; i++)
                if (jmu[i] > 0.0) {
                    for (size_t j = 0; j < nn; j++) H[m * nn + j] = 0.0;
                    H[m * nn + i] = 1.0;
                    b[m] = 0.0;
                    kind[nb] = BOX; row[nb] = m; blo[nb] = -jmu[i]; bhi[nb] = jmu[i];
                    bmu[nb] = 0.0; key[nb] = (long long)i; partner[nb] = -1;
                    modes[nb] = warm_f[i] != ABSENT ? warm_f[i]
                                : (v[i] == 0.0 ? 0 : (v[i] > 0.0 ? 1 : -1));
                    dirs[2 * nb] = 1.0; dirs[2 * nb + 1] = 0.0;
                    m++; nb++;
                }
            for (size_t i = 0; i < nn; i++)
                for (int side = 0; side < 2; side++) {
                    if (!(side ? stop_hi[i] : stop_lo[i]))
                        continue;
                    for (size_t j = 0; j < nn; j++) H[m * nn + j] = 0.0;
                    H[m * nn + i] = side ? -1.0 : 1.0;   /* -side e_i, side = -1 / +1 */
                    const double dist = side ? upper[i] - x[i] : x[i] - lower[i];
                    b[m] = fmax(dist, 0.0) / h;
                    kind[nb] = UNI; row[nb] = m; blo[nb] = bhi[nb] = bmu[nb] = 0.0;
                    key[nb] = 2 * (long long)i + side;
                    partner[nb] = -1;
                    for (int bl = 0; bl < nb; bl++)   /* the friction block of joint i */
                        if (kind[bl] == BOX && key[bl] == (long long)i)
                            partner[nb] = 2 * (long long)bl + side;
                    modes[nb] = warm_s[2 * i + side] != ABSENT ? warm_s[2 * i + side]
                                : (b[m] == 0.0 ? 1 : 0);
                    dirs[2 * nb] = 1.0; dirs[2 * nb + 1] = 0.0;
                    m++; nb++;
                }
            for (size_t k = 0; k < pp; k++) {
                if (!active[k])
                    continue;
                const long long f = pframe[k], s = psurf[k];
                const double *bt = bases_t + 9 * s, *J = jac + (size_t)f * 6 * nn;   /* linear rows */
                for (int t = 0; t < 3; t++)
                    for (size_t j = 0; j < nn; j++)
                        H[(m + t) * nn + j] = bt[3 * t] * J[j] + bt[3 * t + 1] * J[nn + j]
                                              + bt[3 * t + 2] * J[2 * nn + j];
                const double *nv = normals + 3 * s, *bv = bias + 3 * f;
                b[m] = 0.0;
                b[m + 1] = 0.0;
                b[m + 2] = gaps[k] / h + 0.5 * h * (nv[0] * bv[0] + nv[1] * bv[1] + nv[2] * bv[2]);
                kind[nb] = CONE; row[nb] = m; partner[nb] = -1; blo[nb] = bhi[nb] = 0.0; bmu[nb] = smu[s];
                key[nb] = (long long)k;
                if (warm_c[k] != ABSENT) {
                    modes[nb] = warm_c[k];
                    dirs[2 * nb] = warm_d[2 * k]; dirs[2 * nb + 1] = warm_d[2 * k + 1];
                } else {
                    modes[nb] = gaps[k] <= 0.0 ? STICK : SEP;
                    dirs[2 * nb] = 1.0; dirs[2 * nb + 1] = 0.0;
                }
                m += 3; nb++;
            }
            if (m == 0) {
                for (size_t i = 0; i < nn; i++) { vp[i] = u[i]; rr[i] = 0.0; tc[i] = 0.0; }
                status = 0;
            } else {
                status = solve_core((int)n, m, nb, A, H, u, b, kind, row, blo, bhi, bmu, modes,
                                    partner, dirs, (int)max_it, (int)max_sweeps, vtol, ftol,
                                    (int)hint[0], z, y, vp, rr, tc, resid);
                if (status < 0)
                    break;
                if (status <= 1)
                    hint[0] = status;
                /* the warm start of the next solve: this layout's modes only */
                for (size_t i = 0; i < nn; i++) { warm_f[i] = ABSENT; warm_s[2 * i] = ABSENT;
                                                  warm_s[2 * i + 1] = ABSENT; }
                for (size_t k = 0; k < pp; k++) warm_c[k] = ABSENT;
                for (int bl = 0; bl < nb; bl++) {
                    if (kind[bl] == BOX) warm_f[key[bl]] = modes[bl];
                    else if (kind[bl] == UNI) warm_s[key[bl]] = modes[bl];
                    else {
                        warm_c[key[bl]] = modes[bl];
                        warm_d[2 * key[bl]] = dirs[2 * bl];
                        warm_d[2 * key[bl] + 1] = dirs[2 * bl + 1];
                    }
                }
            }
            /* grow the candidates with the end velocities */
            int grown = 0;
            if (has_limits)
                for (size_t i = 0; i < nn; i++) {
                    const double xpi = x[i] + h * vp[i];
                    if (xpi < lower[i] && !stop_lo[i]) { stop_lo[i] = 1; grown = 1; }
                    else if (xpi > upper[i] && !stop_hi[i]) { stop_hi[i] = 1; grown = 1; }
                }
            for (Py_ssize_t f = 0; f < F; f++) {
                double acc = 0.0;
                for (size_t j = 0; j < nn; j++)
                    acc += lever[f * n + j] * fabs(vp[j]);
                reach[f] = fmax(reach[f], h * acc);
            }
            for (size_t k = 0; k < pp; k++)
                if (!active[k] && gaps[k] - reach[pframe[k]] <= 0.0) { active[k] = 1; grown = 1; }
            if (!grown)
                break;
            status = -4;   /* grown: the loop continues */
        }
        if (status >= 0) {
            /* contact_kernel._end_bias's bound: h^2 max L sum|v+ - v| (sum|v| + sum|v+|) */
            double lmax = 0.0, change = 0.0, speed = 0.0;
            for (Py_ssize_t k = 0; k < F * n; k++)
                lmax = fmax(lmax, lever[k]);
            for (size_t i = 0; i < nn; i++) {
                change += fabs(vp[i] - v[i]);
                speed += fabs(v[i]) + fabs(vp[i]);
            }
            resid[1] = h * h * lmax * change * speed;
            for (size_t i = 0; i < nn; i++)
                xp[i] = vp[i] * h + x[i];
            for (size_t k = 0; k < pp; k++) {
                state[k] = (double)SEP;
                force[3 * k] = force[3 * k + 1] = force[3 * k + 2] = 0.0;
            }
            for (int bl = 0; bl < nb; bl++) {
                const long long kk = key[bl];
                if (kind[bl] == BOX) {
                    if (modes[bl] == 0) { vp[kk] = 0.0; xp[kk] = x[kk]; }
                } else if (kind[bl] == UNI) {
                    if (modes[bl] == 1) {   /* held: y = -+v+ + b = 0 exactly, on the limit */
                        xp[kk / 2] = kk % 2 ? upper[kk / 2] : lower[kk / 2];
                        vp[kk / 2] = kk % 2 ? b[row[bl]] : -b[row[bl]];
                    }
                } else if (modes[bl] != SEP) {
                    const double *bt = bases_t + 9 * psurf[kk], *zc = z + row[bl];
                    state[kk] = (double)modes[bl];
                    for (int t = 0; t < 3; t++)   /* bases = bases_t^T */
                        force[3 * kk + t] = bt[t] * zc[0] + bt[3 + t] * zc[1] + bt[6 + t] * zc[2];
                }
            }
            if (record != NULL) {   /* the kernel record (contact_kernel's module doc) */
                double *o = record;
                for (size_t i = 0; i < nn; i++) {
                    o[i] = x[i]; o[nn + i] = v[i]; o[2 * nn + i] = vp[i]; o[3 * nn + i] = rr[i];
                    o[4 * nn + i] = jmu[i]; o[5 * nn + i] = tc[i];
                }
                o += 6 * nn;
                for (size_t k = 0; k < pp; k++, o += 8) {
                    const double *pf = pos + 3 * pframe[k], *fk = force + 3 * k;
                    o[0] = state[k];
                    for (int j = 0; j < 3; j++) {
                        /* base frame: (p - t) R and f R (row vector times R) */
                        o[1 + j] = (pf[0] - base_t[0]) * base_r[j] + (pf[1] - base_t[1]) * base_r[3 + j]
                                   + (pf[2] - base_t[2]) * base_r[6 + j];
                        o[4 + j] = fk[0] * base_r[j] + fk[1] * base_r[3 + j] + fk[2] * base_r[6 + j];
                    }
                    o[7] = gaps[k];
                }
            }
        }
    }
finish:
    free(stop_lo); free(stop_hi); free(active); free(H); free(b); free(z); free(y);
    free(blo); free(bhi); free(bmu); free(dirs); free(kind); free(row); free(modes); free(key);
    free(partner);
    double budget = INFINITY, far = 0.0;
    if (status >= 0 && status != 4) {   /* the smallest gap minus the reach of the step */
        for (Py_ssize_t k = 0; k < p; k++)
            budget = fmin(budget, gaps[k]);
        for (Py_ssize_t f = 0; f < F; f++)
            far = fmax(far, reach[f]);
        budget -= far;
    }
    free(pframe);
    free(psurf);
    release_all(&vs);
    if (status == -3)
        return PyErr_NoMemory();
    return Py_BuildValue("(id)", status, budget);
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
    {"step", (PyCFunction)(void (*)(void))step, METH_FASTCALL,
     "step(a, u, x, v, mu, jac, pos, scene, bias, warm, warm_d, vp_out, xp_out, res_out,\n"
     "     record_out, frames, pairs, surfaces, has_limits, h, free_check, max_iterations,\n"
     "     max_sweeps, velocity_tol, force_tol) -> (status, budget)\n\n"
     "One contact step's problem, candidates grown, solved and applied (see this file)."},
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
    if (PyType_Ready(&FreeStepType) < 0)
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
    return mod;
}
