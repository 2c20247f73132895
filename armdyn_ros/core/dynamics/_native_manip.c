/*
 * The 3x3 part of armdyn_ros.core.dynamics.manipulability in one compiled call.
 *
 * ellipsoids(jv, m_inverse, weights, tolerance, values_out, axes_out)
 *     -> (kinematic_index, dynamic_index, near_singular)
 *
 * jv         3 x n float64 (linear rows of the tip Jacobian, base axes), any strides
 * m_inverse  n x n float64 (M^-1, same joint order), any strides; read in full
 * weights    None or (n,) float64: W diagonal (torque_weighting effort_limits)
 * tolerance  relative eigenvalue threshold of near_singular (SINGULAR_TOLERANCE)
 * values_out 9 float64, C-contiguous, writable: rows velocity, acceleration,
 *            inertia eigenvalues, each ascending (velocity/acceleration clipped
 *            at 0, inertia = lifted inverse of Jv M^-1 Jv^T's eigenvalues)
 * axes_out   27 float64, C-contiguous, writable: three 3x3 matrices (same order)
 *            whose columns are the unit axes matching values_out; the largest-
 *            magnitude component of each column is positive (first one on ties)
 *
 * The three matrices are those of the numpy path: with P = Jv M^-1,
 * velocity Jv Jv^T, acceleration (P W)(P W)^T and Mx^-1 = P Jv^T, whose lower
 * triangle is read (as Eigen's and LAPACK's symmetric solvers do).  Each is
 * diagonalised by cyclic Jacobi rotations (an entry below 1/100 ulp of both
 * diagonal entries, or of the largest entry, counts as zero): backward stable
 * and accurate to a few ulps of the largest eigenvalue, at most 32 sweeps
 * (a 3x3 takes about 3).  Matrices whose largest entry is beyond 2^+-400 are
 * first scaled by an exact power of two, so nothing under- or overflows.
 * A matrix with a NaN or an infinity gives NaN eigenvalues and axes.
 *
 * eigh3(matrix, values_out, vectors_out) is that solver on one symmetric 3x3
 * (any signs), for symmetric_eig3 and the tests.
 *
 * Plain C99 + the CPython API.  Inputs are read element by element through
 * memcpy (any strides, any alignment); the outputs must be contiguous.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <string.h>

#define MAX_JOINTS 64
#define MAX_SWEEPS 32

/* ------------------------------------------------------------------ buffers */

static int is_float64(const Py_buffer *view)
{
    const char *f = view->format;
    if (view->itemsize != (Py_ssize_t)sizeof(double) || f == NULL)
        return 0;
    if (f[0] == '@' || f[0] == '=')
        f++;
    else if (f[0] == '<' || f[0] == '>') {
        const unsigned int probe = 1;
        const int little = *(const unsigned char *)&probe == 1;
        if ((f[0] == '<') != little)
            return 0;
        f++;
    }
    return f[0] == 'd' && f[1] == '\0';
}

/* 0 if `view` holds float64 values; else releases it and raises TypeError. */
static int require_float64(Py_buffer *view, const char *name)
{
    if (is_float64(view))
        return 0;
    PyErr_Format(PyExc_TypeError, "%s: expected float64 values (format 'd'), got '%s'",
                 name, view->format ? view->format : "B");
    PyBuffer_Release(view);
    return -1;
}

