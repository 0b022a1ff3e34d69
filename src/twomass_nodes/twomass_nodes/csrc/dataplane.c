/* The compiled sample path under an rclpy node (``twomass_nodes.dataplane``):
 * sensor_msgs/JointState read and written through rcl directly, on the rcl node of an
 * rclpy Node (CPython extension ``twomass_nodes._dataplane``).
 *
 * The rclpy executor pays, per message, for its wait-set rebuild, its Python callbacks
 * and the message conversion; here a reader waits in rcl_wait with the GIL released and
 * takes a message into a preallocated C struct, and a writer fills a preallocated
 * message and calls rcl_publish. Only (t_ns, positions) cross into Python.
 *
 *   Reader(node, topic, depth, transient_local)  .wait(timeout_s) -> bool
 *                                                .take() -> (t_ns, (p0, p1, ...)) | None
 *   Writer(node, topic, names, depth, transient_local)  .publish(t_ns, values)
 *   Taker(node)  .add(topic, type_support, reliable, transient_local, depth) -> index
 *                .take(most) -> [(index, CDR bytes, received_ns), ...]
 *   all: .close() (before the rclpy node is destroyed)
 *   Watchdog(timeout_s, message, code)  .pet()  .close(): a thread without the GIL that
 *                ends the process (message on stderr, exit code) when not petted in time
 *
 * QoS: reliable, keep last `depth`, transient local or volatile: the topic contract's
 * sample profiles, so these endpoints match rclpy's on the same topics.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>
#include <rmw/serialized_message.h>
#include <rosidl_runtime_c/primitives_sequence_functions.h>
#include <rosidl_runtime_c/string_functions.h>
#include <sensor_msgs/msg/joint_state.h>

#include <errno.h>
#include <pthread.h>
#include <stdatomic.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* A teardown step whose failure leaves nothing to do but go on (its error is cleared). */
#define TEARDOWN(call) do { if ((call) != RCL_RET_OK) rcl_reset_error(); } while (0)

static const rosidl_message_type_support_t *joint_state_ts(void) {
    return ROSIDL_GET_MSG_TYPE_SUPPORT(sensor_msgs, msg, JointState);
}

/* The rcl_node_t * and rcl_context_t * of an rclpy Node (its `handle.pointer` and
 * `context.handle.pointer`: rclpy exposes both as integers). */
static int node_pointers(PyObject *node, rcl_node_t **n, rcl_context_t **c) {
    PyObject *h = PyObject_GetAttrString(node, "handle");
    PyObject *p = h ? PyObject_GetAttrString(h, "pointer") : NULL;
    PyObject *ctx = PyObject_GetAttrString(node, "context");
    PyObject *ch = ctx ? PyObject_GetAttrString(ctx, "handle") : NULL;
    PyObject *cp = ch ? PyObject_GetAttrString(ch, "pointer") : NULL;
    int ok = p && cp;
    if (ok) {
        *n = (rcl_node_t *)PyLong_AsVoidPtr(p);
        *c = (rcl_context_t *)PyLong_AsVoidPtr(cp);
        ok = !PyErr_Occurred();
    }
    Py_XDECREF(h); Py_XDECREF(p); Py_XDECREF(ctx); Py_XDECREF(ch); Py_XDECREF(cp);
    return ok ? 0 : -1;
}

static rmw_qos_profile_t sample_qos(size_t depth, int transient_local) {
    rmw_qos_profile_t q = rmw_qos_profile_default;
    q.history = RMW_QOS_POLICY_HISTORY_KEEP_LAST;
    q.depth = depth;
    q.reliability = RMW_QOS_POLICY_RELIABILITY_RELIABLE;
    q.durability = transient_local ? RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL
                                   : RMW_QOS_POLICY_DURABILITY_VOLATILE;
    return q;
}

static PyObject *rcl_failed(const char *what) {
    PyErr_Format(PyExc_RuntimeError, "%s: %s", what, rcl_get_error_string().str);
    rcl_reset_error();
    return NULL;
}

/* -- Reader ---------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    PyObject *owner; /* the rclpy Node: it must outlive the subscription */
    rcl_node_t *node;
    rcl_subscription_t sub;
    rcl_wait_set_t ws;
    sensor_msgs__msg__JointState msg;
    int open;
} Reader;

