/* Compact JSON of ints, None, lists, tuples and int-keyed dicts (optional, compiled).
 *
 * dumps(obj) -> bytes, or None when obj holds anything else (a float, a str, a bool, an
 * int outside 64 bits, a dict key that is not an int). The bytes are what pydantic's
 * model_dump_json writes for such a value of a field typed with ints, (x, y) cells,
 * lists and dict[int, int] (and json.dumps with separators=(",", ":")): dict keys as
 * strings, in insertion order, no spaces. V's input records of a large fleet hold
 * millions of such dict entries (each stand-off's reach, arrival, detour, excess);
 * record.py splices their JSON into the record's (`dump_json_spliced`) through rows,
 * which writes values with the same code (dumps, one value, is what tests compare
 * with json.dumps).
 *
 * rows(dicts, names, kinds, keys, slot, given[, memo]) -> bytes or None: a list of models
 * (V's RobotInfo entries) from their field dicts, with bools and plain ASCII strings where
 * the caller's kinds say so, copying the rows a memo holds (see the function).
 *
 * by_column(robots, us, values, ok) -> dict or None: the dicts of those records'
 * stand-offs (reach, arrival, ...) from their arrays (standoffs.by_column).
 *
 * reuse_rows, reuse_scans, screen: loops of vah.methods.vah over the fleet's robots
 * (build_record's reuse of its entries, VAH._concerned's screening of the movers).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <math.h>
#include <string.h>

#include "../planning/_traj.h"

typedef long long ll;

/* the output, written into a bytes object grown in place (no copy at the end) */
typedef struct {
    PyObject *obj;
    char *buf;
    Py_ssize_t len, cap;
} Out;

static int grow(Out *o, Py_ssize_t need) {
    if (o->len + need <= o->cap) return 0;
    Py_ssize_t cap = o->cap ? o->cap : 4096;
    while (cap < o->len + need) cap *= 2;
    if (!o->obj) {
        if (!(o->obj = PyBytes_FromStringAndSize(NULL, cap))) return -1;
    } else if (_PyBytes_Resize(&o->obj, cap) < 0) {
        return -1; /* o->obj is NULL now */
    }
    o->buf = PyBytes_AS_STRING(o->obj), o->cap = cap;
    return 0;
}

/* the bytes written (r > 0), None (r == 0: a value it does not write) or NULL (r < 0) */
static PyObject *finish(Out *o, int r) {
    if (r > 0 && !o->obj && grow(o, 1) < 0) r = -1;
    if (r > 0 && _PyBytes_Resize(&o->obj, o->len) < 0) return NULL;
    if (r > 0) return o->obj;
    Py_CLEAR(o->obj);
    return r == 0 ? Py_NewRef(Py_None) : NULL;
}

static int put(Out *o, const char *s, Py_ssize_t n) {
    if (grow(o, n) < 0) return -1;
    memcpy(o->buf + o->len, s, (size_t)n);
    o->len += n;
    return 0;
}

/* an int (or int subclass: int.__repr__, as json) within 64 bits, quoted or not;
   1: written, 0: outside 64 bits (nothing written), -1: error */