/* A read-only float64 view of `obj` with `ndim` dimensions (any strides). */
static int get_input(PyObject *obj, Py_buffer *view, int ndim, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_RECORDS_RO) != 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_TypeError, "%s: expected a float64 array, got %.100s",
                     name, Py_TYPE(obj)->tp_name);
        return -1;
    }
    if (require_float64(view, name) != 0)
        return -1;
    if (view->ndim != ndim) {
        PyErr_Format(PyExc_ValueError, "%s: expected %d dimension(s), got %d",
                     name, ndim, view->ndim);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* A writable C-contiguous float64 view of exactly `count` values. */
static int get_output(PyObject *obj, Py_buffer *view, Py_ssize_t count, const char *name)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | PyBUF_WRITABLE) != 0) {
        PyErr_Clear();
        PyErr_Format(PyExc_ValueError,
                     "%s: expected a writable C-contiguous float64 array of %zd values",
                     name, count);
        return -1;
    }
    if (require_float64(view, name) != 0)
        return -1;
    if (view->len != count * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64 values, got %zd",
                     name, count, view->len / (Py_ssize_t)sizeof(double));
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static double load(const Py_buffer *view, Py_ssize_t i, Py_ssize_t j)
{
    double x;
    const char *p = (const char *)view->buf + i * view->strides[0]
                    + (view->ndim > 1 ? j * view->strides[1] : 0);
    memcpy(&x, p, sizeof x);
    return x;
}

/* ------------------------------------------------------- 3x3 eigensolver */

/* One Jacobi rotation zeroing a[p][q] (p < q) of the symmetric a; v accumulates it. */
static void rotate(double a[3][3], double v[3][3], int p, int q)
{
    const double apq = a[p][q], h = a[q][q] - a[p][p];
    /* t = tan of the angle = sign(h) 2 apq / (|h| + sqrt(h^2 + 4 apq^2)), |t| <= 1; no
     * under/overflow: |entries| <= 2^401 and |apq| > 2^-460 (see eig3's scaling and
     * negligibility test) */
    const double t = (h >= 0.0 ? 2.0 : -2.0) * apq
                     / (fabs(h) + sqrt(h * h + 4.0 * apq * apq));
    const double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
    const int r = 3 - p - q;               /* the third index */
    a[p][p] -= t * apq;
    a[q][q] += t * apq;
    a[p][q] = a[q][p] = 0.0;
    const double arp = a[r][p], arq = a[r][q];
    a[r][p] = a[p][r] = c * arp - s * arq;
    a[r][q] = a[q][r] = s * arp + c * arq;
    for (int k = 0; k < 3; k++) {
        const double vkp = v[k][p], vkq = v[k][q];
        v[k][p] = c * vkp - s * vkq;
        v[k][q] = s * vkp + c * vkq;
    }
}

/* One symmetric 3x3 being diagonalised: a -> diag, v accumulates the rotations. */
typedef struct {
    double a[3][3], v[3][3];
    double scale;                          /* largest |entry| (after scaling) */
    int exponent;                          /* a = m 2^-exponent */
    int active;                            /* 0: done (diagonal, zero or not finite) */
} Jacobi;

/* Start on the symmetric matrix whose lower triangle is m. */
static void jacobi_start(Jacobi *s, double m[3][3])
{
    double scale = 0.0;
    int finite = 1;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j <= i; j++) {
            finite = finite && isfinite(m[i][j]);
            if (fabs(m[i][j]) > scale)
                scale = fabs(m[i][j]);
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            s->v[i][j] = finite ? (double)(i == j) : NAN;
    /* far from 1, scale by an exact power of two (no under/overflow in the rotations);
     * ldexp, not a multiplication: 2^-exponent itself overflows for subnormal entries */
    s->exponent = 0;
    if (finite && scale != 0.0 && (scale < 0x1p-400 || scale > 0x1p400)) {
        frexp(scale, &s->exponent);
        scale = ldexp(scale, -s->exponent);
    }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j <= i; j++)
            s->a[i][j] = s->a[j][i] = !finite ? NAN
                                      : s->exponent ? ldexp(m[i][j], -s->exponent) : m[i][j];
    s->scale = scale;
    s->active = finite && scale != 0.0;
}

/* One Jacobi step on a[p][q]: dropped if negligible next to both diagonal entries or
 * to the largest entry, else rotated to 0.  Returns 1 if it rotated. */
