/* armdyn_interfaces/srv/InverseDynamics <-> Python without rclpy's per-point objects.
 *
 * rclpy converts a service's messages through four capsules found on the
 * message class (or its metaclass): _CREATE_ROS_MESSAGE, _CONVERT_FROM_PY,
 * _CONVERT_TO_PY, _DESTROY_ROS_MESSAGE.  armdyn_ros.wire.fast_srv_types builds
 * classes whose create/destroy are rosidl's own and whose conversions are
 * these functions:
 *
 *   request_to_view  (server, take):  the C request is moved (swapped with a
 *       fresh one from rosidl's create) into a capsule, the "view"; nothing
 *       is copied.  view_info / view_lengths / view_stack read it.
 *   response_from_py (server, send):  success, message, peak_effort,
 *       within_limits, first_violation_index of a Python object, and the
 *       torques trajectory = the viewed request's header, joint_names and
 *       points (positions, velocities, accelerations, time_from_start echoed)
 *       with effort = rows of a (k, width) float64 buffer.
 *   request_from_py  (client, send):  a request from the tuple ``_wire`` of a
 *       Python object (names, header, (k, width) float64 buffers, times).
 *   response_to_py   (client, take):  a tuple of plain values and buffers.
 *
 * The C messages are rosidl's generated structs, from the installed headers
 * of armdyn_interfaces and of the interfaces it uses (trajectory_msgs,
 * geometry_msgs, std_msgs, builtin_interfaces, service_msgs,
 * rosidl_runtime_c); setup.py
 * finds their include directories, so the compiler checks every field.  Only
 * the struct headers are used (header-only): nothing links against the
 * generated C libraries.
 *
 * Behaviour relied on that is not public API (armdyn_ros.wire.fast_srv_types says
 * the same):
 *   - rclpy 7 reads the four capsules above from a message class's
 *     metaclass and calls them with (PyObject *, void *) / (void *);
 *   - memory that rosidl's fini frees (strings, sequences) comes from
 *     rcutils' default allocator, which is malloc/free, so this file
 *     allocates with malloc/calloc and frees with free;
 *   - rosidl's fini accepts all-zero sequence elements (points, strings,
 *     wrenches: empty sequences, a String with NULL data, size 0 and
 *     capacity 0), so elements are calloc'ed rather than init'ed.
 * armdyn_ros.wire.fast_srv_check checks all four paths against rclpy's own
 * serialisation at start-up and uses none of them if anything differs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "rosidl_runtime_c/primitives_sequence.h"
#include "rosidl_runtime_c/string.h"
#include "std_msgs/msg/detail/header__struct.h"
#include "geometry_msgs/msg/detail/wrench_stamped__struct.h"
#include "trajectory_msgs/msg/detail/joint_trajectory__struct.h"
#include "armdyn_interfaces/srv/detail/inverse_dynamics__struct.h"

/* Short names of the generated types (aliases, not copies). */
typedef rosidl_runtime_c__String RString;
typedef rosidl_runtime_c__String__Sequence RStringSeq;
typedef rosidl_runtime_c__double__Sequence RDoubleSeq;
typedef std_msgs__msg__Header RHeader;
typedef trajectory_msgs__msg__JointTrajectoryPoint RPoint;
typedef trajectory_msgs__msg__JointTrajectoryPoint__Sequence RPointSeq;
typedef trajectory_msgs__msg__JointTrajectory RTrajectory;
typedef geometry_msgs__msg__WrenchStamped RWrenchStamped;
typedef armdyn_interfaces__srv__InverseDynamics_Request RRequest;
typedef armdyn_interfaces__srv__InverseDynamics_Response RResponse;

typedef void *(*create_fn)(void);
typedef void (*destroy_fn)(void *);

static create_fn request_create = NULL;
static destroy_fn request_destroy = NULL;

static const char VIEW_NAME[] = "armdyn_ros.InverseDynamics_Request";
enum { N_FIELDS = 4 };
static const char *const FIELD_NAMES[N_FIELDS] = {"positions", "velocities", "accelerations", "effort"};

/* ------------------------------------------------------------------ helpers */

