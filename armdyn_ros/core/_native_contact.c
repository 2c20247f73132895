/*
 * The per-step constraint problem of armdyn_ros.core.contact_solver in one compiled call.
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
 * solution itself (polish failed), -1 a singular linear solve whose minimum-norm
 * solution did not converge (the caller solves the step with the Python
 * implementation), -2 not converged within the limits.
 *
 * The algorithm is contact_solver.solve's, line for line (active set with the
 * exact direction of one sliding contact by Illinois regula falsi on log
 * lambda, a damped fixed point for several, the compliance retry, PGS and the
 * polish); the dense solves are LU with partial pivoting, a singular one (a
 * pivot <= 1e-12 of the largest entry, or a failed residual check) the
 * minimum-norm least-squares solution by one-sided Jacobi SVD, as numpy's
 * lstsq (rcond 1e-12), so results agree with the Python path to rounding.
 *
 * Plain C99 + the CPython API.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdlib.h>
#include <string.h>

enum { BOX = 0, UNI = 1, CONE = 2 };
enum { SEP = 0, STICK = 1, SLIDE = 2 };

/* ------------------------------------------------------------------ problem */

typedef struct {
    int m, nb;
    const double *D;        /* m x m (the attempt's, compliance included) */
    const double *c;        /* m */
    const long long *kind, *row;
    const double *lo, *hi, *mu;
    long long *modes;
    double *dirs;           /* nb x 2 */
    int singular;           /* set when a dense solve failed its residual check */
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

/* K w = rhs (k x k, nr right-hand sides, row-major k x nr) by LU with partial
 * pivoting.  Numerically singular K (a pivot <= 1e-12 of K's largest entry, or a
 * result failing |K w - rhs| <= 1e-9 (1 + max|rhs|)) as contact_solver._solve_lin:
 * the minimum-norm solution; pr->singular is set if that does not converge (the
 * caller then leaves the step to the Python implementation). */
static void solve_lin(Problem *pr, const double *K, const double *rhs, double *w, int k, int nr)
{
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
    solve_lin(pr, pr->K, pr->rhs, pr->w, k, 3);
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
        solve_lin(pr, pr->K, pr->rhs, pr->w, k, 1);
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
        solve_lin(pr, pr->K, pr->rhs, pr->w, k, 1);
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
                if (z[r] >= -ftol) continue;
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
                else continue;
            }
        }
        ok = 0;
    }
    return ok;
}

