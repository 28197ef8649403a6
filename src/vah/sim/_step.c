/* The engine's per-step loops over every robot (optional, compiled; vah.sim.engine).
 *
 * plan_moves(robots, t1, neighbours, sets) -> (pos, want, odd): each robot's cell
 * (``r.pos``), the cell its plan holds at t1 (``Trajectory.at``: the first cell before
 * t0, the last after the end), and, ascending, the robots whose move there is not
 * 4-connected or enters a cell of one of ``sets`` (the guard asks those in Python).
 *
 * settle(want, pos, n) -> stopped: `_guarded_moves`'s conflict loop. Until no conflict
 * is left, a robot moving onto a cell another robot also wants at t + 1, and both
 * robots of a swap, wait (want[i] = pos[i], in place); returns those robots, ascending.
 * Cells are ints in [0, n).
 *
 * columns(robots, xy): the recorder's per-robot lists of a step (see the function).
 *
 * plans(robots, ids, t, xy): the recorder's plans of a step (see the function).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../planning/_traj.h"

static PyObject *s_pos, *s_plan, *s_t0, *s_cells;

static PyObject *plan_moves(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *nbr, *sets;
    long long t1;
    if (!PyArg_ParseTuple(args, "O!LO!O!", &PyList_Type, &robots, &t1, &PyTuple_Type, &nbr,
                          &PyTuple_Type, &sets))
        return NULL;
    Py_ssize_t m = PyList_GET_SIZE(robots), ns = PyTuple_GET_SIZE(sets);
    for (Py_ssize_t k = 0; k < ns; k++)
        if (!PyAnySet_Check(PyTuple_GET_ITEM(sets, k))) {
            PyErr_SetString(PyExc_TypeError, "plan_moves: sets must hold sets");
            return NULL;
        }
    PyObject *pos = PyList_New(m), *want = PyList_New(m), *odd = PyList_New(0);
    if (!pos || !want || !odd) goto fail;
    for (Py_ssize_t i = 0; i < m; i++) {
        PyObject *r = PyList_GET_ITEM(robots, i);
        PyObject *p = PyObject_GetAttr(r, s_pos);
        if (!p) goto fail;
        PyList_SET_ITEM(pos, i, p);
        PyObject *plan = PyObject_GetAttr(r, s_plan);
        if (!plan) goto fail;
        Py_ssize_t k;
        PyObject *cells = plan_suffix(plan, t1, s_t0, s_cells, "plan_moves", &k);
        Py_DECREF(plan);
        if (!cells) goto fail;
        PyObject *nx = PyTuple_GET_ITEM(cells, k); /* plan.at(t1) */
        Py_INCREF(nx);
        Py_DECREF(cells);
        PyList_SET_ITEM(want, i, nx);
        long c = PyLong_AsLong(p), x = PyLong_AsLong(nx);
        if ((c == -1 || x == -1) && PyErr_Occurred()) goto fail;
        if (x == c) continue;
        int flag = 1; /* not a 4-connected move unless x is among c's neighbours */
        if (c >= 0 && c < PyTuple_GET_SIZE(nbr)) {
            PyObject *row = PyTuple_GET_ITEM(nbr, c);
            if (!PyTuple_Check(row)) {
                PyErr_SetString(PyExc_TypeError, "plan_moves: neighbours[c] must be a tuple");
                goto fail;
            }
            for (Py_ssize_t e = 0; e < PyTuple_GET_SIZE(row) && flag; e++) {
                long y = PyLong_AsLong(PyTuple_GET_ITEM(row, e));
                if (y == -1 && PyErr_Occurred()) goto fail;
                if (y == x) flag = 0;
            }
        }
        for (Py_ssize_t s = 0; s < ns && !flag; s++) {
            int in = PySet_Contains(PyTuple_GET_ITEM(sets, s), nx);
            if (in < 0) goto fail;
            flag = in;
        }
        if (flag) {
            PyObject *io = PyLong_FromSsize_t(i);
            if (!io || PyList_Append(odd, io) < 0) {
                Py_XDECREF(io);
                goto fail;
            }
            Py_DECREF(io);
        }
    }
    return Py_BuildValue("(NNN)", pos, want, odd);
fail:
    Py_XDECREF(pos), Py_XDECREF(want), Py_XDECREF(odd);
    return NULL;
}

/* cell -> robot scratch arrays of the grid's size, -1 between calls */
static int32_t *g_at = NULL, *g_hold = NULL;
static long long g_n = 0;

static int scratch(long long n) {
    if (n <= g_n) return 0;
    int32_t *a = malloc(sizeof(int32_t) * (size_t)n), *h = malloc(sizeof(int32_t) * (size_t)n);
    if (!a || !h) {
        free(a), free(h);
        PyErr_NoMemory();
        return -1;
    }
    memset(a, 0xff, sizeof(int32_t) * (size_t)n);
    memset(h, 0xff, sizeof(int32_t) * (size_t)n);
    free(g_at), free(g_hold);
    g_at = a, g_hold = h, g_n = n;
    return 0;
}