static int Reader_init(Reader *self, PyObject *args, PyObject *kw) {
    static char *names[] = {"node", "topic", "depth", "transient_local", NULL};
    PyObject *node; const char *topic; Py_ssize_t depth = 1000; int tl = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "Os|np", names, &node, &topic, &depth, &tl))
        return -1;
    rcl_context_t *ctx;
    if (node_pointers(node, &self->node, &ctx) < 0) return -1;
    self->sub = rcl_get_zero_initialized_subscription();
    rcl_subscription_options_t o = rcl_subscription_get_default_options();
    o.qos = sample_qos((size_t)depth, tl);
    if (rcl_subscription_init(&self->sub, self->node, joint_state_ts(), topic, &o) != RCL_RET_OK) {
        rcl_failed("subscription"); return -1;
    }
    self->ws = rcl_get_zero_initialized_wait_set();
    if (rcl_wait_set_init(&self->ws, 1, 0, 0, 0, 0, 0, ctx, rcl_get_default_allocator())
        != RCL_RET_OK) {
        TEARDOWN(rcl_subscription_fini(&self->sub, self->node));
        rcl_failed("wait set"); return -1;
    }
    sensor_msgs__msg__JointState__init(&self->msg);
    Py_INCREF(node);
    self->owner = node;
    self->open = 1;
    return 0;
}

static void Reader_close_impl(Reader *self) {
    if (!self->open) return;
    self->open = 0;
    TEARDOWN(rcl_wait_set_fini(&self->ws));
    TEARDOWN(rcl_subscription_fini(&self->sub, self->node));
    sensor_msgs__msg__JointState__fini(&self->msg);
    Py_CLEAR(self->owner);
}

static PyObject *Reader_close(Reader *self, PyObject *unused) {
    Reader_close_impl(self);
    Py_RETURN_NONE;
}