/* contact_solver._pgs on pr->D (compliance included); z in/out, y out. 1 if converged. */
static int pgs(Problem *pr, double *z, double *y, int sweeps, double tol)
{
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
    for (int a = 0; a < 2; a++) {
        const int attempt = order[a];
        pr->D = attempt ? Dx : D;
        memcpy(pr->modes, guess_modes, sizeof(long long) * (size_t)nb);
        memcpy(pr->dirs, guess_dirs, sizeof(double) * 2 * (size_t)nb);
        for (int it = 0; it < max_it; it++) {
            linear(pr, z, y);
            if (pr->singular)
                return -1;
            have_z = 1;
            const double ftol = ftol_rel * (1.0 + max_abs(z, m));
            if (switch_modes(pr, z, y, vtol, ftol))
                return attempt;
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
    if (!pgs(pr, zp, yp, max_sweeps, 1e-11 * (1.0 + max_abs(pr->c, m))))
        return -2;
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
        linear(pr, z, y);
        if (pr->singular) {
            free(zsave);
            return -1;
        }
        ftol = ftol_rel * (1.0 + max_abs(z, m));
        if (switch_modes(pr, z, y, vtol, ftol)) {
            free(zsave);
            return 2;
        }
    }
    modes_of(pr, zsave, zsave + m, 100 * vtol, ftol);
    memcpy(z, zsave, sizeof(double) * (size_t)m);
    memcpy(y, zsave + m, sizeof(double) * (size_t)m);
    free(zsave);
    return 3;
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

#define NARGS 21

static PyObject *solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != NARGS) {
        PyErr_Format(PyExc_TypeError, "solve: expected %d arguments, got %zd", NARGS, nargs);
        return NULL;
    }
    static const char *names[] = {"a", "h", "u", "b", "kinds", "rows", "lo", "hi", "mu",
                                  "modes", "dirs"};
    Py_buffer views[11];
    int got = 0;
    PyObject *result = NULL;
    const long max_it = PyLong_AsLong(args[11]);
    const long max_sweeps = PyLong_AsLong(args[12]);
    const double vtol = PyFloat_AsDouble(args[13]);
    const double ftol = PyFloat_AsDouble(args[14]);
    const long hint = PyLong_AsLong(args[15]);
    if (PyErr_Occurred())
        return NULL;
    /* sizes from u, b and kinds */
    Py_buffer probe;
    Py_ssize_t n, m, nb;
    if (PyObject_GetBuffer(args[2], &probe, PyBUF_ND) != 0) return NULL;
    n = probe.len / (Py_ssize_t)sizeof(double); PyBuffer_Release(&probe);
    if (PyObject_GetBuffer(args[3], &probe, PyBUF_ND) != 0) return NULL;
    m = probe.len / (Py_ssize_t)sizeof(double); PyBuffer_Release(&probe);
    if (PyObject_GetBuffer(args[4], &probe, PyBUF_ND) != 0) return NULL;
    nb = probe.len / (Py_ssize_t)sizeof(long long); PyBuffer_Release(&probe);
    const Py_ssize_t counts[11] = {n * n, m * n, n, m, nb, nb, nb, nb, nb, nb, 2 * nb};
    const char codes[11] = {'d', 'd', 'd', 'd', 'q', 'q', 'd', 'd', 'd', 'q', 'd'};
    for (; got < 11; got++)
        if (get_array(args[got], &views[got], counts[got], codes[got], got >= 9,
                      names[got]) != 0)
            goto done;
    Py_buffer zv, yv, vv;
    if (get_array(args[16], &zv, m, 'd', 1, "z_out") != 0) goto done;
    if (get_array(args[17], &yv, m, 'd', 1, "y_out") != 0) { PyBuffer_Release(&zv); goto done; }
    Py_buffer rv, tv;
    if (get_array(args[18], &vv, n, 'd', 1, "vp_out") != 0) {
        PyBuffer_Release(&zv); PyBuffer_Release(&yv); goto done;
    }
    if (get_array(args[19], &rv, n, 'd', 1, "r_out") != 0) {
        PyBuffer_Release(&zv); PyBuffer_Release(&yv); PyBuffer_Release(&vv); goto done;
    }
    if (get_array(args[20], &tv, n, 'd', 1, "tc_out") != 0) {
        PyBuffer_Release(&zv); PyBuffer_Release(&yv); PyBuffer_Release(&vv);
        PyBuffer_Release(&rv); goto done;
    }
    const double *A = views[0].buf, *H = views[1].buf, *u = views[2].buf, *b = views[3].buf;
    const long long *rowv = views[5].buf;
    int bad = 0;
    for (Py_ssize_t i = 0; i < nb; i++)
        if (rowv[i] < 0 || rowv[i] + (((const long long *)views[4].buf)[i] == CONE ? 3 : 1) > m)
            bad = 1;
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "rows: a block's rows lie outside the m rows of h");
    } else {
        const size_t mm = (size_t)m, nn = (size_t)n;
        const size_t doubles = mm * nn + 4 * mm * mm + mm + mm + mm + 3 * mm * 5 + 3 * mm + 2 * (size_t)nb + 8;
        const size_t ints = mm * 6 + (size_t)nb + 8;
        double *work = malloc(sizeof(double) * doubles);
        int *iwork = malloc(sizeof(int) * ints);
        long long *gm = malloc(sizeof(long long) * ((size_t)nb + 1));
        if (work == NULL || iwork == NULL || gm == NULL) {
            PyErr_NoMemory();
        } else {
            double *AHt = work;                 /* n x m */
            double *D = AHt + nn * mm;          /* m x m */
            double *Dx = D + mm * mm;
            double *c = Dx + mm * mm;
            double *zfix = c + mm;
            double *cval = zfix + mm;           /* 3 m */
            double *rhs = cval + 3 * mm;
            double *w = rhs + 3 * mm;
            double *Z = w + 3 * mm;
            double *Y = Z + 3 * mm;
            double *lu = Y + 3 * mm;            /* m x m */
            double *Jv = lu + mm * mm;          /* m x m */
            double *sv = Jv + mm * mm;          /* m */
            double *gd = sv + mm;               /* 2 nb */
            double *K = malloc(sizeof(double) * (mm * mm + 1));
            if (K == NULL) {
                PyErr_NoMemory();
            } else {
                for (size_t i = 0; i < nn; i++)
                    for (size_t r = 0; r < mm; r++) {
                        double acc = 0.0;
                        for (size_t j = 0; j < nn; j++)
                            acc += A[i * nn + j] * H[r * nn + j];
                        AHt[i * mm + r] = acc;
                    }
                for (size_t r = 0; r < mm; r++) {
                    for (size_t s = 0; s < mm; s++) {
                        double acc = 0.0;
                        for (size_t j = 0; j < nn; j++)
                            acc += H[r * nn + j] * AHt[j * mm + s];
                        D[r * mm + s] = acc;
                    }
                    double acc = 0.0;
                    for (size_t j = 0; j < nn; j++)
                        acc += H[r * nn + j] * u[j];
                    c[r] = acc + b[r];
                }
                Problem pr = {
                    .m = (int)m, .nb = (int)nb, .D = D, .c = c,
                    .kind = views[4].buf, .row = rowv, .lo = views[6].buf, .hi = views[7].buf,
                    .mu = views[8].buf, .modes = views[9].buf, .dirs = views[10].buf,
                    .singular = 0, .rws = iwork, .ncol = iwork + mm, .cidx = iwork + 2 * mm,
                    .cval = cval, .zfix = zfix, .slides = iwork + 5 * mm, .K = K, .rhs = rhs,
                    .w = w, .lu = lu, .Jv = Jv, .piv_s = sv, .piv = iwork + 5 * mm + nb, .Z = Z, .Y = Y,
                };
                double *z = zv.buf, *y = yv.buf, *vp = vv.buf;
                /* the guess is restored on failure (the Python path starts from it) */
                const int status = solve_problem(&pr, D, Dx, (int)(max_it > 0 ? max_it : 0),
                                                 (int)max_sweeps, vtol, ftol, (int)hint, z, y,
                                                 gm, gd);
                if (status < 0) {
                    memcpy(views[9].buf, gm, sizeof(long long) * (size_t)nb);
                    memcpy(views[10].buf, gd, sizeof(double) * 2 * (size_t)nb);
                } else {
                    double *rr = rv.buf, *tc = tv.buf;
                    for (size_t i = 0; i < nn; i++) {
                        double acc = 0.0;
                        for (size_t r = 0; r < mm; r++)
                            acc += AHt[i * mm + r] * z[r];
                        vp[i] = u[i] + acc;
                        rr[i] = 0.0;
                        tc[i] = 0.0;
                    }
                    for (Py_ssize_t bl = 0; bl < nb; bl++) {
                        const int cone = ((const long long *)views[4].buf)[bl] == CONE;
                        const size_t r0 = (size_t)rowv[bl], r1 = r0 + (cone ? 3 : 1);
                        double *dst = cone ? tc : rr;
                        for (size_t r = r0; r < r1; r++)
                            if (z[r] != 0.0)
                                for (size_t i = 0; i < nn; i++)
                                    dst[i] += H[r * nn + i] * z[r];
                    }
                }
                result = PyLong_FromLong(status);
                free(K);
            }
        }
        free(work);
        free(iwork);
        free(gm);
    }
    PyBuffer_Release(&zv);
    PyBuffer_Release(&yv);
    PyBuffer_Release(&vv);
    PyBuffer_Release(&rv);
    PyBuffer_Release(&tv);
done:
    for (int i = 0; i < got; i++)
        PyBuffer_Release(&views[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"solve", (PyCFunction)(void (*)(void))solve, METH_FASTCALL,
     "solve(a, h, u, b, kinds, rows, lo, hi, mu, modes, dirs, max_iterations, max_sweeps,\n"
     "      velocity_tol, force_tol, hint, z_out, y_out, vp_out, r_out, tc_out) -> status\n\n"
     "The step's constraint problem of armdyn_ros.core.contact_solver (see this file)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native_contact",
    "Compiled per-step constraint solve of armdyn_ros.core.contact_solver.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__native_contact(void)
{
    return PyModule_Create(&module);
}