static PyObject *settle(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *want, *pos;
    long long n;
    if (!PyArg_ParseTuple(args, "O!O!L", &PyList_Type, &want, &PyList_Type, &pos, &n)) return NULL;
    Py_ssize_t m = PyList_GET_SIZE(want);
    if (PyList_GET_SIZE(pos) != m) {
        PyErr_SetString(PyExc_ValueError, "settle: want and pos differ in length");
        return NULL;
    }
    if (n < 0 || scratch(n) < 0) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "settle: n < 0");
        return NULL;
    }
    long *P = malloc(sizeof(long) * (size_t)(m ? m : 1));
    long *W = malloc(sizeof(long) * (size_t)(m ? m : 1));
    char *bad = calloc((size_t)(m ? m : 1), 1), *stop = calloc((size_t)(m ? m : 1), 1);
    PyObject *out = NULL;
    Py_ssize_t i = 0;
    if (!P || !W || !bad || !stop) {
        PyErr_NoMemory();
        goto done;
    }
    for (i = 0; i < m; i++) {
        P[i] = PyLong_AsLong(PyList_GET_ITEM(pos, i));
        W[i] = PyLong_AsLong(PyList_GET_ITEM(want, i));
        if (PyErr_Occurred()) goto done;
        if (P[i] < 0 || P[i] >= n || W[i] < 0 || W[i] >= n) {
            PyErr_SetString(PyExc_ValueError, "settle: a cell out of range");
            goto done;
        }
    }
    for (i = 0; i < m; i++) g_at[P[i]] = (int32_t)i; /* the last robot on a cell, as a dict */
    for (;;) {
        int any = 0;
        for (i = 0; i < m; i++) { /* two robots on one cell at t + 1: whoever moves there waits */
            int32_t j = g_hold[W[i]];
            if (j < 0) {
                g_hold[W[i]] = (int32_t)i;
                continue;
            }
            if (W[i] != P[i]) bad[i] = 1, any = 1;
            if (W[j] != P[j]) bad[j] = 1, any = 1;
        }
        for (i = 0; i < m; i++) g_hold[W[i]] = -1;
        for (i = 0; i < m; i++) { /* a swap */
            if (W[i] == P[i]) continue;
            int32_t j = g_at[W[i]];
            if (j >= 0 && j != i && W[j] == P[i]) bad[i] = bad[j] = 1, any = 1;
        }
        if (!any) break;
        for (i = 0; i < m; i++) {
            if (!bad[i]) continue;
            bad[i] = 0;
            if (W[i] != P[i]) W[i] = P[i], stop[i] = 1;
        }
    }
    for (i = 0; i < m; i++) g_at[P[i]] = -1;
    out = PyList_New(0);
    for (i = 0; out && i < m; i++) {
        if (!stop[i]) continue;
        PyObject *c = PyList_GET_ITEM(pos, i);
        Py_INCREF(c);
        PyList_SetItem(want, i, c); /* steals c, releases the old item */
        PyObject *io = PyLong_FromSsize_t(i);
        if (!io || PyList_Append(out, io) < 0) Py_CLEAR(out);
        Py_XDECREF(io);
    }
done: /* (the scratch arrays are all -1 again on every path) */
    free(P), free(W), free(bad), free(stop);
    return out;
}


/* columns(robots, xy) -> (positions, carrying, delivered, roles, standoffs): the
   recorder's per-robot lists (`Recorder.record`): xy[r.pos], r.carrying, r.delivered,
   r.role, and xy[r.standoff] (None where None); roles and standoffs are None when every
   entry is None. */
static PyObject *s_carrying, *s_delivered, *s_role, *s_standoff;

/* xy[c] for the cell c that v holds (a new reference), or NULL with the error set;
   releases v */
static PyObject *xy_of(PyObject *xy, PyObject *v, const char *what) {
    Py_ssize_t c = PyLong_AsSsize_t(v);
    Py_DECREF(v);
    if (c == -1 && PyErr_Occurred()) return NULL;
    if (c < 0 || c >= PyList_GET_SIZE(xy)) {
        PyErr_Format(PyExc_IndexError, "columns: a %s out of range", what);
        return NULL;
    }
    return Py_NewRef(PyList_GET_ITEM(xy, c));
}