static int jacobi_step(Jacobi *s, int p, int q)
{
    const double apq = s->a[p][q], g = 100.0 * fabs(apq);
    if (apq == 0.0)
        return 0;
    if ((fabs(s->a[p][p]) + g == fabs(s->a[p][p]) && fabs(s->a[q][q]) + g == fabs(s->a[q][q]))
        || s->scale + g == s->scale) {
        s->a[p][q] = s->a[q][p] = 0.0;
        return 0;
    }
    rotate(s->a, s->v, p, q);
    return 1;
}

/* Ascending eigenvalues w and the matching columns of v, canonical signs. */
static void jacobi_finish(const Jacobi *s, double w[3], double v[3][3])
{
    const double d[3] = {s->a[0][0], s->a[1][1], s->a[2][2]};
    int order[3] = {0, 1, 2};              /* insertion sort of three, ascending */
    for (int i = 1; i < 3; i++)
        for (int j = i; j > 0 && d[order[j]] < d[order[j - 1]]; j--) {
            const int tmp = order[j];
            order[j] = order[j - 1];
            order[j - 1] = tmp;
        }
    for (int k = 0; k < 3; k++) {
        const int c = order[k];
        w[k] = s->exponent ? ldexp(d[c], s->exponent) : d[c];
        int big = 0;                       /* first index of the largest |component| */
        for (int i = 1; i < 3; i++)
            if (fabs(s->v[i][c]) > fabs(s->v[big][c]))
                big = i;
        const double sign = s->v[big][c] < 0.0 ? -1.0 : 1.0;
        for (int i = 0; i < 3; i++)
            v[i][k] = sign * s->v[i][c];
    }
}

/* Eigen-decompositions of three symmetric 3x3s (lower triangles m[e]), their sweeps
 * interleaved: the three chains of divisions and square roots overlap in the CPU. */
static void eig3x3(double m[3][3][3], double w[3][3], double v[3][3][3])
{
    Jacobi s[3];
    for (int e = 0; e < 3; e++)
        jacobi_start(&s[e], m[e]);
    /* cyclic sweeps over (0,1), (0,2), (1,2), the three matrices step by step; a matrix
     * is done after a sweep without a rotation */
    static const int P[3] = {0, 0, 1}, Q[3] = {1, 2, 2};
    for (int sweep = 0; sweep < MAX_SWEEPS && (s[0].active || s[1].active || s[2].active);
         sweep++) {
        int rotated[3] = {0, 0, 0};
        for (int k = 0; k < 3; k++)
            for (int e = 0; e < 3; e++)
                if (s[e].active)
                    rotated[e] |= jacobi_step(&s[e], P[k], Q[k]);
        for (int e = 0; e < 3; e++)
            s[e].active = rotated[e];
    }
    for (int e = 0; e < 3; e++)
        jacobi_finish(&s[e], w[e], v[e]);
}

/* ---------------------------------------------------------------- kernel */

static void clip(double w[3])
{
    for (int i = 0; i < 3; i++)
        if (w[i] < 0.0)                    /* NaN stays NaN */
            w[i] = 0.0;
}

static double index_of(const double w[3])
{
    return sqrt(w[0]) * sqrt(w[1]) * sqrt(w[2]);
}

