/* The live path's per-message conversions in C (armdyn_ros.wire.live_io uses it).
 *
 * Reader.read(data) reads a serialised sensor_msgs/JointState (plain
 * little-endian CDR) whose ``name`` field has the bytes of a prepared
 * pattern, with the acceptance rules of messages.JointStateReader._read_fast
 * (anything else -> None, and the caller takes the Python path): it gathers
 * the positions and velocities of the model joints into two preallocated
 * float64 buffers (model order) and checks them for NaN/Inf.
 *
 * Outputs.patch(sec, nanosec, tau, gravity, wrench) writes the stamp and
 * the float64 blocks into the preallocated output templates (bytearrays
 * serialised once by rclpy, messages.SerializedTemplate) and returns
 * their bytes plus whether some |tau| exceeds its limit, or None when an
 * output value is NaN/Inf.
 *
 * Units are the caller's (rad, rad/s, N m, N); nothing here knows them.
 * Plain C99 + the CPython API (no numpy headers: arrays via the buffer
 * protocol, C-contiguous float64 only).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdint.h>
#include <string.h>

#define MAX_TEMPLATES 4
#define MAX_BLOCKS 4
enum { SRC_Q, SRC_V, SRC_TAU, SRC_GRAVITY, SRC_WRENCH, SRC_COUNT };

static int host_little_endian(void)
{
    const uint16_t one = 1;
    unsigned char first;
    memcpy(&first, &one, 1);
    return first == 1;
}

static uint32_t le_u32(const unsigned char *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static void put_le_u32(unsigned char *p, uint32_t x)
{
    p[0] = (unsigned char)(x & 0xFFu);
    p[1] = (unsigned char)((x >> 8) & 0xFFu);
    p[2] = (unsigned char)((x >> 16) & 0xFFu);
    p[3] = (unsigned char)((x >> 24) & 0xFFu);
}

/* A C-contiguous float64 buffer of ``n`` values (n < 0: any length); 0, or -1 with an exception. */
static int get_f64(PyObject *obj, Py_ssize_t n, int writable, const char *what, Py_buffer *view)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        PyErr_Format(PyExc_TypeError, "%s: expected a C-contiguous%s float64 buffer, got %.100s",
                     what, writable ? " writable" : "", Py_TYPE(obj)->tp_name);
        return -1;
    }
    const char *fmt = view->format ? view->format : "B";
    if (view->itemsize != 8 || !(strcmp(fmt, "d") == 0 || strcmp(fmt, "=d") == 0 ||
                                 strcmp(fmt, "@d") == 0 || strcmp(fmt, "<d") == 0)) {
        PyErr_Format(PyExc_TypeError, "%s: expected float64 values, got format '%.20s'", what, fmt);
        PyBuffer_Release(view);
        return -1;
    }
    if (n >= 0 && view->len != 8 * n) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd float64 values, got %zd",
                     what, n, view->len / 8);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static int all_finite(const double *x, Py_ssize_t n)
{
    for (Py_ssize_t i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return 0;
    return 1;
}

/* Two Py_ssize_t of a 2-tuple ``item``; 0, or -1 with TypeError naming ``what``. */
static int pair(PyObject *item, const char *format, void *a, void *b, const char *what, Py_ssize_t i)
{
    if (!PyTuple_Check(item) || !PyArg_ParseTuple(item, format, a, b)) {
        PyErr_Format(PyExc_TypeError, "%s %zd: expected a tuple of two ints", what, i);
        return -1;
    }
    return 0;
}

/* =================================================================== Reader */

typedef struct {
    PyObject_HEAD
    Py_buffer q, v;               /* model-order outputs, float64[n], writable */
    int has_q, has_v;
    Py_ssize_t n;
    /* the prepared name field (none while pattern == NULL) */
    unsigned char *pattern;       /* its bytes; the padding between strings is not compared */
    Py_ssize_t pattern_len;
    Py_ssize_t nseg;
    Py_ssize_t *seg;              /* nseg (offset, length) pairs into pattern */
    Py_ssize_t count;             /* names in the message */
    Py_ssize_t *index;            /* n indices into the message's arrays */
} Reader;

static void reader_clear_names(Reader *self)
{
    PyMem_Free(self->pattern);
    PyMem_Free(self->seg);
    self->pattern = NULL;
    self->seg = NULL;
    self->pattern_len = self->nseg = self->count = 0;
}

static void reader_dealloc(Reader *self)
{
    reader_clear_names(self);
    PyMem_Free(self->index);
    if (self->has_q)
        PyBuffer_Release(&self->q);
    if (self->has_v)
        PyBuffer_Release(&self->v);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static int reader_init(Reader *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"q", "v", NULL};
    PyObject *q, *v;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OO:Reader", kwlist, &q, &v))
        return -1;
    if (self->has_q || self->has_v) {
        PyErr_SetString(PyExc_RuntimeError, "Reader: already initialised");
        return -1;
    }
    if (get_f64(q, -1, 1, "Reader q", &self->q) < 0)
        return -1;
    self->has_q = 1;
    self->n = self->q.len / 8;
    if (self->n < 1) {
        PyErr_SetString(PyExc_ValueError, "Reader q: expected at least one value");
        return -1;
    }
    if (get_f64(v, self->n, 1, "Reader v", &self->v) < 0)
        return -1;
    self->has_v = 1;
    self->index = PyMem_Calloc((size_t)self->n, sizeof(Py_ssize_t));
    if (self->index == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    return 0;
}

PyDoc_STRVAR(reader_set_names_doc,
"set_names(pattern, segments, count, index) or set_names(None)\n\n"
"The name field to accept from now on: its bytes ``pattern`` (from the end of\n"
"header.frame_id's padding to the end of the last name), the (offset, length)\n"
"``segments`` of it to compare (its count and each string; not the padding),\n"
"``count`` names in the message and ``index`` (n ints in [0, count)): the\n"
"message position of each model joint.  None: accept nothing (read gives None).");

static PyObject *reader_set_names(Reader *self, PyObject *args)
{
    PyObject *pattern, *segments = NULL, *index = NULL;
    Py_ssize_t count = 0;
    if (!PyArg_ParseTuple(args, "O|OnO:set_names", &pattern, &segments, &count, &index))
        return NULL;
    reader_clear_names(self);
    if (pattern == Py_None)
        Py_RETURN_NONE;
    if (!PyBytes_Check(pattern) || segments == NULL || index == NULL) {
        PyErr_SetString(PyExc_TypeError,
                        "set_names: expected (pattern: bytes, segments, count, index) or None");
        return NULL;
    }
    if (count < 1) {
        PyErr_SetString(PyExc_ValueError, "set_names: count must be at least 1");
        return NULL;
    }
    Py_ssize_t plen = PyBytes_GET_SIZE(pattern);
    PyObject *segs = PySequence_Fast(segments, "set_names: segments must be a sequence");
    if (segs == NULL)
        return NULL;
    PyObject *idx = PySequence_Fast(index, "set_names: index must be a sequence");
    if (idx == NULL) {
        Py_DECREF(segs);
        return NULL;
    }
    Py_ssize_t nseg = PySequence_Fast_GET_SIZE(segs);
    unsigned char *pat = PyMem_Malloc(plen > 0 ? (size_t)plen : 1);
    Py_ssize_t *seg = PyMem_Calloc(nseg > 0 ? (size_t)(2 * nseg) : 1, sizeof(Py_ssize_t));
    Py_ssize_t *ind = PyMem_Calloc((size_t)self->n, sizeof(Py_ssize_t));
    if (pat == NULL || seg == NULL || ind == NULL) {
        PyErr_NoMemory();
        goto fail;
    }
    memcpy(pat, PyBytes_AS_STRING(pattern), (size_t)plen);
    for (Py_ssize_t i = 0; i < nseg; i++) {
        Py_ssize_t off, len;
        if (pair(PySequence_Fast_GET_ITEM(segs, i), "nn", &off, &len, "set_names: segment", i) < 0)
            goto fail;
        if (off < 0 || len < 0 || off > plen || len > plen - off) {
            PyErr_Format(PyExc_ValueError, "set_names: segment %zd (%zd, %zd) outside the "
                         "%zd-byte pattern", i, off, len, plen);
            goto fail;
        }
        seg[2 * i] = off;
        seg[2 * i + 1] = len;
    }
    if (PySequence_Fast_GET_SIZE(idx) != self->n) {
        PyErr_Format(PyExc_ValueError, "set_names: index has %zd entries, expected %zd",
                     PySequence_Fast_GET_SIZE(idx), self->n);
        goto fail;
    }
    for (Py_ssize_t i = 0; i < self->n; i++) {
        Py_ssize_t k = PyNumber_AsSsize_t(PySequence_Fast_GET_ITEM(idx, i), PyExc_OverflowError);
        if (k == -1 && PyErr_Occurred())
            goto fail;
        if (k < 0 || k >= count) {
            PyErr_Format(PyExc_ValueError, "set_names: index[%zd] = %zd outside [0, %zd)", i, k, count);
            goto fail;
        }
        ind[i] = k;
    }
    Py_DECREF(segs);
    Py_DECREF(idx);
    PyMem_Free(self->index);
    self->index = ind;
    self->pattern = pat;
    self->pattern_len = plen;
    self->seg = seg;
    self->nseg = nseg;
    self->count = count;
    Py_RETURN_NONE;
fail:
    Py_DECREF(segs);
    Py_DECREF(idx);
    PyMem_Free(pat);
    PyMem_Free(seg);
    PyMem_Free(ind);
    return NULL;
}

PyDoc_STRVAR(reader_read_doc,
"read(data) -> (sec, nanosec, t) or None\n\n"
"The stamp (int32 s, uint32 ns, and t = sec + 1e-9 nanosec in s) of a\n"
"serialised JointState accepted as messages.JointStateReader._read_fast\n"
"accepts it, its model joints' positions and velocities written to q and v;\n"
"None for anything else (not bytes, no names set, other names, sizes, NaN/Inf).");

static PyObject *reader_read(Reader *self, PyObject *data)
{
    if (self->pattern == NULL || !PyBytes_Check(data) || !host_little_endian())
        Py_RETURN_NONE;
    const unsigned char *d = (const unsigned char *)PyBytes_AS_STRING(data);
    const uint64_t len = (uint64_t)PyBytes_GET_SIZE(data);
    if (len < 16 || d[0] != 0 || d[1] != 1 || d[2] != 0 || d[3] != 0)
        Py_RETURN_NONE;
    const int32_t sec = (int32_t)le_u32(d + 4);
    const uint32_t nanosec = le_u32(d + 8);
    const uint64_t start = (16 + (uint64_t)le_u32(d + 12) + 3) & ~(uint64_t)3;
    for (Py_ssize_t i = 0; i < self->nseg; i++) {   /* the count, then each string */
        const uint64_t off = start + (uint64_t)self->seg[2 * i];
        const uint64_t n = (uint64_t)self->seg[2 * i + 1];
        if (off > len || n > len - off || memcmp(d + off, self->pattern + self->seg[2 * i], n) != 0)
            Py_RETURN_NONE;
    }
    const uint64_t count = (uint64_t)self->count;
    uint64_t at = start + (uint64_t)self->pattern_len;
    uint64_t arrays[2] = {0, 0};
    for (int k = 0; k < 3; k++) {   /* position, velocity, effort */
        at = (at + 3) & ~(uint64_t)3;
        if (at > len || len - at < 4)
            Py_RETURN_NONE;
        const uint64_t size = le_u32(d + at);
        at = 4 + ((at + 7) & ~(uint64_t)7);   /* doubles: 8-aligned from the payload start (byte 4) */
        if ((k < 2 && size != count) || (size > 0 && (at > len || 8 * size > len - at)))
            Py_RETURN_NONE;   /* (an empty effort ends at its count: no alignment padding after it) */
        if (k < 2)
            arrays[k] = at;
        at += 8 * size;
    }
    double *q = (double *)self->q.buf, *v = (double *)self->v.buf;
    const Py_ssize_t *index = self->index;
    for (Py_ssize_t i = 0; i < self->n; i++) {
        memcpy(q + i, d + arrays[0] + 8 * (uint64_t)index[i], 8);
        memcpy(v + i, d + arrays[1] + 8 * (uint64_t)index[i], 8);
    }
    if (!all_finite(q, self->n) || !all_finite(v, self->n))
        Py_RETURN_NONE;
    PyObject *out = PyTuple_New(3);
    if (out == NULL)
        return NULL;
    PyObject *a = PyLong_FromLong((long)sec), *b = PyLong_FromUnsignedLong((unsigned long)nanosec);
    PyObject *c = PyFloat_FromDouble((double)sec + 1e-9 * (double)nanosec);
    if (a == NULL || b == NULL || c == NULL) {
        Py_XDECREF(a);
        Py_XDECREF(b);
        Py_XDECREF(c);
        Py_DECREF(out);
        return NULL;
    }
    PyTuple_SET_ITEM(out, 0, a);
    PyTuple_SET_ITEM(out, 1, b);
    PyTuple_SET_ITEM(out, 2, c);
    return out;
}

static PyMethodDef reader_methods[] = {
    {"set_names", (PyCFunction)reader_set_names, METH_VARARGS, reader_set_names_doc},
    {"read", (PyCFunction)reader_read, METH_O, reader_read_doc},
    {NULL, NULL, 0, NULL},
};

PyDoc_STRVAR(reader_doc,
"Reader(q, v): reads serialised JointStates into the float64[n] buffers q and v\n"
"(model order; both writable, kept for the reader's life).");

static PyTypeObject ReaderType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "armdyn_ros.wire._native_live_io.Reader",
    .tp_basicsize = sizeof(Reader),
    .tp_dealloc = (destructor)reader_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = reader_doc,
    .tp_methods = reader_methods,
    .tp_init = (initproc)reader_init,
    .tp_new = PyType_GenericNew,
};

/* ================================================================== Outputs */

typedef struct {
    Py_buffer buf;                 /* the bytearray, writable */
    Py_ssize_t stamp_at;
    int nblocks;
    Py_ssize_t offset[MAX_BLOCKS];
    int source[MAX_BLOCKS];
} Template;

typedef struct {
    PyObject_HEAD
    Py_buffer q, v;
    int has_q, has_v;
    Py_ssize_t n;
    double *limits;
    int ntemplates;
    Template tmpl[MAX_TEMPLATES];
} Outputs;

static void outputs_dealloc(Outputs *self)
{
    for (int i = 0; i < self->ntemplates; i++)
        PyBuffer_Release(&self->tmpl[i].buf);
    if (self->has_q)
        PyBuffer_Release(&self->q);
    if (self->has_v)
        PyBuffer_Release(&self->v);
    PyMem_Free(self->limits);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static Py_ssize_t source_size(const Outputs *self, int source)
{
    return source == SRC_WRENCH ? 6 : self->n;
}

static int parse_template(Outputs *self, PyObject *spec, int t)
{
    PyObject *array, *blocks;
    Template *out = &self->tmpl[t];
    if (!PyTuple_Check(spec) || !PyArg_ParseTuple(spec, "OnO", &array, &out->stamp_at, &blocks)) {
        PyErr_Format(PyExc_TypeError, "Outputs: template %d: expected (bytearray, stamp_at, "
                     "((offset, source), ...))", t);
        return -1;
    }
    if (!PyByteArray_Check(array)) {
        PyErr_Format(PyExc_TypeError, "Outputs: template %d: expected a bytearray", t);
        return -1;
    }
    if (PyObject_GetBuffer(array, &out->buf, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0)
        return -1;
    self->ntemplates = t + 1;   /* released by dealloc from now on */
    const Py_ssize_t size = out->buf.len;
    if (out->stamp_at < 0 || out->stamp_at > size - 8) {
        PyErr_Format(PyExc_ValueError, "Outputs: template %d: stamp at %zd outside its %zd bytes",
                     t, out->stamp_at, size);
        return -1;
    }
    PyObject *list = PySequence_Fast(blocks, "Outputs: blocks must be a sequence");
    if (list == NULL)
        return -1;
    Py_ssize_t nb = PySequence_Fast_GET_SIZE(list);
    if (nb > MAX_BLOCKS) {
        Py_DECREF(list);
        PyErr_Format(PyExc_ValueError, "Outputs: template %d: at most %d blocks", t, MAX_BLOCKS);
        return -1;
    }
    for (Py_ssize_t b = 0; b < nb; b++) {
        Py_ssize_t offset;
        int source;
        if (pair(PySequence_Fast_GET_ITEM(list, b), "ni", &offset, &source, "Outputs: block", b) < 0) {
            Py_DECREF(list);
            return -1;
        }
        if (source < 0 || source >= SRC_COUNT) {
            Py_DECREF(list);
            PyErr_Format(PyExc_ValueError, "Outputs: template %d block %zd: source %d not in "
                         "0..%d (q, v, tau, gravity, wrench)", t, b, source, SRC_COUNT - 1);
            return -1;
        }
        if (offset < 0 || offset > size || 8 * source_size(self, source) > size - offset) {
            Py_DECREF(list);
            PyErr_Format(PyExc_ValueError, "Outputs: template %d block %zd: %zd values at %zd "
                         "outside its %zd bytes", t, b, source_size(self, source), offset, size);
            return -1;
        }
        out->offset[b] = offset;
        out->source[b] = source;
    }
    out->nblocks = (int)nb;
    Py_DECREF(list);
    return 0;
}

static int outputs_init(Outputs *self, PyObject *args, PyObject *kwds)
{
    static char *kwlist[] = {"q", "v", "limits", "templates", NULL};
    PyObject *q, *v, *limits, *templates;
    Py_buffer lim;
    if (!PyArg_ParseTupleAndKeywords(args, kwds, "OOOO:Outputs", kwlist, &q, &v, &limits, &templates))
        return -1;
    if (self->has_q || self->ntemplates) {
        PyErr_SetString(PyExc_RuntimeError, "Outputs: already initialised");
        return -1;
    }
    if (get_f64(q, -1, 0, "Outputs q", &self->q) < 0)
        return -1;
    self->has_q = 1;
    self->n = self->q.len / 8;
    if (self->n < 1) {
        PyErr_SetString(PyExc_ValueError, "Outputs q: expected at least one value");
        return -1;
    }
    if (get_f64(v, self->n, 0, "Outputs v", &self->v) < 0)
        return -1;
    self->has_v = 1;
    if (get_f64(limits, self->n, 0, "Outputs limits", &lim) < 0)
        return -1;
    self->limits = PyMem_Malloc((size_t)self->n * sizeof(double));
    if (self->limits == NULL) {
        PyBuffer_Release(&lim);
        PyErr_NoMemory();
        return -1;
    }
    memcpy(self->limits, lim.buf, (size_t)self->n * sizeof(double));
    PyBuffer_Release(&lim);
    PyObject *list = PySequence_Fast(templates, "Outputs: templates must be a sequence");
    if (list == NULL)
        return -1;
    Py_ssize_t nt = PySequence_Fast_GET_SIZE(list);
    if (nt < 1 || nt > MAX_TEMPLATES) {
        Py_DECREF(list);
        PyErr_Format(PyExc_ValueError, "Outputs: expected 1 to %d templates, got %zd",
                     MAX_TEMPLATES, nt);
        return -1;
    }
    for (int t = 0; t < (int)nt; t++) {
        if (parse_template(self, PySequence_Fast_GET_ITEM(list, t), t) < 0) {
            Py_DECREF(list);
            return -1;
        }
    }
    Py_DECREF(list);
    return 0;
}

PyDoc_STRVAR(outputs_patch_doc,
"patch(sec, nanosec, tau, gravity, wrench) -> (bytes, ..., over_limit) or None\n\n"
"None when tau, gravity (float64[n]) or wrench (float64[6]) has a NaN/Inf\n"
"(nothing written).  Else writes the stamp (int32 sec, uint32 nanosec) and\n"
"every block into the templates and returns each template's bytes, then\n"
"True when some |tau[i]| > limits[i].");

static PyObject *outputs_patch(Outputs *self, PyObject *const *args, Py_ssize_t nargs)
{
    if (nargs != 5) {
        PyErr_Format(PyExc_TypeError, "patch: expected 5 arguments, got %zd", nargs);
        return NULL;
    }
    long long sec = PyLong_AsLongLong(args[0]);
    if (sec == -1 && PyErr_Occurred())
        return NULL;
    long long nanosec = PyLong_AsLongLong(args[1]);
    if (nanosec == -1 && PyErr_Occurred())
        return NULL;
    if (sec < INT32_MIN || sec > INT32_MAX || nanosec < 0 || nanosec > (long long)UINT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "patch: stamp outside int32 sec, uint32 nanosec");
        return NULL;
    }
    Py_buffer views[3];
    const char *names[3] = {"patch tau", "patch gravity", "patch wrench"};
    const Py_ssize_t sizes[3] = {self->n, self->n, 6};
    int got = 0;
    PyObject *result = NULL;
    for (; got < 3; got++)
        if (get_f64(args[2 + got], sizes[got], 0, names[got], &views[got]) < 0)
            goto done;
    const double *src[SRC_COUNT] = {self->q.buf, self->v.buf, views[0].buf, views[1].buf, views[2].buf};
    if (!all_finite(src[SRC_TAU], self->n) || !all_finite(src[SRC_GRAVITY], self->n) ||
        !all_finite(src[SRC_WRENCH], 6)) {
        result = Py_None;
        Py_INCREF(result);
        goto done;
    }
    int over = 0;
    for (Py_ssize_t i = 0; i < self->n; i++)
        over |= fabs(src[SRC_TAU][i]) > self->limits[i];
    result = PyTuple_New(self->ntemplates + 1);
    if (result == NULL)
        goto done;
    for (int t = 0; t < self->ntemplates; t++) {
        Template *tp = &self->tmpl[t];
        unsigned char *buf = tp->buf.buf;
        put_le_u32(buf + tp->stamp_at, (uint32_t)(int32_t)sec);
        put_le_u32(buf + tp->stamp_at + 4, (uint32_t)nanosec);
        for (int b = 0; b < tp->nblocks; b++)
            memcpy(buf + tp->offset[b], src[tp->source[b]],
                   8 * (size_t)source_size(self, tp->source[b]));
        PyObject *bytes = PyBytes_FromStringAndSize((const char *)buf, tp->buf.len);
        if (bytes == NULL) {
            Py_CLEAR(result);
            goto done;
        }
        PyTuple_SET_ITEM(result, t, bytes);
    }
    PyObject *flag = over ? Py_True : Py_False;
    Py_INCREF(flag);
    PyTuple_SET_ITEM(result, self->ntemplates, flag);
done:
    for (int i = 0; i < got; i++)
        PyBuffer_Release(&views[i]);
    return result;
}

static PyMethodDef outputs_methods[] = {
    {"patch", (PyCFunction)(void (*)(void))outputs_patch, METH_FASTCALL, outputs_patch_doc},
    {NULL, NULL, 0, NULL},
};

PyDoc_STRVAR(outputs_doc,
"Outputs(q, v, limits, templates): the live outputs patched per message.\n\n"
"q, v: the reader's float64[n] buffers (kept); limits: float64[n] |tau| limits\n"
"(copied); templates: ((bytearray, stamp_at, ((offset, source), ...)), ...) with\n"
"source 0..4 = q, v, tau, gravity, wrench (n, n, n, n, 6 float64 at offset).");

static PyTypeObject OutputsType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "armdyn_ros.wire._native_live_io.Outputs",
    .tp_basicsize = sizeof(Outputs),
    .tp_dealloc = (destructor)outputs_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = outputs_doc,
    .tp_methods = outputs_methods,
    .tp_init = (initproc)outputs_init,
    .tp_new = PyType_GenericNew,
};

/* =================================================================== module */

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT,
    .m_name = "armdyn_ros.wire._native_live_io",
    .m_doc = "The live path's per-message JointState reading and output patching (see live_io.py).",
    .m_size = -1,
};

PyMODINIT_FUNC PyInit__native_live_io(void)
{
    if (PyType_Ready(&ReaderType) < 0 || PyType_Ready(&OutputsType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (m == NULL)
        return NULL;
    Py_INCREF(&ReaderType);
    if (PyModule_AddObject(m, "Reader", (PyObject *)&ReaderType) < 0) {
        Py_DECREF(&ReaderType);
        Py_DECREF(m);
        return NULL;
    }
    Py_INCREF(&OutputsType);
    if (PyModule_AddObject(m, "Outputs", (PyObject *)&OutputsType) < 0) {
        Py_DECREF(&OutputsType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