static PyObject *columns(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *xy;
    if (!PyArg_ParseTuple(args, "O!O!", &PyList_Type, &robots, &PyList_Type, &xy)) return NULL;
    Py_ssize_t m = PyList_GET_SIZE(robots);
    PyObject *cols[5] = {NULL, NULL, NULL, NULL, NULL};
    PyObject *names[4] = {s_pos, s_carrying, s_delivered, s_role};
    int any_role = 0, any_so = 0;
    for (int k = 0; k < 5; k++)
        if (!(cols[k] = PyList_New(m))) goto fail;
    for (Py_ssize_t i = 0; i < m; i++) {
        PyObject *r = PyList_GET_ITEM(robots, i);
        for (int k = 0; k < 4; k++) {
            PyObject *v = PyObject_GetAttr(r, names[k]);
            if (!v) goto fail;
            if (k == 0 && !(v = xy_of(xy, v, "position"))) goto fail; /* xy[pos] */
            if (k == 3 && v != Py_None) any_role = 1;
            PyList_SET_ITEM(cols[k], i, v);
        }
        PyObject *so = PyObject_GetAttr(r, s_standoff);
        if (!so) goto fail;
        if (so != Py_None) {
            if (!(so = xy_of(xy, so, "stand-off"))) goto fail;
            any_so = 1;
        }
        PyList_SET_ITEM(cols[4], i, so);
    }
    if (!any_role) Py_SETREF(cols[3], Py_NewRef(Py_None));
    if (!any_so) Py_SETREF(cols[4], Py_NewRef(Py_None));
    return Py_BuildValue("(NNNNN)", cols[0], cols[1], cols[2], cols[3], cols[4]);
fail:
    for (int k = 0; k < 5; k++) Py_XDECREF(cols[k]);
    return NULL;
}

/* plans(robots, ids, t, xy) -> dict: {str(i): [xy[c] for c in robots[i].plan.suffix(t).cells]}
   for i in ids, in that order (the recorder's plans of a step): the suffix holds the
   whole plan before its t0 and its last cell after its end (`Trajectory.suffix`). */
static PyObject *plans(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *robots, *ids, *xy;
    long long t;
    if (!PyArg_ParseTuple(args, "O!O!LO!", &PyList_Type, &robots, &PyList_Type, &ids, &t,
                          &PyList_Type, &xy))
        return NULL;
    PyObject *out = PyDict_New();
    if (!out) return NULL;
    const Py_ssize_t nxy = PyList_GET_SIZE(xy);
    for (Py_ssize_t q = 0; q < PyList_GET_SIZE(ids); q++) {
        Py_ssize_t i = PyLong_AsSsize_t(PyList_GET_ITEM(ids, q));
        if (i < 0 || i >= PyList_GET_SIZE(robots)) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_IndexError, "plans: robot out of range");
            goto fail;
        }
        PyObject *plan = PyObject_GetAttr(PyList_GET_ITEM(robots, i), s_plan);
        Py_ssize_t k;
        PyObject *cells = plan ? plan_suffix(plan, t, s_t0, s_cells, "plans", &k) : NULL;
        Py_XDECREF(plan);
        if (!cells) goto fail;
        const Py_ssize_t len = PyTuple_GET_SIZE(cells);
        PyObject *row = PyList_New(len - k);
        for (Py_ssize_t j = k; row && j < len; j++) {
            Py_ssize_t c = PyLong_AsSsize_t(PyTuple_GET_ITEM(cells, j));
            if (c < 0 || c >= nxy) {
                if (!PyErr_Occurred()) PyErr_SetString(PyExc_IndexError, "plans: a cell out of range");
                Py_CLEAR(row);
                break;
            }
            PyList_SET_ITEM(row, j - k, Py_NewRef(PyList_GET_ITEM(xy, c)));
        }
        Py_DECREF(cells);
        PyObject *key = row ? PyUnicode_FromFormat("%zd", i) : NULL;
        int bad = !key || PyDict_SetItem(out, key, row) < 0;
        Py_XDECREF(key);
        Py_XDECREF(row);
        if (bad) goto fail;
    }
    return out;
fail:
    Py_DECREF(out);
    return NULL;
}

static PyMethodDef methods[] = {
    {"plan_moves", plan_moves, METH_VARARGS, "Each robot's cell, its plan's next cell, the odd moves."},
    {"settle", settle, METH_VARARGS, "The guard's conflict loop (waits in place)."},
    {"columns", columns, METH_VARARGS, "The recorder's per-robot lists."},
    {"plans", plans, METH_VARARGS, "The recorder's plans of a step, as (x, y) lists."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_step", NULL, -1, methods};

PyMODINIT_FUNC PyInit__step(void) {
    s_pos = PyUnicode_InternFromString("pos");
    s_plan = PyUnicode_InternFromString("plan");
    s_t0 = PyUnicode_InternFromString("t0");
    s_cells = PyUnicode_InternFromString("cells");
    s_carrying = PyUnicode_InternFromString("carrying");
    s_delivered = PyUnicode_InternFromString("delivered");
    s_role = PyUnicode_InternFromString("role");
    s_standoff = PyUnicode_InternFromString("standoff");
    if (!s_pos || !s_plan || !s_t0 || !s_cells || !s_carrying || !s_delivered || !s_role ||
        !s_standoff)
        return NULL;
    return PyModule_Create(&module);
}