static PyObject *ellipsoids(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 6) {
        PyErr_Format(PyExc_TypeError,
                     "ellipsoids(jv, m_inverse, weights, tolerance, values_out, axes_out): "
                     "expected 6 arguments, got %zd", nargs);
        return NULL;
    }
    const double tolerance = PyFloat_AsDouble(args[3]);
    if (tolerance == -1.0 && PyErr_Occurred())
        return NULL;
    Py_buffer jv, minv, wv, vals, axes;
    const int weighted = args[2] != Py_None;
    PyObject *result = NULL;
    int held = 0;                          /* buffers acquired so far, in this order */
    int held_weights = 0;

    if (get_input(args[0], &jv, 2, "jv") != 0)
        goto done;
    held = 1;
    const Py_ssize_t n = jv.shape[1];
    if (jv.shape[0] != 3 || n < 1 || n > MAX_JOINTS) {
        PyErr_Format(PyExc_ValueError, "jv: expected shape (3, n) with 1 <= n <= %d, got (%zd, %zd)",
                     MAX_JOINTS, jv.shape[0], n);
        goto done;
    }
    if (get_input(args[1], &minv, 2, "m_inverse") != 0)
        goto done;
    held = 2;
    if (minv.shape[0] != n || minv.shape[1] != n) {
        PyErr_Format(PyExc_ValueError, "m_inverse: expected shape (%zd, %zd), got (%zd, %zd)",
                     n, n, minv.shape[0], minv.shape[1]);
        goto done;
    }
    if (weighted) {
        if (get_input(args[2], &wv, 1, "weights") != 0)
            goto done;
        held_weights = 1;
        if (wv.shape[0] != n) {
            PyErr_Format(PyExc_ValueError, "weights: expected %zd values, got %zd", n, wv.shape[0]);
            goto done;
        }
    }
    if (get_output(args[4], &vals, 9, "values_out") != 0)
        goto done;
    held = 3;
    if (get_output(args[5], &axes, 27, "axes_out") != 0)
        goto done;
    held = 4;

    double j[3][MAX_JOINTS], pm[3][MAX_JOINTS], pw[3][MAX_JOINTS];
    for (int r = 0; r < 3; r++)
        for (Py_ssize_t c = 0; c < n; c++)
            j[r][c] = load(&jv, r, c);
    for (int r = 0; r < 3; r++)            /* P = Jv M^-1 */
        for (Py_ssize_t c = 0; c < n; c++)
            pm[r][c] = 0.0;
    for (Py_ssize_t k = 0; k < n; k++)
        for (Py_ssize_t c = 0; c < n; c++) {
            const double mkc = load(&minv, k, c);
            for (int r = 0; r < 3; r++)
                pm[r][c] += j[r][k] * mkc;
        }
    for (int r = 0; r < 3; r++)
        for (Py_ssize_t c = 0; c < n; c++)
            pw[r][c] = weighted ? pm[r][c] * load(&wv, c, 0) : pm[r][c];

    double g[3][3][3];                     /* lower triangles: velocity, acceleration, Mx^-1 */
    for (int r = 0; r < 3; r++)
        for (int s = 0; s <= r; s++) {
            double sv = 0.0, sa = 0.0, sm = 0.0;
            for (Py_ssize_t c = 0; c < n; c++) {
                sv += j[r][c] * j[s][c];
                sa += pw[r][c] * pw[s][c];
                sm += pm[r][c] * j[s][c];
            }
            g[0][r][s] = sv;
            g[1][r][s] = sa;
            g[2][r][s] = sm;
        }

    double w[3][3], vec[3][3][3];
    eig3x3(g, w, vec);
    double *wvel = w[0], *wacc = w[1], *wmob = w[2];
    for (int e = 0; e < 3; e++)
        clip(w[e]);
    /* inertia Mx = (Jv M^-1 Jv^T)^-1: eigenvalues 1/max(lambda, t), t = tolerance lambda_max */
    const double threshold = tolerance * fmax(wmob[2], 1e-300);
    const int singular_mob = wmob[0] < threshold;
    if (singular_mob)
        for (int i = 0; i < 3; i++)
            wmob[i] = fmax(wmob[i], threshold);
    const int near = singular_mob || wvel[0] < tolerance * fmax(wvel[2], 1e-300);

    double *out_v = (double *)vals.buf, *out_a = (double *)axes.buf;
    for (int k = 0; k < 3; k++) {
        out_v[k] = wvel[k];
        out_v[3 + k] = wacc[k];
        out_v[6 + k] = 1.0 / wmob[2 - k];
        for (int i = 0; i < 3; i++) {
            out_a[3 * i + k] = vec[0][i][k];
            out_a[9 + 3 * i + k] = vec[1][i][k];
            out_a[18 + 3 * i + k] = vec[2][i][2 - k];
        }
    }
    result = Py_BuildValue("(ddO)", index_of(wvel), index_of(wacc), near ? Py_True : Py_False);

