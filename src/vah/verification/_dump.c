/* Compact JSON of ints, None, lists, tuples and int-keyed dicts (optional, compiled).
 *
 * dumps(obj) -> bytes, or None when obj holds anything else (a float, a str, a bool, an
 * int outside 64 bits, a dict key that is not an int). The bytes are what pydantic's
 * model_dump_json writes for such a value of a field typed with ints, (x, y) cells,
 * lists and dict[int, int] (and json.dumps with separators=(",", ":")): dict keys as
 * strings, in insertion order, no spaces. V's input records of a large fleet hold
 * millions of such dict entries (each stand-off's reach, arrival, detour, excess);
 * record.py splices their JSON into the record's (`dump_json_spliced`).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

typedef struct {
    char *buf;
    Py_ssize_t len, cap;
} Out;

static int grow(Out *o, Py_ssize_t need) {
    if (o->len + need <= o->cap) return 0;
    Py_ssize_t cap = o->cap ? o->cap : 4096;
    while (cap < o->len + need) cap *= 2;
    char *b = PyMem_Realloc(o->buf, (size_t)cap);
    if (!b) {
        PyErr_NoMemory();
        return -1;
    }
    o->buf = b, o->cap = cap;
    return 0;
}

static int put(Out *o, const char *s, Py_ssize_t n) {
    if (grow(o, n) < 0) return -1;
    memcpy(o->buf + o->len, s, (size_t)n);
    o->len += n;
    return 0;
}

/* 1: written, 0: not an exact int in 64 bits (nothing written), -1: error */
static int put_int(Out *o, PyObject *v, int quoted) {
    if (!PyLong_CheckExact(v)) return 0;
    int overflow = 0;
    long long x = PyLong_AsLongLongAndOverflow(v, &overflow);
    if (overflow) return 0;
    if (x == -1 && PyErr_Occurred()) return -1;
    char tmp[24];
    int k = 24;
    unsigned long long u = x < 0 ? 0ULL - (unsigned long long)x : (unsigned long long)x;
    do {
        tmp[--k] = (char)('0' + u % 10);
        u /= 10;
    } while (u);
    if (x < 0) tmp[--k] = '-';
    if (grow(o, 26) < 0) return -1;
    if (quoted) o->buf[o->len++] = '"';
    memcpy(o->buf + o->len, tmp + k, (size_t)(24 - k));
    o->len += 24 - k;
    if (quoted) o->buf[o->len++] = '"';
    return 1;
}

/* 1: written, 0: unsupported value somewhere (the output is then discarded), -1: error */
static int put_obj(Out *o, PyObject *v, int depth) {
    if (depth > 64) return 0;
    if (PyLong_CheckExact(v)) return put_int(o, v, 0);
    if (v == Py_None) return put(o, "null", 4) < 0 ? -1 : 1;
    if (PyList_CheckExact(v) || PyTuple_CheckExact(v)) {
        Py_ssize_t n = PySequence_Fast_GET_SIZE(v);
        PyObject **items = PySequence_Fast_ITEMS(v);
        if (put(o, "[", 1) < 0) return -1;
        for (Py_ssize_t i = 0; i < n; i++) {
            if (i && put(o, ",", 1) < 0) return -1;
            int r = put_obj(o, items[i], depth + 1);
            if (r <= 0) return r;
        }
        return put(o, "]", 1) < 0 ? -1 : 1;
    }
    if (PyDict_CheckExact(v)) {
        Py_ssize_t pos = 0, i = 0;
        PyObject *k, *x;
        if (put(o, "{", 1) < 0) return -1;
        while (PyDict_Next(v, &pos, &k, &x)) {
            if (i++ && put(o, ",", 1) < 0) return -1;
            int r = put_int(o, k, 1);
            if (r <= 0) return r;
            if (put(o, ":", 1) < 0) return -1;
            r = put_obj(o, x, depth + 1);
            if (r <= 0) return r;
        }
        return put(o, "}", 1) < 0 ? -1 : 1;
    }
    return 0;
}

static PyObject *dumps(PyObject *self, PyObject *obj) {
    (void)self;
    Out o = {NULL, 0, 0};
    int r = put_obj(&o, obj, 0);
    PyObject *res = NULL;
    if (r > 0) res = PyBytes_FromStringAndSize(o.buf, o.len);
    else if (r == 0) res = Py_NewRef(Py_None);
    PyMem_Free(o.buf);
    return res;
}

static PyMethodDef methods[] = {
    {"dumps", dumps, METH_O, "Compact JSON bytes of ints, lists, tuples, int-keyed dicts."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_dump", NULL, -1, methods};

PyMODINIT_FUNC PyInit__dump(void) { return PyModule_Create(&module); }