static RDoubleSeq *point_field(RPoint *p, int field)
{
    switch (field) {
    case 0: return &p->positions;
    case 1: return &p->velocities;
    case 2: return &p->accelerations;
    default: return &p->effort;
    }
}

/* s := n bytes of src (NUL-terminated copy); -1 with MemoryError. */
static int string_set(RString *s, const char *src, size_t n)
{
    char *copy = malloc(n + 1);
    if (copy == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    if (n) {
        memcpy(copy, src, n);
    }
    copy[n] = '\0';
    free(s->data);
    s->data = copy;
    s->size = n;
    s->capacity = n + 1;
    return 0;
}

static int string_from_py(RString *s, PyObject *value, const char *what)
{
    Py_ssize_t n;
    const char *text;
    if (!PyUnicode_Check(value)) {
        PyErr_Format(PyExc_TypeError, "%s: expected str, got %.80s", what, Py_TYPE(value)->tp_name);
        return -1;
    }
    text = PyUnicode_AsUTF8AndSize(value, &n);
    return text == NULL ? -1 : string_set(s, text, (size_t)n);
}

/* As rosidl_generator_py's own conversion: up to the first NUL, invalid UTF-8 replaced. */
static PyObject *string_to_py(const RString *s)
{
    if (s->data == NULL) {
        return PyUnicode_FromStringAndSize("", 0);
    }
    return PyUnicode_DecodeUTF8(s->data, (Py_ssize_t)strlen(s->data), "replace");
}

/* q := n doubles of src (q must be empty). */
static int doubles_set(RDoubleSeq *q, const double *src, size_t n)
{
    double *copy = NULL;
    if (n) {
        copy = malloc(n * sizeof(double));
        if (copy == NULL) {
            PyErr_NoMemory();
            return -1;
        }
        memcpy(copy, src, n * sizeof(double));
    }
    free(q->data);
    q->data = copy;
    q->size = n;
    q->capacity = n;
    return 0;
}

static int is_format(const char *format, const char *codes)
{
    if (format == NULL) {
        return 0;
    }
    if (*format == '<' || *format == '=' || *format == '@') {
        format++;
    }
    return format[0] != '\0' && format[1] == '\0' && strchr(codes, format[0]) != NULL;
}

/* A C-contiguous buffer of 8-byte items of one of ``codes`` ("d" or "lq"); count < 0 = any.
 * On success the caller must PyBuffer_Release(view). */
static int get_items(PyObject *obj, Py_buffer *view, Py_ssize_t count, const char *codes,
                     const char *what)
{
    if (PyObject_GetBuffer(obj, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        return -1;
    }
    if (view->itemsize != 8 || !is_format(view->format, codes)) {
        PyErr_Format(PyExc_TypeError, "%s: expected %s items of 8 bytes, got format '%s'", what,
                     codes[0] == 'd' ? "float64" : "int64", view->format ? view->format : "B");
        PyBuffer_Release(view);
        return -1;
    }
    if (count >= 0 && view->len != count * 8) {
        PyErr_Format(PyExc_ValueError, "%s: expected %zd values, got %zd", what, count,
                     view->len / 8);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

static int size_product(size_t a, size_t b, size_t *out)
{
    if (b != 0 && a > (size_t)(PY_SSIZE_T_MAX / 8) / b) {
        PyErr_SetString(PyExc_OverflowError, "trajectory too large");
        return -1;
    }
    *out = a * b;
    return 0;
}

static int bool_attr(PyObject *obj, const char *name, bool *out)
{
    int truth;
    PyObject *value = PyObject_GetAttrString(obj, name);
    if (value == NULL) {
        return -1;
    }
    truth = PyObject_IsTrue(value);
    Py_DECREF(value);
    if (truth < 0) {
        return -1;
    }
    *out = truth != 0;
    return 0;
}

static int int32_from_py(PyObject *value, int64_t low, int64_t high, int64_t *out, const char *what)
{
    long long v = PyLong_AsLongLong(value);
    if (v == -1 && PyErr_Occurred()) {
        return -1;
    }
    if (v < low || v > high) {
        PyErr_Format(PyExc_ValueError, "%s: %lld out of range", what, v);
        return -1;
    }
    *out = (int64_t)v;
    return 0;
}

/* (sec, nanosec, frame_id) */
static PyObject *header_to_py(const RHeader *h)
{
    PyObject *frame = string_to_py(&h->frame_id);
    if (frame == NULL) {
        return NULL;
    }
    return Py_BuildValue("(lkN)", (long)h->stamp.sec, (unsigned long)h->stamp.nanosec, frame);
}

static int header_from_py(RHeader *h, PyObject *value, const char *what)
{
    int64_t sec, nanosec;
    if (!PyTuple_Check(value) || PyTuple_GET_SIZE(value) != 3) {
        PyErr_Format(PyExc_TypeError, "%s: expected (sec, nanosec, frame_id)", what);
        return -1;
    }
    if (int32_from_py(PyTuple_GET_ITEM(value, 0), INT32_MIN, INT32_MAX, &sec, what) < 0 ||
        int32_from_py(PyTuple_GET_ITEM(value, 1), 0, UINT32_MAX, &nanosec, what) < 0) {
        return -1;
    }
    h->stamp.sec = (int32_t)sec;
    h->stamp.nanosec = (uint32_t)nanosec;
    return string_from_py(&h->frame_id, PyTuple_GET_ITEM(value, 2), what);
}

static int header_copy(RHeader *dst, const RHeader *src)
{
    dst->stamp = src->stamp;
    return string_set(&dst->frame_id, src->frame_id.data ? src->frame_id.data : "",
                      src->frame_id.data ? src->frame_id.size : 0);
}

static int strings_alloc(RStringSeq *seq, size_t n)
{
    if (seq->data != NULL || seq->size != 0) {
        PyErr_SetString(PyExc_RuntimeError, "string sequence not empty");
        return -1;
    }
    if (n == 0) {
        return 0;
    }
    seq->data = calloc(n, sizeof(RString));
    if (seq->data == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    seq->size = seq->capacity = n;
    return 0;
}

static PyObject *strings_to_py(const RStringSeq *seq)
{
    size_t i;
    PyObject *list = PyList_New((Py_ssize_t)seq->size);
    if (list == NULL) {
        return NULL;
    }
    for (i = 0; i < seq->size; i++) {
        PyObject *item = string_to_py(&seq->data[i]);
        if (item == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, (Py_ssize_t)i, item);
    }
    return list;
}

/* points := n zeroed points (a zeroed point is an initialised one). */
static int points_alloc(RPointSeq *seq, size_t n)
{
    if (seq->data != NULL || seq->size != 0) {
        PyErr_SetString(PyExc_RuntimeError, "point sequence not empty");
        return -1;
    }
    if (n == 0) {
        return 0;
    }
    seq->data = calloc(n, sizeof(RPoint));
    if (seq->data == NULL) {
        PyErr_NoMemory();
        return -1;
    }
    seq->size = seq->capacity = n;
    return 0;
}

/* --------------------------------------------------------- server: the view */

static void view_destructor(PyObject *capsule)
{
    void *msg = PyCapsule_GetPointer(capsule, VIEW_NAME);
    if (msg != NULL && request_destroy != NULL) {
        request_destroy(msg);
    } else {
        PyErr_Clear();
    }
}

static PyObject *request_to_view(void *msg)
{
    RRequest swap;
    void *owned;
    PyObject *capsule;
    if (request_create == NULL || request_destroy == NULL) {
        PyErr_SetString(PyExc_RuntimeError, "_native_srv_codec: configure() not called");
        return NULL;
    }
    owned = request_create();
    if (owned == NULL) {
        return PyErr_NoMemory();
    }
    memcpy(&swap, owned, sizeof swap);
    memcpy(owned, msg, sizeof swap);
    memcpy(msg, &swap, sizeof swap);   /* rclpy destroys the fresh one */
    capsule = PyCapsule_New(owned, VIEW_NAME, view_destructor);
    if (capsule == NULL) {
        request_destroy(owned);
    }
    return capsule;
}

static RRequest *get_view(PyObject *capsule)
{
    return (RRequest *)PyCapsule_GetPointer(capsule, VIEW_NAME);
}

static PyObject *wrench_to_py(const RWrenchStamped *w)
{
    PyObject *frame = string_to_py(&w->header.frame_id);
    if (frame == NULL) {
        return NULL;
    }
    return Py_BuildValue("(Nlkdddddd)", frame, (long)w->header.stamp.sec,
                         (unsigned long)w->header.stamp.nanosec, w->wrench.force.x,
                         w->wrench.force.y, w->wrench.force.z, w->wrench.torque.x,
                         w->wrench.torque.y, w->wrench.torque.z);
}

static PyObject *view_info(PyObject *self, PyObject *capsule)
{
    RRequest *r = get_view(capsule);
    PyObject *names, *header, *wrenches;
    size_t i;
    (void)self;
    if (r == NULL) {
        return NULL;
    }
    names = strings_to_py(&r->trajectory.joint_names);
    header = names ? header_to_py(&r->trajectory.header) : NULL;
    wrenches = header ? PyList_New((Py_ssize_t)r->external_wrenches.size) : NULL;
    if (wrenches == NULL) {
        Py_XDECREF(names);
        Py_XDECREF(header);
        return NULL;
    }
    for (i = 0; i < r->external_wrenches.size; i++) {
        PyObject *item = wrench_to_py(&r->external_wrenches.data[i]);
        if (item == NULL) {
            Py_DECREF(names);
            Py_DECREF(header);
            Py_DECREF(wrenches);
            return NULL;
        }
        PyList_SET_ITEM(wrenches, (Py_ssize_t)i, item);
    }
    return Py_BuildValue("(nNNOOON)", (Py_ssize_t)r->trajectory.points.size, names, header,
                         r->include_gravity ? Py_True : Py_False,
                         r->include_friction ? Py_True : Py_False,
                         r->include_payload ? Py_True : Py_False, wrenches);
}

static int field_arg(int field)
{
    if (field < 0 || field >= N_FIELDS) {
        PyErr_Format(PyExc_ValueError, "field: expected 0..%d, got %d", N_FIELDS - 1, field);
        return -1;
    }
    return 0;
}

static PyObject *view_lengths(PyObject *self, PyObject *args)
{
    PyObject *capsule, *out;
    RRequest *r;
    int field;
    size_t i, k;
    char *dst;
    (void)self;
    if (!PyArg_ParseTuple(args, "Oi", &capsule, &field) || field_arg(field) < 0 ||
        (r = get_view(capsule)) == NULL) {
        return NULL;
    }
    k = r->trajectory.points.size;
    if (k > (size_t)(PY_SSIZE_T_MAX / 8)) {
        return PyErr_NoMemory();
    }
    out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)(k * 8));
    if (out == NULL) {
        return NULL;
    }
    dst = PyBytes_AS_STRING(out);
    for (i = 0; i < k; i++) {
        int64_t n = (int64_t)point_field(&r->trajectory.points.data[i], field)->size;
        memcpy(dst + 8 * i, &n, 8);
    }
    return out;
}

static PyObject *view_stack(PyObject *self, PyObject *args)
{
    PyObject *capsule, *out;
    RRequest *r;
    int field;
    Py_ssize_t width;
    size_t i, k, total;
    char *dst;
    (void)self;
    if (!PyArg_ParseTuple(args, "Oin", &capsule, &field, &width) || field_arg(field) < 0 ||
        (r = get_view(capsule)) == NULL) {
        return NULL;
    }
    if (width < 0) {
        PyErr_SetString(PyExc_ValueError, "width: negative");
        return NULL;
    }
    k = r->trajectory.points.size;
    if (size_product(k, (size_t)width, &total) < 0) {
        return NULL;
    }
    out = PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)(total * 8));
    if (out == NULL) {
        return NULL;
    }
    dst = PyByteArray_AS_STRING(out);
    for (i = 0; i < k; i++) {
        const RDoubleSeq *s = point_field(&r->trajectory.points.data[i], field);
        if (s->size != (size_t)width) {
            Py_DECREF(out);
            PyErr_Format(PyExc_ValueError, "trajectory.points[%zu].%s: expected %zd values, got %zu",
                         i, FIELD_NAMES[field], width, s->size);
            return NULL;
        }
        if (width) {
            memcpy(dst + i * (size_t)width * 8, s->data, (size_t)width * 8);
        }
    }
    return out;
}

/* ------------------------------------------------------ server: the response */

static int echo_points(RTrajectory *out, const RTrajectory *in, const double *effort)
{
    size_t i, width = in->joint_names.size, k = in->points.size;
    if (header_copy(&out->header, &in->header) < 0 || strings_alloc(&out->joint_names, width) < 0) {
        return -1;
    }
    for (i = 0; i < width; i++) {
        const RString *name = &in->joint_names.data[i];
        if (string_set(&out->joint_names.data[i], name->data ? name->data : "",
                       name->data ? name->size : 0) < 0) {
            return -1;
        }
    }
    if (points_alloc(&out->points, k) < 0) {
        return -1;
    }
    for (i = 0; i < k; i++) {
        const RPoint *src = &in->points.data[i];
        RPoint *dst = &out->points.data[i];
        int f;
        for (f = 0; f < 3; f++) {   /* positions, velocities, accelerations as given */
            const RDoubleSeq *s = point_field((RPoint *)src, f);
            if (doubles_set(point_field(dst, f), s->data, s->size) < 0) {
                return -1;
            }
        }
        if (doubles_set(&dst->effort, effort + i * width, width) < 0) {
            return -1;
        }
        dst->time_from_start = src->time_from_start;
    }
    return 0;
}

static int response_echo(RResponse *r, PyObject *obj)
{
    PyObject *echo, *effort;
    RRequest *q;
    Py_buffer view;
    size_t total;
    int status = -1;
    echo = PyObject_GetAttrString(obj, "_echo");
    if (echo == NULL) {
        return -1;
    }
    if (echo == Py_None) {   /* a failed request: the torques trajectory stays empty */
        Py_DECREF(echo);
        return 0;
    }
    q = get_view(echo);
    effort = q ? PyObject_GetAttrString(obj, "_effort") : NULL;
    if (effort != NULL) {
        if (size_product(q->trajectory.points.size, q->trajectory.joint_names.size, &total) == 0 &&
            get_items(effort, &view, (Py_ssize_t)total, "d", "effort") == 0) {
            status = echo_points(&r->torques, &q->trajectory, (const double *)view.buf);
            PyBuffer_Release(&view);
        }
        Py_DECREF(effort);
    }
    Py_DECREF(echo);
    return status;
}

static bool response_from_py(PyObject *obj, void *msg)
{
    RResponse *r = (RResponse *)msg;
    PyObject *value;
    Py_buffer view;
    int64_t index;
    int status;
    if (bool_attr(obj, "success", &r->success) < 0 ||
        bool_attr(obj, "within_limits", &r->within_limits) < 0) {
        return false;
    }
    value = PyObject_GetAttrString(obj, "first_violation_index");
    if (value == NULL) {
        return false;
    }
    status = int32_from_py(value, INT32_MIN, INT32_MAX, &index, "first_violation_index");
    Py_DECREF(value);
    if (status < 0) {
        return false;
    }
    r->first_violation_index = (int32_t)index;
    value = PyObject_GetAttrString(obj, "message");
    if (value == NULL) {
        return false;
    }
    status = string_from_py(&r->message, value, "message");
    Py_DECREF(value);
    if (status < 0) {
        return false;
    }
    value = PyObject_GetAttrString(obj, "peak_effort");
    if (value == NULL) {
        return false;
    }
    if (value != Py_None) {
        status = get_items(value, &view, -1, "d", "peak_effort");
        if (status == 0) {
            status = doubles_set(&r->peak_effort, (const double *)view.buf, (size_t)(view.len / 8));
            PyBuffer_Release(&view);
        }
    }
    Py_DECREF(value);
    return status == 0 && response_echo(r, obj) == 0;
}

/* ------------------------------------------------------- client: the request */

static int wrench_from_py(RWrenchStamped *w, PyObject *item)
{
    PyObject *frame;
    long long sec, nanosec;
    if (!PyArg_ParseTuple(item, "ULLdddddd;external_wrenches: expected (frame_id, sec, nanosec, "
                          "fx, fy, fz, tx, ty, tz)", &frame, &sec, &nanosec,
                          &w->wrench.force.x, &w->wrench.force.y, &w->wrench.force.z,
                          &w->wrench.torque.x, &w->wrench.torque.y, &w->wrench.torque.z)) {
        return -1;
    }
    if (sec < INT32_MIN || sec > INT32_MAX || nanosec < 0 || nanosec > UINT32_MAX) {
        PyErr_SetString(PyExc_ValueError, "external_wrenches: stamp out of range");
        return -1;
    }
    w->header.stamp.sec = (int32_t)sec;
    w->header.stamp.nanosec = (uint32_t)nanosec;
    return string_from_py(&w->header.frame_id, frame, "external_wrenches.header.frame_id");
}

static int request_points(RTrajectory *t, PyObject *const *arrays, PyObject *times, size_t width)
{
    static const char *const what[3] = {"positions", "velocities", "accelerations"};
    Py_buffer views[3], tview;
    int held[3] = {0, 0, 0}, f, status = -1;
    size_t i, k, total;
    const int64_t *stamps;
    if (get_items(times, &tview, -1, "lq", "time_from_start") < 0) {
        return -1;
    }
    k = (size_t)(tview.len / 16);
    if ((size_t)tview.len != 16 * k) {
        PyErr_SetString(PyExc_ValueError, "time_from_start: expected (k, 2) int64");
        goto done;
    }
    if (size_product(k, width, &total) < 0) {
        goto done;
    }
    for (f = 0; f < 3; f++) {
        if (arrays[f] != Py_None) {
            if (get_items(arrays[f], &views[f], (Py_ssize_t)total, "d", what[f]) < 0) {
                goto done;
            }
            held[f] = 1;
        }
    }
    if (!held[0]) {
        PyErr_SetString(PyExc_ValueError, "positions: required");
        goto done;
    }
    if (points_alloc(&t->points, k) < 0) {
        goto done;
    }
    stamps = (const int64_t *)tview.buf;
    for (i = 0; i < k; i++) {
        RPoint *p = &t->points.data[i];
        if (stamps[2 * i] < INT32_MIN || stamps[2 * i] > INT32_MAX || stamps[2 * i + 1] < 0 ||
            stamps[2 * i + 1] > UINT32_MAX) {
            PyErr_Format(PyExc_ValueError, "time_from_start[%zu]: out of range", i);
            goto done;
        }
        p->time_from_start.sec = (int32_t)stamps[2 * i];
        p->time_from_start.nanosec = (uint32_t)stamps[2 * i + 1];
        for (f = 0; f < 3; f++) {
            if (held[f] && doubles_set(point_field(p, f),
                                       (const double *)views[f].buf + i * width, width) < 0) {
                goto done;
            }
        }
    }
    status = 0;
done:
    for (f = 0; f < 3; f++) {
        if (held[f]) {
            PyBuffer_Release(&views[f]);
        }
    }
    PyBuffer_Release(&tview);
    return status;
}

static int request_fill(RRequest *r, PyObject *wire)
{
    PyObject *names, *wrenches;
    PyObject *arrays[3];
    size_t i, width, count;
    if (!PyTuple_Check(wire) || PyTuple_GET_SIZE(wire) != 10) {
        PyErr_SetString(PyExc_TypeError, "_wire: expected a tuple of 10");
        return -1;
    }
    names = PyTuple_GET_ITEM(wire, 0);
    wrenches = PyTuple_GET_ITEM(wire, 9);
    if (!PyList_Check(names) || !PyList_Check(wrenches)) {
        PyErr_SetString(PyExc_TypeError, "_wire: joint_names and external_wrenches must be lists");
        return -1;
    }
    width = (size_t)PyList_GET_SIZE(names);
    if (header_from_py(&r->trajectory.header, PyTuple_GET_ITEM(wire, 1), "header") < 0 ||
        strings_alloc(&r->trajectory.joint_names, width) < 0) {
        return -1;
    }
    for (i = 0; i < width; i++) {
        if (string_from_py(&r->trajectory.joint_names.data[i], PyList_GET_ITEM(names, i),
                           "joint_names") < 0) {
            return -1;
        }
    }
    for (i = 0; i < 3; i++) {
        arrays[i] = PyTuple_GET_ITEM(wire, 2 + i);
    }
    if (request_points(&r->trajectory, arrays, PyTuple_GET_ITEM(wire, 5), width) < 0) {
        return -1;
    }
    for (i = 0; i < 3; i++) {
        int truth = PyObject_IsTrue(PyTuple_GET_ITEM(wire, 6 + i));
        bool *flag = i == 0 ? &r->include_gravity : i == 1 ? &r->include_friction
                                                           : &r->include_payload;
        if (truth < 0) {
            return -1;
        }
        *flag = truth != 0;
    }
    count = (size_t)PyList_GET_SIZE(wrenches);
    if (r->external_wrenches.data != NULL || r->external_wrenches.size != 0) {
        PyErr_SetString(PyExc_RuntimeError, "wrench sequence not empty");
        return -1;
    }
    if (count) {
        r->external_wrenches.data = calloc(count, sizeof(RWrenchStamped));
        if (r->external_wrenches.data == NULL) {
            PyErr_NoMemory();
            return -1;
        }
        r->external_wrenches.size = r->external_wrenches.capacity = count;
    }
    for (i = 0; i < count; i++) {
        if (wrench_from_py(&r->external_wrenches.data[i], PyList_GET_ITEM(wrenches, i)) < 0) {
            return -1;
        }
    }
    return 0;
}

static bool request_from_py(PyObject *obj, void *msg)
{
    int status;
    PyObject *wire = PyObject_GetAttrString(obj, "_wire");
    if (wire == NULL) {
        return false;
    }
    status = request_fill((RRequest *)msg, wire);
    Py_DECREF(wire);
    return status == 0;
}

/* ------------------------------------------------------ client: the response */

static PyObject *doubles_to_bytes(const RDoubleSeq *s)
{
    if (s->size > (size_t)(PY_SSIZE_T_MAX / 8)) {
        return PyErr_NoMemory();
    }
    return PyBytes_FromStringAndSize(s->size ? (const char *)s->data : "",
                                     (Py_ssize_t)(s->size * 8));
}

/* (success, message, joint_names, effort lengths (int64 bytes), efforts (float64 bytearray,
 *  concatenated), peak_effort (float64 bytes), within_limits, first_violation_index) */
static PyObject *response_to_py(void *msg)
{
    const RResponse *r = (const RResponse *)msg;
    const RPointSeq *points = &r->torques.points;
    PyObject *message, *names, *lengths, *efforts, *peak;
    size_t i, total = 0, at = 0;
    char *dst;
    for (i = 0; i < points->size; i++) {
        total += points->data[i].effort.size;
        if (total > (size_t)(PY_SSIZE_T_MAX / 8) || points->size > (size_t)(PY_SSIZE_T_MAX / 8)) {
            return PyErr_NoMemory();
        }
    }
    message = string_to_py(&r->message);
    names = message ? strings_to_py(&r->torques.joint_names) : NULL;
    lengths = names ? PyBytes_FromStringAndSize(NULL, (Py_ssize_t)(points->size * 8)) : NULL;
    efforts = lengths ? PyByteArray_FromStringAndSize(NULL, (Py_ssize_t)(total * 8)) : NULL;
    peak = efforts ? doubles_to_bytes(&r->peak_effort) : NULL;
    if (peak == NULL) {
        Py_XDECREF(message);
        Py_XDECREF(names);
        Py_XDECREF(lengths);
        Py_XDECREF(efforts);
        return NULL;
    }
    dst = PyByteArray_AS_STRING(efforts);
    for (i = 0; i < points->size; i++) {
        const RDoubleSeq *e = &points->data[i].effort;
        int64_t n = (int64_t)e->size;
        memcpy(PyBytes_AS_STRING(lengths) + 8 * i, &n, 8);
        if (e->size) {
            memcpy(dst + 8 * at, e->data, 8 * e->size);
        }
        at += e->size;
    }
    return Py_BuildValue("(ONNNNNOl)", r->success ? Py_True : Py_False, message, names, lengths,
                         efforts, peak, r->within_limits ? Py_True : Py_False,
                         (long)r->first_violation_index);
}

/* ------------------------------------------------------------------- module */

static void *capsule_pointer(PyObject *capsule, const char *what)
{
    void *pointer;
    if (!PyCapsule_CheckExact(capsule)) {
        PyErr_Format(PyExc_TypeError, "%s: expected a capsule", what);
        return NULL;
    }
    pointer = PyCapsule_GetPointer(capsule, PyCapsule_GetName(capsule));
    if (pointer == NULL && !PyErr_Occurred()) {
        PyErr_Format(PyExc_ValueError, "%s: empty capsule", what);
    }
    return pointer;
}

static PyObject *configure(PyObject *self, PyObject *args)
{
    PyObject *create, *destroy;
    void *c, *d;
    (void)self;
    if (!PyArg_ParseTuple(args, "OO", &create, &destroy) ||
        (c = capsule_pointer(create, "create")) == NULL ||
        (d = capsule_pointer(destroy, "destroy")) == NULL) {
        return NULL;
    }
    request_create = (create_fn)c;
    request_destroy = (destroy_fn)d;
    Py_RETURN_NONE;
}

static PyObject *struct_sizes(PyObject *self, PyObject *unused)
{
    (void)self;
    (void)unused;
    return Py_BuildValue("{s:n,s:n,s:n,s:n}", "request", (Py_ssize_t)sizeof(RRequest),
                         "response", (Py_ssize_t)sizeof(RResponse), "point",
                         (Py_ssize_t)sizeof(RPoint), "wrench", (Py_ssize_t)sizeof(RWrenchStamped));
}

static PyMethodDef methods[] = {
    {"configure", configure, METH_VARARGS,
     "configure(create, destroy): rosidl's InverseDynamics_Request create/destroy capsules."},
    {"view_info", view_info, METH_O,
     "view_info(view) -> (points, joint_names, (sec, nanosec, frame_id), include_gravity, "
     "include_friction, include_payload, [(frame_id, sec, nanosec, fx, fy, fz, tx, ty, tz)])"},
    {"view_lengths", view_lengths, METH_VARARGS,
     "view_lengths(view, field) -> int64 bytes: each point's number of values of field "
     "(0 positions, 1 velocities, 2 accelerations, 3 effort)."},
    {"view_stack", view_stack, METH_VARARGS,
     "view_stack(view, field, width) -> bytearray of (k, width) float64; ValueError naming the "
     "first point whose field has not width values."},
    {"struct_sizes", struct_sizes, METH_NOARGS, "Sizes (bytes) of the generated C structs used."},
    {NULL, NULL, 0, NULL}
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_native_srv_codec",
    "InverseDynamics request/response conversions for rclpy (see armdyn_ros.wire.fast_srv_types).",
    -1, methods, NULL, NULL, NULL, NULL
};

static int add_function(PyObject *m, const char *name, void *function)
{
    PyObject *capsule = PyCapsule_New(function, NULL, NULL);
    if (capsule == NULL) {
        return -1;
    }
    if (PyModule_AddObject(m, name, capsule) < 0) {
        Py_DECREF(capsule);
        return -1;
    }
    return 0;
}

PyMODINIT_FUNC PyInit__native_srv_codec(void)
{
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) {
        return NULL;
    }
    if (add_function(m, "REQUEST_TO_VIEW", (void *)request_to_view) < 0 ||
        add_function(m, "REQUEST_FROM_PY", (void *)request_from_py) < 0 ||
        add_function(m, "RESPONSE_FROM_PY", (void *)response_from_py) < 0 ||
        add_function(m, "RESPONSE_TO_PY", (void *)response_to_py) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