done:
    if (held >= 4)
        PyBuffer_Release(&axes);
    if (held >= 3)
        PyBuffer_Release(&vals);
    if (held_weights)
        PyBuffer_Release(&wv);
    if (held >= 2)
        PyBuffer_Release(&minv);
    if (held >= 1)
        PyBuffer_Release(&jv);
    return result;
}

static PyObject *eigh3(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    if (nargs != 3) {
        PyErr_Format(PyExc_TypeError,
                     "eigh3(matrix, values_out, vectors_out): expected 3 arguments, got %zd", nargs);
        return NULL;
    }
    Py_buffer mat, vals, vecs;
    if (get_input(args[0], &mat, 2, "matrix") != 0)
        return NULL;
    if (mat.shape[0] != 3 || mat.shape[1] != 3) {
        PyErr_Format(PyExc_ValueError, "matrix: expected shape (3, 3), got (%zd, %zd)",
                     mat.shape[0], mat.shape[1]);
        PyBuffer_Release(&mat);
        return NULL;
    }
    if (get_output(args[1], &vals, 3, "values_out") != 0) {
        PyBuffer_Release(&mat);
        return NULL;
    }
    if (get_output(args[2], &vecs, 9, "vectors_out") != 0) {
        PyBuffer_Release(&vals);
        PyBuffer_Release(&mat);
        return NULL;
    }
    double m[3][3], w[3], v[3][3];
    Jacobi s;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j <= i; j++)
            m[i][j] = load(&mat, i, j);
    jacobi_start(&s, m);
    for (int sweep = 0; sweep < MAX_SWEEPS && s.active; sweep++) {
        int rotated = jacobi_step(&s, 0, 1);
        rotated |= jacobi_step(&s, 0, 2);
        rotated |= jacobi_step(&s, 1, 2);
        s.active = rotated;
    }
    jacobi_finish(&s, w, v);
    memcpy(vals.buf, w, sizeof w);
    memcpy(vecs.buf, v, sizeof v);
    PyBuffer_Release(&vecs);
    PyBuffer_Release(&vals);
    PyBuffer_Release(&mat);
    Py_RETURN_NONE;
}

/* --------------------------------------------------------------- module */

static PyMethodDef methods[] = {
    {"ellipsoids", (PyCFunction)(void (*)(void))ellipsoids, METH_FASTCALL,
     "ellipsoids(jv, m_inverse, weights, tolerance, values_out, axes_out)"
     " -> (kinematic_index, dynamic_index, near_singular)\n\n"
     "Velocity, acceleration and inertia ellipsoids of the tip (see the module\n"
     "armdyn_ros.core.dynamics.manipulability); writes eigenvalues (3x3, rows) and axes\n"
     "(3x3x3, columns) into the given float64 C-contiguous outputs."},
    {"eigh3", (PyCFunction)(void (*)(void))eigh3, METH_FASTCALL,
     "eigh3(matrix, values_out, vectors_out) -> None\n\n"
     "The solver of ellipsoids() on one symmetric 3x3 (lower triangle read, as\n"
     "numpy.linalg.eigh): ascending eigenvalues (3) and unit eigenvectors as the\n"
     "columns of a 3x3, canonical signs, no clipping."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native_manip",
    "Compiled 3x3 manipulability kernel of armdyn_ros.core.dynamics.manipulability.",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__native_manip(void)
{
    PyObject *mod = PyModule_Create(&module);
    if (mod != NULL && PyModule_AddIntConstant(mod, "MAX_JOINTS", MAX_JOINTS) != 0) {
        Py_DECREF(mod);
        return NULL;
    }
    return mod;
}