static void Reader_dealloc(Reader *self) {
    Reader_close_impl(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Reader_wait(Reader *self, PyObject *arg) {
    double timeout = PyFloat_AsDouble(arg);
    if (PyErr_Occurred()) return NULL;
    if (!self->open) { PyErr_SetString(PyExc_ValueError, "reader is closed"); return NULL; }
    rcl_ret_t ret;
    Py_BEGIN_ALLOW_THREADS
    ret = rcl_wait_set_clear(&self->ws);
    if (ret == RCL_RET_OK) ret = rcl_wait_set_add_subscription(&self->ws, &self->sub, NULL);
    if (ret == RCL_RET_OK) ret = rcl_wait(&self->ws, (int64_t)(timeout * 1e9));
    Py_END_ALLOW_THREADS
    if (ret == RCL_RET_TIMEOUT) Py_RETURN_FALSE;
    if (ret != RCL_RET_OK) return rcl_failed("wait");
    return PyBool_FromLong(self->ws.subscriptions[0] != NULL);
}

static PyObject *Reader_take(Reader *self, PyObject *unused) {
    if (!self->open) { PyErr_SetString(PyExc_ValueError, "reader is closed"); return NULL; }
    rmw_message_info_t info = rmw_get_zero_initialized_message_info();
    rcl_ret_t ret = rcl_take(&self->sub, &self->msg, &info, NULL);
    if (ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED) Py_RETURN_NONE;
    if (ret != RCL_RET_OK) return rcl_failed("take");
    const builtin_interfaces__msg__Time *s = &self->msg.header.stamp;
    long long t_ns = (long long)s->sec * 1000000000LL + (long long)s->nanosec;
    size_t n = self->msg.position.size;
    PyObject *pos = PyTuple_New((Py_ssize_t)n);
    if (!pos) return NULL;
    for (size_t i = 0; i < n; i++)
        PyTuple_SET_ITEM(pos, (Py_ssize_t)i, PyFloat_FromDouble(self->msg.position.data[i]));
    return Py_BuildValue("(LN)", t_ns, pos);
}

static PyMethodDef Reader_methods[] = {
    {"wait", (PyCFunction)Reader_wait, METH_O, "wait(timeout_s): a message is ready"},
    {"take", (PyCFunction)Reader_take, METH_NOARGS, "take(): (t_ns, positions) or None"},
    {"close", (PyCFunction)Reader_close, METH_NOARGS, "close(): before the node goes"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject ReaderType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_dataplane.Reader",
    .tp_basicsize = sizeof(Reader),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Reader_init,
    .tp_dealloc = (destructor)Reader_dealloc,
    .tp_methods = Reader_methods,
};

/* -- Writer ---------------------------------------------------------------------- */

typedef struct {
    PyObject_HEAD
    PyObject *owner;
    rcl_node_t *node;
    rcl_publisher_t pub;
    sensor_msgs__msg__JointState msg;
    int open;
} Writer;

static int Writer_init(Writer *self, PyObject *args, PyObject *kw) {
    static char *kws[] = {"node", "topic", "names", "depth", "transient_local", NULL};
    PyObject *node, *names; const char *topic; Py_ssize_t depth = 1000; int tl = 1;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "OsO|np", kws, &node, &topic, &names, &depth,
                                     &tl))
        return -1;
    PyObject *seq = PySequence_Fast(names, "names: a sequence of str");
    if (!seq) return -1;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    rcl_context_t *ctx;
    if (node_pointers(node, &self->node, &ctx) < 0) { Py_DECREF(seq); return -1; }
    sensor_msgs__msg__JointState__init(&self->msg);
    if (!rosidl_runtime_c__String__Sequence__init(&self->msg.name, (size_t)n) ||
        !rosidl_runtime_c__double__Sequence__init(&self->msg.position, (size_t)n)) {
        Py_DECREF(seq); PyErr_NoMemory(); return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        const char *s = PyUnicode_AsUTF8(PySequence_Fast_GET_ITEM(seq, i));
        if (!s || !rosidl_runtime_c__String__assign(&self->msg.name.data[i], s)) {
            Py_DECREF(seq);
            sensor_msgs__msg__JointState__fini(&self->msg);
            if (!PyErr_Occurred()) PyErr_NoMemory();
            return -1;
        }
    }
    Py_DECREF(seq);
    self->pub = rcl_get_zero_initialized_publisher();
    rcl_publisher_options_t o = rcl_publisher_get_default_options();
    o.qos = sample_qos((size_t)depth, tl);
    if (rcl_publisher_init(&self->pub, self->node, joint_state_ts(), topic, &o) != RCL_RET_OK) {
        sensor_msgs__msg__JointState__fini(&self->msg);
        rcl_failed("publisher"); return -1;
    }
    Py_INCREF(node);
    self->owner = node;
    self->open = 1;
    return 0;
}

static void Writer_close_impl(Writer *self) {
    if (!self->open) return;
    self->open = 0;
    TEARDOWN(rcl_publisher_fini(&self->pub, self->node));
    sensor_msgs__msg__JointState__fini(&self->msg);
    Py_CLEAR(self->owner);
}

static PyObject *Writer_close(Writer *self, PyObject *unused) {
    Writer_close_impl(self);
    Py_RETURN_NONE;
}

static void Writer_dealloc(Writer *self) {
    Writer_close_impl(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyObject *Writer_publish(Writer *self, PyObject *args) {
    long long t_ns; PyObject *values;
    if (!PyArg_ParseTuple(args, "LO", &t_ns, &values)) return NULL;
    if (!self->open) { PyErr_SetString(PyExc_ValueError, "writer is closed"); return NULL; }
    PyObject *seq = PySequence_Fast(values, "values: a sequence of float");
    if (!seq) return NULL;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    if ((size_t)n != self->msg.position.size) {
        Py_DECREF(seq);
        return PyErr_Format(PyExc_ValueError, "expected %zu values, got %zd",
                            self->msg.position.size, n);
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        double v = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(seq, i));
        if (v == -1.0 && PyErr_Occurred()) { Py_DECREF(seq); return NULL; }
        self->msg.position.data[i] = v;
    }
    Py_DECREF(seq);
    self->msg.header.stamp.sec = (int32_t)(t_ns / 1000000000LL);
    self->msg.header.stamp.nanosec = (uint32_t)(t_ns % 1000000000LL);
    rcl_ret_t ret;
    Py_BEGIN_ALLOW_THREADS
    ret = rcl_publish(&self->pub, &self->msg, NULL);
    Py_END_ALLOW_THREADS
    if (ret != RCL_RET_OK) return rcl_failed("publish");
    Py_RETURN_NONE;
}

static PyMethodDef Writer_methods[] = {
    {"publish", (PyCFunction)Writer_publish, METH_VARARGS, "publish(t_ns, values)"},
    {"close", (PyCFunction)Writer_close, METH_NOARGS, "close(): before the node goes"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject WriterType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_dataplane.Writer",
    .tp_basicsize = sizeof(Writer),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Writer_init,
    .tp_dealloc = (destructor)Writer_dealloc,
    .tp_methods = Writer_methods,
};

/* -- Taker: serialized messages of many topics, in batches ------------------------- */
/* A recorder needs the bytes as received, of any type, and no wake-up per message: the
 * subscriptions here are not in rclpy's wait set; a periodic take() collects what they
 * hold, each message with the time it was received. */

typedef struct {
    PyObject_HEAD
    PyObject *owner;
    rcl_node_t *node;
    rcl_subscription_t **subs;
    Py_ssize_t n, cap;
    rcl_serialized_message_t buf;
    int open;
} Taker;

static int Taker_init(Taker *self, PyObject *args, PyObject *kw) {
    static char *kws[] = {"node", NULL};
    PyObject *node;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "O", kws, &node)) return -1;
    rcl_context_t *ctx;
    if (node_pointers(node, &self->node, &ctx) < 0) return -1;
    self->buf = rmw_get_zero_initialized_serialized_message();
    rcutils_allocator_t a = rcutils_get_default_allocator();
    if (rmw_serialized_message_init(&self->buf, 4096, &a) != RMW_RET_OK) {
        rcl_failed("serialized message"); return -1;
    }
    self->subs = NULL;
    self->n = self->cap = 0;
    Py_INCREF(node);
    self->owner = node;
    self->open = 1;
    return 0;
}

static void Taker_close_impl(Taker *self) {
    if (!self->open) return;
    self->open = 0;
    for (Py_ssize_t i = 0; i < self->n; i++) {
        if (!self->subs[i]) continue;  /* removed */
        TEARDOWN(rcl_subscription_fini(self->subs[i], self->node));
        PyMem_Free(self->subs[i]);
    }
    PyMem_Free(self->subs);
    self->subs = NULL;
    self->n = self->cap = 0;
    if (rmw_serialized_message_fini(&self->buf) != RMW_RET_OK) rcl_reset_error();
    Py_CLEAR(self->owner);
}

static PyObject *Taker_close(Taker *self, PyObject *unused) {
    Taker_close_impl(self);
    Py_RETURN_NONE;
}

static void Taker_dealloc(Taker *self) {
    Taker_close_impl(self);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

/* add(topic, type_support, reliable, transient_local, depth) -> index of the topic */
static PyObject *Taker_add(Taker *self, PyObject *args) {
    const char *topic; PyObject *cap; int reliable, tl; Py_ssize_t depth;
    if (!PyArg_ParseTuple(args, "sOppn", &topic, &cap, &reliable, &tl, &depth)) return NULL;
    if (!self->open) { PyErr_SetString(PyExc_ValueError, "taker is closed"); return NULL; }
    if (!PyCapsule_CheckExact(cap)) {
        PyErr_SetString(PyExc_TypeError, "type_support: a message type's capsule");
        return NULL;
    }
    const rosidl_message_type_support_t *ts =
        PyCapsule_GetPointer(cap, PyCapsule_GetName(cap));
    if (!ts) return NULL;
    if (self->n == self->cap) {
        Py_ssize_t cap2 = self->cap ? 2 * self->cap : 16;
        rcl_subscription_t **grown = PyMem_Realloc(self->subs, (size_t)cap2 * sizeof *grown);
        if (!grown) return PyErr_NoMemory();
        self->subs = grown;
        self->cap = cap2;
    }
    rcl_subscription_t *sub = PyMem_Malloc(sizeof *sub);
    if (!sub) return PyErr_NoMemory();
    *sub = rcl_get_zero_initialized_subscription();
    rcl_subscription_options_t o = rcl_subscription_get_default_options();
    o.qos = sample_qos((size_t)depth, tl);
    if (!reliable) o.qos.reliability = RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT;
    if (rcl_subscription_init(sub, self->node, ts, topic, &o) != RCL_RET_OK) {
        PyMem_Free(sub);
        return rcl_failed("subscription");
    }
    self->subs[self->n] = sub;
    return PyLong_FromSsize_t(self->n++);
}

/* remove(index): the subscription goes (a viewer's client left); the index is not reused */
static PyObject *Taker_remove(Taker *self, PyObject *arg) {
    Py_ssize_t i = PyLong_AsSsize_t(arg);
    if (i < 0 && PyErr_Occurred()) return NULL;
    if (!self->open) { PyErr_SetString(PyExc_ValueError, "taker is closed"); return NULL; }
    if (i < 0 || i >= self->n || !self->subs[i]) {
        PyErr_Format(PyExc_IndexError, "no subscription %zd", i);
        return NULL;
    }
    rcl_subscription_t *sub = self->subs[i];
    self->subs[i] = NULL;
    rcl_ret_t ret = rcl_subscription_fini(sub, self->node);
    PyMem_Free(sub);
    if (ret != RCL_RET_OK) return rcl_failed("subscription fini");
    Py_RETURN_NONE;
}

/* take(most) -> [(index, bytes, received_ns), ...]: what every subscription holds, topic
 * by topic, at most `most` messages in all. */
static PyObject *Taker_take(Taker *self, PyObject *arg) {
    Py_ssize_t most = PyLong_AsSsize_t(arg);
    if (most < 0 && PyErr_Occurred()) return NULL;
    if (!self->open) { PyErr_SetString(PyExc_ValueError, "taker is closed"); return NULL; }
    PyObject *out = PyList_New(0);
    if (!out) return NULL;
    for (Py_ssize_t i = 0; i < self->n && PyList_GET_SIZE(out) < most; i++) {
        while (self->subs[i] && PyList_GET_SIZE(out) < most) {
            rmw_message_info_t info = rmw_get_zero_initialized_message_info();
            rcl_ret_t ret = rcl_take_serialized_message(self->subs[i], &self->buf, &info, NULL);
            if (ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED) break;
            if (ret != RCL_RET_OK) { Py_DECREF(out); return rcl_failed("take"); }
            PyObject *item = Py_BuildValue("(ny#L)", i, (const char *)self->buf.buffer,
                                           (Py_ssize_t)self->buf.buffer_length,
                                           (long long)info.received_timestamp);
            if (!item || PyList_Append(out, item) < 0) {
                Py_XDECREF(item); Py_DECREF(out); return NULL;
            }
            Py_DECREF(item);
        }
    }
    return out;
}

static PyMethodDef Taker_methods[] = {
    {"add", (PyCFunction)Taker_add, METH_VARARGS,
     "add(topic, type_support, reliable, transient_local, depth) -> index"},
    {"take", (PyCFunction)Taker_take, METH_O,
     "take(most) -> [(index, bytes, received_ns), ...]"},
    {"remove", (PyCFunction)Taker_remove, METH_O,
     "remove(index): end that subscription"},
    {"close", (PyCFunction)Taker_close, METH_NOARGS, "close(): before the node goes"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject TakerType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_dataplane.Taker",
    .tp_basicsize = sizeof(Taker),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Taker_init,
    .tp_dealloc = (destructor)Taker_dealloc,
    .tp_methods = Taker_methods,
};

/* -- Watchdog: the end of a process whose Python has stopped ------------------------ */
/* A thread that holds the GIL while it blocks in a library stops every Python thread,
 * so only a thread that never needs the GIL can see it: this one sleeps in
 * pthread_cond_timedwait and ends the process when pet() has not been called for
 * timeout_s. */

typedef struct {
    PyObject_HEAD
    pthread_t thread;
    pthread_mutex_t lock;
    pthread_cond_t cond;
    _Atomic long long last_ns;
    long long timeout_ns;
    char *message;
    int code, running, closing;
} Watchdog;

static long long mono_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void *watchdog_main(void *arg) {
    Watchdog *w = arg;
    pthread_mutex_lock(&w->lock);
    while (!w->closing) {
        long long due = atomic_load(&w->last_ns) + w->timeout_ns;
        long long now = mono_ns();
        if (now >= due) {
            ssize_t ignored = write(STDERR_FILENO, w->message, strlen(w->message));
            (void)ignored;
            _exit(w->code);
        }
        struct timespec until = {(time_t)(due / 1000000000LL), (long)(due % 1000000000LL)};
        pthread_cond_timedwait(&w->cond, &w->lock, &until);
    }
    pthread_mutex_unlock(&w->lock);
    return NULL;
}

static int Watchdog_init(Watchdog *self, PyObject *args, PyObject *kw) {
    static char *kws[] = {"timeout_s", "message", "code", NULL};
    double timeout; const char *message; int code;
    if (!PyArg_ParseTupleAndKeywords(args, kw, "dsi", kws, &timeout, &message, &code))
        return -1;
    if (!(timeout > 0.0)) { PyErr_SetString(PyExc_ValueError, "timeout_s > 0"); return -1; }
    if (self->running) { PyErr_SetString(PyExc_ValueError, "already running"); return -1; }
    size_t n = strlen(message);
    self->message = PyMem_RawMalloc(n + 2);
    if (!self->message) { PyErr_NoMemory(); return -1; }
    memcpy(self->message, message, n);
    self->message[n] = '\n';
    self->message[n + 1] = '\0';
    self->timeout_ns = (long long)(timeout * 1e9);
    self->code = code;
    self->closing = 0;
    atomic_store(&self->last_ns, mono_ns());
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&self->cond, &ca);
    pthread_condattr_destroy(&ca);
    pthread_mutex_init(&self->lock, NULL);
    int err = pthread_create(&self->thread, NULL, watchdog_main, self);
    if (err) {
        PyErr_Format(PyExc_OSError, "watchdog thread: %s", strerror(err));
        return -1;
    }
    self->running = 1;
    return 0;
}

static void Watchdog_close_impl(Watchdog *self) {
    if (!self->running) return;
    pthread_mutex_lock(&self->lock);
    self->closing = 1;
    pthread_cond_signal(&self->cond);
    pthread_mutex_unlock(&self->lock);
    Py_BEGIN_ALLOW_THREADS
    pthread_join(self->thread, NULL);
    Py_END_ALLOW_THREADS
    self->running = 0;
    pthread_cond_destroy(&self->cond);
    pthread_mutex_destroy(&self->lock);
}

static PyObject *Watchdog_pet(Watchdog *self, PyObject *unused) {
    atomic_store(&self->last_ns, mono_ns());
    Py_RETURN_NONE;
}

static PyObject *Watchdog_close(Watchdog *self, PyObject *unused) {
    Watchdog_close_impl(self);
    Py_RETURN_NONE;
}

static void Watchdog_dealloc(Watchdog *self) {
    Watchdog_close_impl(self);
    PyMem_RawFree(self->message);
    Py_TYPE(self)->tp_free((PyObject *)self);
}

static PyMethodDef Watchdog_methods[] = {
    {"pet", (PyCFunction)Watchdog_pet, METH_NOARGS, "pet(): the process is alive"},
    {"close", (PyCFunction)Watchdog_close, METH_NOARGS, "close(): end the watch"},
    {NULL, NULL, 0, NULL}};

static PyTypeObject WatchdogType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "_dataplane.Watchdog",
    .tp_basicsize = sizeof(Watchdog),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_new = PyType_GenericNew,
    .tp_init = (initproc)Watchdog_init,
    .tp_dealloc = (destructor)Watchdog_dealloc,
    .tp_methods = Watchdog_methods,
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_dataplane",
                                    "JointState through rcl under an rclpy node", -1, NULL};

PyMODINIT_FUNC PyInit__dataplane(void) {
    if (PyType_Ready(&ReaderType) < 0 || PyType_Ready(&WriterType) < 0 ||
        PyType_Ready(&TakerType) < 0 || PyType_Ready(&WatchdogType) < 0)
        return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m) return NULL;
    Py_INCREF(&ReaderType);
    Py_INCREF(&WriterType);
    Py_INCREF(&TakerType);
    PyModule_AddObject(m, "Reader", (PyObject *)&ReaderType);
    PyModule_AddObject(m, "Writer", (PyObject *)&WriterType);
    PyModule_AddObject(m, "Taker", (PyObject *)&TakerType);
    Py_INCREF(&WatchdogType);
    PyModule_AddObject(m, "Watchdog", (PyObject *)&WatchdogType);
    return m;
}