static int put_long(Out *o, PyObject *v, int quoted) {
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

/* 1: written, 0: not an exact int in 64 bits (nothing written), -1: error */
static int put_int(Out *o, PyObject *v, int quoted) {
    return PyLong_CheckExact(v) ? put_long(o, v, quoted) : 0;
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
    Out o = {NULL, NULL, 0, 0};
    return finish(&o, put_obj(&o, obj, 0));
}

/* 1: an ASCII str with nothing to escape written quoted (a StrEnum gives its value);
   0: anything else */
static int put_str(Out *o, PyObject *v) {
    if (!PyUnicode_Check(v) || !PyUnicode_IS_ASCII(v)) return 0;
    Py_ssize_t n = PyUnicode_GET_LENGTH(v);
    const char *s = (const char *)PyUnicode_DATA(v);
    for (Py_ssize_t i = 0; i < n; i++)
        if (s[i] < 0x20 || s[i] == '"' || s[i] == '\\' || s[i] == 0x7f) return 0;
    if (grow(o, n + 2) < 0) return -1;
    o->buf[o->len++] = '"';
    memcpy(o->buf + o->len, s, (size_t)n);
    o->len += n;
    o->buf[o->len++] = '"';
    return 1;
}

/* rows(dicts, names, kinds, keys, slot, given[, memo]) -> bytes or None: the JSON list
   of models from their field dicts: for field k, keys[k] (the JSON before its value:
   '{"id":', ',"position":', ...) and then the value of dicts[j][names[k]], written by
   kind: b'b' a bool, b's' a str or None, anything else as dumps does; the field at
   index slot (-1: none) is given[j] (bytes, its JSON made by the caller). None when
   a value is of another kind or a dict's fields are not names, in that order (pydantic
   writes a model's fields in its dict's order).

   model (a type, or None): dicts holds instances of exactly that class (a frozen pydantic
   model), whose field dicts are read here; None (the result) when one is of another.

   memo (a list of len(dicts), or None): memo[j] = (item, given, row JSON) of row j's
   last writing. A row whose item is that same object (a frozen model or its dict, kept
   alive by the memo: its content is what it was) and whose given JSON is equal is
   copied, not written again: V's records repeat most robots' entries from call to call. */
/* a memo's given JSON against this call's: the same object or equal bytes */
static int same_json(PyObject *a, PyObject *b) {
    if (a == b) return 1;
    if (!PyBytes_CheckExact(a) || !PyBytes_CheckExact(b)) return 0;
    Py_ssize_t n = PyBytes_GET_SIZE(a);
    return n == PyBytes_GET_SIZE(b) && memcmp(PyBytes_AS_STRING(a), PyBytes_AS_STRING(b), (size_t)n) == 0;
}

static PyObject *rows(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *dicts, *names, *kinds, *keys, *given, *memo = Py_None, *model = Py_None;
    Py_ssize_t slot;
    if (!PyArg_ParseTuple(args, "O!O!O!O!nO!|OO", &PyList_Type, &dicts, &PyTuple_Type, &names,
                          &PyBytes_Type, &kinds, &PyTuple_Type, &keys, &slot, &PyList_Type,
                          &given, &memo, &model))
        return NULL;
    Py_ssize_t nf = PyTuple_GET_SIZE(names), nr = PyList_GET_SIZE(dicts);
    if (memo == Py_None) memo = NULL;
    if (model == Py_None) model = NULL;
    if (model && !PyType_Check(model)) {
        PyErr_SetString(PyExc_TypeError, "rows: model must be a type");
        return NULL;
    }
    if (memo && (!PyList_CheckExact(memo) || PyList_GET_SIZE(memo) != nr)) {
        PyErr_SetString(PyExc_ValueError, "rows: memo must be a list of one item per row");
        return NULL;
    }
    if (PyTuple_GET_SIZE(keys) != nf || PyBytes_GET_SIZE(kinds) != nf ||
        (slot >= 0 && PyList_GET_SIZE(given) != nr) || slot >= nf) {
        PyErr_SetString(PyExc_ValueError, "rows: inconsistent sizes");
        return NULL;
    }
    for (Py_ssize_t k = 0; k < nf; k++)
        if (!PyBytes_Check(PyTuple_GET_ITEM(keys, k)) || !PyUnicode_Check(PyTuple_GET_ITEM(names, k))) {
            PyErr_SetString(PyExc_TypeError, "rows: keys are bytes, names str");
            return NULL;
        }
    const char *kd = PyBytes_AS_STRING(kinds);
    Out o = {NULL, NULL, 0, 0};
    /* one allocation in the usual case: the given JSON plus a few hundred bytes a row */
    Py_ssize_t need = 2 + nr * 320;
    for (Py_ssize_t j = 0; slot >= 0 && j < nr; j++) {
        PyObject *g = PyList_GET_ITEM(given, j);
        if (PyBytes_Check(g)) need += PyBytes_GET_SIZE(g);
    }
    int r = grow(&o, need) < 0 ? -1 : 1;
    if (r > 0 && put(&o, "[", 1) < 0) r = -1;
    PyObject *d = NULL; /* (a new reference with model) */
    for (Py_ssize_t j = 0; j < nr && r > 0; j++) {
        PyObject *item = PyList_GET_ITEM(dicts, j);
        if (model ? Py_TYPE(item) != (PyTypeObject *)model : !PyDict_CheckExact(item)) {
            r = 0;
            break;
        }
        if (j && put(&o, ",", 1) < 0) {
            r = -1;
            break;
        }
        PyObject *gj = slot >= 0 ? PyList_GET_ITEM(given, j) : Py_None;
        if (memo) {
            PyObject *m = PyList_GET_ITEM(memo, j);
            if (PyTuple_CheckExact(m) && PyTuple_GET_SIZE(m) == 3 && PyTuple_GET_ITEM(m, 0) == item &&
                same_json(PyTuple_GET_ITEM(m, 1), gj)) {
                PyObject *b = PyTuple_GET_ITEM(m, 2);
                if (put(&o, PyBytes_AS_STRING(b), PyBytes_GET_SIZE(b)) < 0) r = -1;
                continue;
            }
        }
        const Py_ssize_t start = o.len;
        Py_CLEAR(d);
        if (model) {
            if (!(d = PyObject_GenericGetDict(item, NULL))) {
                r = -1;
                break;
            }
        } else {
            d = Py_NewRef(item);
        }
        if (!PyDict_CheckExact(d) || PyDict_GET_SIZE(d) != nf) {
            /* pydantic writes the dict's fields, in its order */
            r = 0;
            break;
        }
        Py_ssize_t pos = 0;
        for (Py_ssize_t k = 0; k < nf && r > 0; k++) {
            PyObject *name, *v;
            if (!PyDict_Next(d, &pos, &name, &v)) {
                r = 0;
                break;
            }
            PyObject *want = PyTuple_GET_ITEM(names, k);
            if (name != want && (!PyUnicode_Check(name) || PyUnicode_Compare(name, want) != 0)) {
                r = PyErr_Occurred() ? -1 : 0; /* another order: only pydantic knows */
                break;
            }
            PyObject *key = PyTuple_GET_ITEM(keys, k);
            if (put(&o, PyBytes_AS_STRING(key), PyBytes_GET_SIZE(key)) < 0) {
                r = -1;
                break;
            }
            if (k == slot) {
                PyObject *g = PyList_GET_ITEM(given, j);
                if (!PyBytes_Check(g)) r = 0;
                else if (put(&o, PyBytes_AS_STRING(g), PyBytes_GET_SIZE(g)) < 0) r = -1;
                continue;
            }
            if (kd[k] == 'b') {
                if (v == Py_True) r = put(&o, "true", 4) < 0 ? -1 : 1;
                else if (v == Py_False) r = put(&o, "false", 5) < 0 ? -1 : 1;
                else r = 0;
            } else if (kd[k] == 's') {
                r = v == Py_None ? (put(&o, "null", 4) < 0 ? -1 : 1) : put_str(&o, v);
            } else {
                r = put_obj(&o, v, 0);
            }
        }
        if (r > 0 && put(&o, "}", 1) < 0) r = -1;
        if (r > 0 && memo) { /* (a row not written, r <= 0, leaves its memo as it was) */
            PyObject *b = PyBytes_FromStringAndSize(o.buf + start, o.len - start);
            PyObject *m = b ? PyTuple_Pack(3, item, gj, b) : NULL;
            Py_XDECREF(b);
            if (!m) r = -1;
            else PyList_SetItem(memo, j, m); /* (steals m) */
        }
    }
    Py_XDECREF(d);
    if (r > 0 && put(&o, "]", 1) < 0) r = -1;
    return finish(&o, r);
}

/* by_column(robots, us, values, ok) -> dict or None: standoffs.by_column's loop (its
   docstring): u -> {robot: value} over the pairs ok marks, robots in order, stand-offs
   with none absent. values: a 2-D buffer of int32 or int64 (any strides), a row per u
   and a column per robot; ok: the same shape of bools. None for another buffer. */
static PyObject *by_column(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *usq, *values, *ok;
    if (!PyArg_ParseTuple(args, "OOOO", &robots, &usq, &values, &ok)) return NULL;
    PyObject *rs = PySequence_Fast(robots, "by_column: robots must be a sequence");
    if (!rs) return NULL;
    PyObject *us = PySequence_Fast(usq, "by_column: us must be a sequence");
    if (!us) {
        Py_DECREF(rs);
        return NULL;
    }
    Py_buffer vb, ob;
    if (PyObject_GetBuffer(values, &vb, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        Py_DECREF(rs), Py_DECREF(us);
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    if (PyObject_GetBuffer(ok, &ob, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        PyBuffer_Release(&vb);
        Py_DECREF(rs), Py_DECREF(us);
        PyErr_Clear();
        Py_RETURN_NONE;
    }
    PyObject *out = NULL;
    Py_ssize_t nu = PySequence_Fast_GET_SIZE(us), nr = PySequence_Fast_GET_SIZE(rs);
    const char *vf = vb.format ? vb.format : "B", *of = ob.format ? ob.format : "B";
    int vsz = (int)vb.itemsize;
    int fmt_ok = vb.ndim == 2 && ob.ndim == 2 && vb.shape[0] == nu && vb.shape[1] == nr &&
                 ob.shape[0] == nu && ob.shape[1] == nr && ob.itemsize == 1 &&
                 strcmp(of, "?") == 0 &&
                 ((vsz == 8 && (strcmp(vf, "l") == 0 || strcmp(vf, "q") == 0)) ||
                  (vsz == 4 && strcmp(vf, "i") == 0));
    if (!fmt_ok) {
        out = Py_NewRef(Py_None);
        goto done;
    }
    out = PyDict_New();
    if (!out) goto done;
    PyObject **ritems = PySequence_Fast_ITEMS(rs);
    for (Py_ssize_t u = 0; u < nu; u++) {
        PyObject *row = NULL;
        const char *vrow = (const char *)vb.buf + u * vb.strides[0];
        const char *orow = (const char *)ob.buf + u * ob.strides[0];
        for (Py_ssize_t j = 0; j < nr; j++) {
            if (!orow[j * ob.strides[1]]) continue;
            const char *p = vrow + j * vb.strides[1];
            long long x = vsz == 8 ? *(const int64_t *)p : (long long)*(const int32_t *)p;
            if (!row && !(row = PyDict_New())) goto fail;
            PyObject *xv = PyLong_FromLongLong(x);
            if (!xv || PyDict_SetItem(row, ritems[j], xv) < 0) {
                Py_XDECREF(xv);
                Py_DECREF(row);
                goto fail;
            }
            Py_DECREF(xv);
        }
        if (row) {
            int r = PyDict_SetItem(out, PySequence_Fast_GET_ITEM(us, u), row);
            Py_DECREF(row);
            if (r < 0) goto fail;
        }
    }
    goto done;
fail:
    Py_CLEAR(out);
done:
    PyBuffer_Release(&vb);
    PyBuffer_Release(&ob);
    Py_DECREF(rs), Py_DECREF(us);
    return out;
}


/* ---- json.dumps(obj, separators=(",", ":"), sort_keys=True), compiled (trace files) ----

   sorted_json(obj) -> str or None: the same text as that call (ensure_ascii, allow_nan:
   the json module's defaults) for None, bools, ints within 64 bits, floats, strs, lists,
   tuples and dicts whose keys are all strs or all ints (and the subclasses of these,
   written as json writes them: an int or str enum by its value). None for anything else
   (a deeper nesting than 200, another key or value type): the caller then runs json,
   which gives its result or its error. A 1000-robot trace is about 60 MB of JSON. */

static const char HEX[] = "0123456789abcdef";

/* json's ascii_escape_unicode: printable ASCII but '"' and '\\' as they are, short
   escapes for \b \f \n \r \t, the rest as \uXXXX (lower-case hex, surrogate pairs) */
static int put_jstr(Out *o, PyObject *v) {
    Py_ssize_t n = PyUnicode_GET_LENGTH(v);
    int kind = PyUnicode_KIND(v);
    const void *data = PyUnicode_DATA(v);
    if (grow(o, n + 2) < 0) return -1;
    o->buf[o->len++] = '"';
    for (Py_ssize_t i = 0; i < n; i++) {
        Py_UCS4 c = PyUnicode_READ(kind, data, i);
        if (c >= ' ' && c <= '~' && c != '\\' && c != '"') {
            if (grow(o, 2) < 0) return -1;
            o->buf[o->len++] = (char)c;
            continue;
        }
        if (grow(o, 13) < 0) return -1;
        char *b = o->buf + o->len;
        int k = 0;
        b[k++] = '\\';
        switch (c) {
        case '\\': b[k++] = '\\'; break;
        case '"': b[k++] = '"'; break;
        case '\b': b[k++] = 'b'; break;
        case '\f': b[k++] = 'f'; break;
        case '\n': b[k++] = 'n'; break;
        case '\r': b[k++] = 'r'; break;
        case '\t': b[k++] = 't'; break;
        default:
            if (c >= 0x10000) {
                Py_UCS4 hi = Py_UNICODE_HIGH_SURROGATE(c);
                b[k++] = 'u';
                b[k++] = HEX[(hi >> 12) & 0xf], b[k++] = HEX[(hi >> 8) & 0xf];
                b[k++] = HEX[(hi >> 4) & 0xf], b[k++] = HEX[hi & 0xf];
                c = Py_UNICODE_LOW_SURROGATE(c);
                b[k++] = '\\';
            }
            b[k++] = 'u';
            b[k++] = HEX[(c >> 12) & 0xf], b[k++] = HEX[(c >> 8) & 0xf];
            b[k++] = HEX[(c >> 4) & 0xf], b[k++] = HEX[c & 0xf];
        }
        o->len += k;
    }
    if (grow(o, 1) < 0) return -1;
    o->buf[o->len++] = '"';
    return 1;
}

/* json's float: float.__repr__, or NaN / Infinity / -Infinity */
static int put_float(Out *o, PyObject *v) {
    double d = PyFloat_AS_DOUBLE(v);
    if (!isfinite(d)) {
        const char *s = isnan(d) ? "NaN" : d > 0 ? "Infinity" : "-Infinity";
        return put(o, s, (Py_ssize_t)strlen(s)) < 0 ? -1 : 1;
    }
    PyObject *r = PyFloat_Type.tp_repr(v);
    if (!r) return -1;
    Py_ssize_t n;
    const char *s = PyUnicode_AsUTF8AndSize(r, &n);
    int out = !s ? -1 : put(o, s, n) < 0 ? -1 : 1;
    Py_DECREF(r);
    return out;
}

static int put_sorted(Out *o, PyObject *v, int depth);

/* a dict's items by sorted key (json's sort_keys); 0 when a key is neither a str nor an
   int, or the keys do not sort (mixed kinds: json raises then) */
static int put_sorted_dict(Out *o, PyObject *v, int depth) {
    if (PyDict_GET_SIZE(v) == 0) return put(o, "{}", 2) < 0 ? -1 : 1;
    PyObject *keys = PyDict_Keys(v);
    if (!keys) return -1;
    int r = 1;
    Py_ssize_t n = PyList_GET_SIZE(keys);
    for (Py_ssize_t i = 0; i < n && r > 0; i++) {
        PyObject *k = PyList_GET_ITEM(keys, i);
        if (PyBool_Check(k) || !(PyUnicode_Check(k) || PyLong_Check(k))) r = 0;
    }
    if (r > 0 && PyList_Sort(keys) < 0) {
        if (PyErr_ExceptionMatches(PyExc_TypeError)) {
            PyErr_Clear();
            r = 0;
        } else {
            r = -1;
        }
    }
    if (r > 0 && put(o, "{", 1) < 0) r = -1;
    for (Py_ssize_t i = 0; i < n && r > 0; i++) {
        PyObject *k = PyList_GET_ITEM(keys, i);
        if (i && put(o, ",", 1) < 0) {
            r = -1;
            break;
        }
        r = PyUnicode_Check(k) ? put_jstr(o, k) : put_long(o, k, 1);
        if (r <= 0) break;
        if (put(o, ":", 1) < 0) {
            r = -1;
            break;
        }
        PyObject *x = PyDict_GetItemWithError(v, k); /* borrowed */
        if (!x) {
            if (!PyErr_Occurred()) r = 0; /* (changed while written) */
            else r = -1;
            break;
        }
        Py_INCREF(x);
        r = put_sorted(o, x, depth + 1);
        Py_DECREF(x);
    }
    Py_DECREF(keys);
    return r > 0 ? (put(o, "}", 1) < 0 ? -1 : 1) : r;
}

static int put_sorted(Out *o, PyObject *v, int depth) {
    if (depth > 200) return 0;
    if (v == Py_None) return put(o, "null", 4) < 0 ? -1 : 1;
    if (v == Py_True) return put(o, "true", 4) < 0 ? -1 : 1;
    if (v == Py_False) return put(o, "false", 5) < 0 ? -1 : 1;
    if (PyUnicode_Check(v)) return put_jstr(o, v);
    if (PyLong_Check(v)) return put_long(o, v, 0);
    if (PyFloat_Check(v)) return put_float(o, v);
    /* exact containers only: json reads a subclass's items through its methods */
    if (PyList_CheckExact(v) || PyTuple_CheckExact(v)) {
        if (put(o, "[", 1) < 0) return -1;
        /* by index, as json (a list cannot shrink under us: nothing here runs Python) */
        for (Py_ssize_t i = 0; i < PySequence_Fast_GET_SIZE(v); i++) {
            if (i && put(o, ",", 1) < 0) return -1;
            PyObject *x = PySequence_Fast_GET_ITEM(v, i);
            Py_INCREF(x);
            int r = put_sorted(o, x, depth + 1);
            Py_DECREF(x);
            if (r <= 0) return r;
        }
        return put(o, "]", 1) < 0 ? -1 : 1;
    }
    if (PyDict_CheckExact(v)) return put_sorted_dict(o, v, depth);
    return 0;
}

static PyObject *sorted_json(PyObject *self, PyObject *obj) {
    (void)self;
    Out o = {NULL, NULL, 0, 0};
    PyObject *b = finish(&o, put_sorted(&o, obj, 0));
    if (!b || b == Py_None) return b;
    PyObject *s = PyUnicode_DecodeASCII(PyBytes_AS_STRING(b), PyBytes_GET_SIZE(b), NULL);
    Py_DECREF(b);
    return s;
}

/* ---- reuse_rows / reuse_scans: build_record's reuse of last call's entries ---- */

static PyObject *s_plan, *s_pos, *s_role, *s_delivered, *s_carrying, *s_standoff, *s_watch,
    *s_t0, *s_cells;

static int intern_names(void) {
    if (s_plan) return 0;
    const char *names[] = {"plan",     "pos",      "role", "delivered", "carrying",
                           "standoff", "watch",    "t0",   "cells"};
    PyObject **slots[] = {&s_plan,     &s_pos,      &s_role, &s_delivered, &s_carrying,
                          &s_standoff, &s_watch,    &s_t0,   &s_cells};
    for (int k = 0; k < 9; k++)
        if (!(*slots[k] = PyUnicode_InternFromString(names[k]))) return -1;
    return 0;
}

/* a.name == b: 1, 0, or -1 with the error set */
static int attr_eq(PyObject *a, PyObject *name, PyObject *b) {
    PyObject *v = PyObject_GetAttr(a, name);
    if (!v) return -1;
    int r = PyObject_RichCompareBool(v, b, Py_EQ); /* (identity first: ints, enums, sets) */
    Py_DECREF(v);
    return r;
}

/* vah.methods.vah._same_cells(a, b): 1, 0 or -1 */
static int same_cells(PyObject *a, PyObject *b) {
    PyObject *ca = PyObject_GetAttr(a, s_cells), *cb = ca ? PyObject_GetAttr(b, s_cells) : NULL;
    int r = -1;
    if (ca && cb) {
        Py_ssize_t la = PyObject_Length(ca), lb = la < 0 ? -1 : PyObject_Length(cb);
        if (la >= 0 && lb >= 0) r = la == lb ? PyObject_RichCompareBool(ca, cb, Py_EQ) : 0;
    }
    Py_XDECREF(ca);
    Py_XDECREF(cb);
    return r;
}

/* Is robot i's fast entry f (a 15-tuple) its entry again: `build_record`'s test. */
static int entry_holds(PyObject *r, PyObject *plan, PyObject *j, PyObject *f, PyObject *key,
                       PyObject *upd, PyObject *blocked, PyObject *xt, PyObject *epoch, ll t) {
    PyObject *f0 = PyTuple_GET_ITEM(f, 0);
    int ok = f0 == plan ? 1 : same_cells(f0, plan);
    if (ok <= 0) return ok;
    if (PyTuple_GET_ITEM(f, 1) != xt) {
        ok = PyObject_RichCompareBool(PyTuple_GET_ITEM(f, 13), epoch, Py_EQ);
        if (ok <= 0) return ok;
        ok = PyObject_IsTrue(PyTuple_GET_ITEM(f, 14));
        if (ok != 0) return ok < 0 ? -1 : 0;
    }
    Py_ssize_t k;
    PyObject *cells = plan_suffix(plan, t, s_t0, s_cells, "reuse_rows", &k);
    if (!cells) return -1;
    Py_DECREF(cells);
    ll fk = PyLong_AsLongLong(PyTuple_GET_ITEM(f, 2));
    if (fk == -1 && PyErr_Occurred()) return -1;
    if (k != fk) return 0;
    PyObject *names[] = {s_pos, s_role, s_delivered, s_carrying, s_standoff, s_watch};
    for (int m = 0; m < 6; m++) {
        ok = attr_eq(r, names[m], PyTuple_GET_ITEM(f, 3 + m));
        if (ok <= 0) return ok;
    }
    if (j != PyTuple_GET_ITEM(f, 9)) return 0;
    ok = PySet_Contains(upd, key);
    if (ok != 0) return ok < 0 ? -1 : 0;
    PyObject *bl = PyDict_GetItemWithError(blocked, key);
    if (!bl) {
        if (PyErr_Occurred()) return -1;
        bl = Py_None;
    }
    return PyObject_RichCompareBool(bl, PyTuple_GET_ITEM(f, 10), Py_EQ);
}

/* reuse_rows(robots (a list), jobs (a tuple), fast, upd, blocked, xt, epoch, t, digest) -> (infos, pieces,
   slow): `vah.methods.vah._reuse_rows` (its docstring), the loop over a large fleet that
   most robots of most calls pass. */
static PyObject *reuse_rows(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *jobs, *fast, *upd, *blocked, *xt, *epoch;
    ll t;
    int digest;
    if (!PyArg_ParseTuple(args, "O!O!O!O!O!OOLp:reuse_rows", &PyList_Type, &robots,
                          &PyTuple_Type, &jobs, &PyDict_Type, &fast, &PySet_Type, &upd,
                          &PyDict_Type, &blocked, &xt, &epoch, &t, &digest) ||
        intern_names() < 0)
        return NULL;
    Py_ssize_t n = PyList_GET_SIZE(robots);
    if (PyTuple_GET_SIZE(jobs) != n) {
        PyErr_SetString(PyExc_ValueError, "reuse_rows: robots and jobs differ in length");
        return NULL;
    }
    PyObject *infos = PyList_New(n), *pieces = PyList_New(digest ? n : 0), *slow = PyList_New(0);
    if (!infos || !pieces || !slow) goto fail;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *r = PyList_GET_ITEM(robots, i), *j = PyTuple_GET_ITEM(jobs, i);
        PyObject *key = PyLong_FromSsize_t(i);
        if (!key) goto fail;
        PyObject *f = PyDict_GetItemWithError(fast, key), *plan = NULL;
        int ok = 0;
        if (f && PyTuple_CheckExact(f) && PyTuple_GET_SIZE(f) == 15) {
            plan = PyObject_GetAttr(r, s_plan);
            ok = plan ? entry_holds(r, plan, j, f, key, upd, blocked, xt, epoch, t) : -1;
        } else if (!f && PyErr_Occurred()) {
            ok = -1;
        }
        if (ok > 0) {
            PyObject *info = PyTuple_GET_ITEM(f, 11), *piece = PyTuple_GET_ITEM(f, 12);
            Py_INCREF(info);
            PyList_SET_ITEM(infos, i, info);
            if (digest) {
                Py_INCREF(piece);
                PyList_SET_ITEM(pieces, i, piece);
            }
            if (PyTuple_GET_ITEM(f, 0) != plan) { /* a new plan of the same cells */
                PyObject *nf = PyTuple_New(15);
                if (!nf) ok = -1;
                for (Py_ssize_t m = 0; nf && m < 15; m++) {
                    PyObject *x = m ? PyTuple_GET_ITEM(f, m) : plan;
                    Py_INCREF(x);
                    PyTuple_SET_ITEM(nf, m, x);
                }
                if (nf && PyDict_SetItem(fast, key, nf) < 0) ok = -1;
                Py_XDECREF(nf);
            }
        } else if (ok == 0) {
            Py_INCREF(Py_None);
            PyList_SET_ITEM(infos, i, Py_None);
            if (digest) {
                Py_INCREF(Py_None);
                PyList_SET_ITEM(pieces, i, Py_None);
            }
            if (PyList_Append(slow, key) < 0) ok = -1;
        }
        Py_XDECREF(plan);
        Py_DECREF(key);
        if (ok < 0) goto fail;
    }
    PyObject *out = PyTuple_Pack(3, infos, pieces, slow);
    Py_DECREF(infos);
    Py_DECREF(pieces);
    Py_DECREF(slow);
    return out;
fail: /* (a list's unset items are NULL: its dealloc skips them) */
    Py_XDECREF(infos);
    Py_XDECREF(pieces);
    Py_XDECREF(slow);
    return NULL;
}

/* reuse_scans(robots, memo) -> (scans, slow): robot i's kept ScanInfo (memo[i] ==
   (pos, info)) while it stands on pos, else None and i in slow. */
static PyObject *reuse_scans(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *memo;
    if (!PyArg_ParseTuple(args, "O!O!:reuse_scans", &PyList_Type, &robots, &PyDict_Type, &memo) ||
        intern_names() < 0)
        return NULL;
    Py_ssize_t n = PyList_GET_SIZE(robots);
    PyObject *scans = PyList_New(n), *slow = PyList_New(0);
    if (!scans || !slow) goto fail;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *key = PyLong_FromSsize_t(i);
        if (!key) goto fail;
        PyObject *si = PyDict_GetItemWithError(memo, key);
        int ok = 0;
        if (si && PyTuple_CheckExact(si) && PyTuple_GET_SIZE(si) == 2) {
            ok = attr_eq(PyList_GET_ITEM(robots, i), s_pos, PyTuple_GET_ITEM(si, 0));
        } else if (!si && PyErr_Occurred()) {
            ok = -1;
        }
        if (ok > 0) {
            PyObject *x = PyTuple_GET_ITEM(si, 1);
            Py_INCREF(x);
            PyList_SET_ITEM(scans, i, x);
        } else if (ok == 0) {
            Py_INCREF(Py_None);
            PyList_SET_ITEM(scans, i, Py_None);
            if (PyList_Append(slow, key) < 0) ok = -1;
        }
        Py_DECREF(key);
        if (ok < 0) goto fail;
    }
    PyObject *out = PyTuple_Pack(2, scans, slow);
    Py_DECREF(scans);
    Py_DECREF(slow);
    return out;
fail:
    Py_XDECREF(scans);
    Py_XDECREF(slow);
    return NULL;
}

/* ---- screen: VAH._concerned's loop over the movers ---- */

static PyObject *s_planned_for, *s_targets;

/* an int32 map of n cells: its data, or NULL with a TypeError (view released by caller) */
static const int32_t *map_of(PyObject *m, Py_buffer *view, Py_ssize_t n) {
    if (PyObject_GetBuffer(m, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) return NULL;
    if (view->itemsize != 4 || view->len != 4 * n ||
        (view->format && strcmp(view->format, "i") != 0 && strcmp(view->format, "l") != 0)) {
        PyBuffer_Release(view);
        view->obj = NULL;
        PyErr_SetString(PyExc_TypeError, "screen: maps must be int32 arrays of n cells");
        return NULL;
    }
    return (const int32_t *)view->buf;
}

/* does plan's suffix from t (its cells from t - t0, its last one after) pass a seen cell?
   1, 0 or -1 with the error set */
static int meets(PyObject *plan, ll t, const ll *seen, Py_ssize_t ns) {
    Py_ssize_t k;
    PyObject *cells = plan_suffix(plan, t, s_t0, s_cells, "screen", &k);
    if (!cells) return -1;
    const Py_ssize_t len = PyTuple_GET_SIZE(cells);
    int r = 0;
    for (Py_ssize_t j = k; j < len && !r; j++) {
        ll c = PyLong_AsLongLong(PyTuple_GET_ITEM(cells, j));
        for (Py_ssize_t q = 0; q < ns; q++)
            if (seen[q] == c) r = 1;
    }
    if (PyErr_Occurred()) r = -1;
    Py_DECREF(cells);
    return r;
}

/* screen(robots, movers, t, seen, trusted, maps, static, n) -> (codes, moves): VAH._concerned's
   screening of each mover i, in order (its docstring): codes[k] (bytes) is 1 when the
   mover's targets changed or its plan from t passes a cell of seen; else 2 (3) when
   trusted (a list, or None) is given and trusted[i] from t passes one (Python asks
   _reference), with the route bound below not below (below) the moves left; else 4 when
   that bound is below them, 0 otherwise. moves[k]: plan.suffix(t).moves() (0 where code
   is 1). The bound: `_via_bound` (the wall-free legs from static, a dict cell -> map
   holding every target of the movers; maps: the seen cells' maps, none: no bound). */
static PyObject *screen(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *movers, *seen, *trusted, *maps, *stat;
    ll t;
    Py_ssize_t n;
    if (!PyArg_ParseTuple(args, "O!O!LOOO!O!n:screen", &PyList_Type, &robots, &PyList_Type, &movers,
                          &t, &seen, &trusted, &PyList_Type, &maps, &PyDict_Type, &stat, &n))
        return NULL;
    if (intern_names() < 0) return NULL;
    if (!s_planned_for && (!(s_planned_for = PyUnicode_InternFromString("planned_for")) ||
                           !(s_targets = PyUnicode_InternFromString("targets"))))
        return NULL;
    if (trusted == Py_None) trusted = NULL;
    if (trusted && !PyList_Check(trusted)) {
        PyErr_SetString(PyExc_TypeError, "screen: trusted must be a list or None");
        return NULL;
    }
    PyObject *sf = PySequence_Fast(seen, "screen: seen must be iterable");
    if (!sf) return NULL;
    const Py_ssize_t ns = PySequence_Fast_GET_SIZE(sf), nm = PyList_GET_SIZE(maps),
                     nmov = PyList_GET_SIZE(movers);
    ll *sv = PyMem_Malloc(sizeof(ll) * (size_t)(ns ? ns : 1));
    Py_buffer *views = PyMem_Calloc((size_t)(nm ? nm : 1), sizeof(Py_buffer));
    const int32_t **mp = PyMem_Calloc((size_t)(nm ? nm : 1), sizeof(int32_t *));
    PyObject *codes = PyBytes_FromStringAndSize(NULL, nmov), *moves = PyList_New(nmov);
    int ok = sv && views && mp && codes && moves;
    if (!sv || !views || !mp) PyErr_NoMemory();
    for (Py_ssize_t q = 0; ok && q < ns; q++) {
        sv[q] = PyLong_AsLongLong(PySequence_Fast_GET_ITEM(sf, q));
        if (sv[q] == -1 && PyErr_Occurred()) ok = 0;
    }
    Py_ssize_t got = 0;
    for (; ok && got < nm; got++)
        if (!(mp[got] = map_of(PyList_GET_ITEM(maps, got), &views[got], n))) ok = 0;
    char *cd = ok ? PyBytes_AS_STRING(codes) : NULL;
    for (Py_ssize_t k = 0; ok && k < nmov; k++) {
        PyObject *io = PyList_GET_ITEM(movers, k);
        Py_ssize_t i = PyLong_AsSsize_t(io);
        if (i < 0 || i >= PyList_GET_SIZE(robots)) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_IndexError, "screen: robot out of range");
            ok = 0;
            break;
        }
        PyObject *r = PyList_GET_ITEM(robots, i);
        PyObject *pf = PyObject_GetAttr(r, s_planned_for), *tg = pf ? PyObject_GetAttr(r, s_targets) : NULL;
        PyObject *plan = tg ? PyObject_GetAttr(r, s_plan) : NULL, *pos = plan ? PyObject_GetAttr(r, s_pos) : NULL;
        ll mv = 0;
        int code = -1;
        if (pos) {
            int ne = PyObject_RichCompareBool(pf, tg, Py_NE);
            if (ne > 0) code = 1;
            else if (ne == 0) {
                int m = meets(plan, t, sv, ns);
                if (m > 0) code = 1;
                else if (m == 0) {
                    code = 0;
                    if (trusted) {
                        if (i >= PyList_GET_SIZE(trusted)) {
                            PyErr_SetString(PyExc_IndexError, "screen: no trusted plan");
                            code = -1;
                        } else {
                            int mt = meets(PyList_GET_ITEM(trusted, i), t, sv, ns);
                            code = mt < 0 ? -1 : mt ? 2 : 0;
                        }
                    }
                }
            }
        }
        if (code == 0 || code == 2) { /* the moves left and the bound of a route via a seen cell */
            Py_ssize_t kk;
            PyObject *cells = plan_suffix(plan, t, s_t0, s_cells, "screen", &kk);
            if (cells && PyTuple_CheckExact(tg)) {
                const Py_ssize_t len = PyTuple_GET_SIZE(cells);
                ll prev = PyLong_AsLongLong(PyTuple_GET_ITEM(cells, kk));
                for (Py_ssize_t j = kk + 1; j < len; j++) {
                    ll c = PyLong_AsLongLong(PyTuple_GET_ITEM(cells, j));
                    mv += c != prev;
                    prev = c;
                }
                const Py_ssize_t L = PyTuple_GET_SIZE(tg);
                ll lg[16], st[16], total = 0, best = (ll)1 << 30;
                int fine = L < 16 && !PyErr_Occurred();
                if (fine) lg[0] = PyLong_AsLongLong(pos);
                for (Py_ssize_t q = 0; fine && q < L; q++) {
                    PyObject *b = PyTuple_GET_ITEM(tg, q);
                    lg[q + 1] = PyLong_AsLongLong(b);
                    if (lg[q + 1] == -1 && PyErr_Occurred()) {
                        fine = 0;
                        break;
                    }
                    PyObject *sm = PyDict_GetItemWithError(stat, b);
                    Py_buffer v;
                    const int32_t *d = sm ? map_of(sm, &v, n) : NULL;
                    if (!d) {
                        if (!PyErr_Occurred()) PyErr_SetString(PyExc_KeyError, "screen: a target's static map");
                        fine = 0;
                        break;
                    }
                    if (lg[q] < 0 || lg[q] >= n) {
                        PyBuffer_Release(&v);
                        PyErr_SetString(PyExc_IndexError, "screen: cell out of range");
                        fine = 0;
                        break;
                    }
                    st[q] = d[lg[q]];
                    total += st[q];
                    PyBuffer_Release(&v);
                }
                if (fine && (lg[L] < 0 || lg[L] >= n)) { /* (the others checked above) */
                    PyErr_SetString(PyExc_IndexError, "screen: cell out of range");
                    fine = 0;
                }
                for (Py_ssize_t a = 0; fine && a < nm; a++)
                    for (Py_ssize_t q = 0; q < L; q++) {
                        ll via = total - st[q] + mp[a][lg[q]] + mp[a][lg[q + 1]];
                        if (via < best) best = via;
                    }
                if (!fine || PyErr_Occurred()) {
                    if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "screen: too many targets");
                    code = -1;
                } else if (best < mv) {
                    code = code == 2 ? 3 : 4;
                }
            } else {
                if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "screen: targets must be a tuple");
                code = -1;
            }
            Py_XDECREF(cells);
        }
        Py_XDECREF(pf);
        Py_XDECREF(tg);
        Py_XDECREF(plan);
        Py_XDECREF(pos);
        if (code < 0) {
            ok = 0;
            break;
        }
        cd[k] = (char)code;
        PyObject *mo = PyLong_FromLongLong(mv);
        if (!mo) {
            ok = 0;
            break;
        }
        PyList_SET_ITEM(moves, k, mo);
    }
    for (Py_ssize_t a = 0; a < got; a++)
        if (mp[a]) PyBuffer_Release(&views[a]);
    PyMem_Free(sv);
    PyMem_Free(views);
    PyMem_Free(mp);
    Py_DECREF(sf);
    if (!ok) {
        Py_XDECREF(codes);
        Py_XDECREF(moves);
        return NULL;
    }
    PyObject *out = PyTuple_Pack(2, codes, moves);
    Py_DECREF(codes);
    Py_DECREF(moves);
    return out;
}

static PyMethodDef methods[] = {
    {"dumps", dumps, METH_O, "Compact JSON bytes of ints, lists, tuples, int-keyed dicts."},
    {"rows", rows, METH_VARARGS, "The JSON list of models from their field dicts."},
    {"by_column", by_column, METH_VARARGS, "standoffs.by_column's loop over 2-D buffers."},
    {"reuse_rows", reuse_rows, METH_VARARGS, "build_record's reuse of its robots' entries."},
    {"reuse_scans", reuse_scans, METH_VARARGS, "build_record's reuse of its scans."},
    {"sorted_json", sorted_json, METH_O, "json.dumps(obj, separators=(',', ':'), sort_keys=True)."},
    {"screen", screen, METH_VARARGS, "VAH._concerned's screening of the movers."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_dump", NULL, -1, methods};

PyMODINIT_FUNC PyInit__dump(void) { return PyModule_Create(&module); }
