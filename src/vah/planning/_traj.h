/* A Trajectory's suffix, read from C (vah.planning.trajectory.Trajectory.suffix): the
 * compiled loops over the robots' plans (vah.sim._step, vah.verification._dump) find
 * where plan.suffix(t) starts the same way. */
#ifndef VAH_TRAJ_H
#define VAH_TRAJ_H

#include <Python.h>

/* plan.cells, a new reference to a non-empty tuple, and in *k the index plan.suffix(t)
   starts at: t - t0 clamped to the cells (the whole plan before t0, its last cell after
   its end). NULL with the error set; ``who`` names the caller in the TypeError.
   s_t0 and s_cells: the interned attribute names. */
static PyObject *plan_suffix(PyObject *plan, long long t, PyObject *s_t0, PyObject *s_cells,
                             const char *who, Py_ssize_t *k) {
    PyObject *t0o = PyObject_GetAttr(plan, s_t0);
    if (!t0o) return NULL;
    long long t0 = PyLong_AsLongLong(t0o);
    Py_DECREF(t0o);
    if (t0 == -1 && PyErr_Occurred()) return NULL;
    PyObject *cells = PyObject_GetAttr(plan, s_cells);
    if (!cells) return NULL;
    if (!PyTuple_CheckExact(cells) || PyTuple_GET_SIZE(cells) == 0) {
        Py_DECREF(cells);
        PyErr_Format(PyExc_TypeError, "%s: a plan's cells must be a non-empty tuple", who);
        return NULL;
    }
    const Py_ssize_t n = PyTuple_GET_SIZE(cells);
    const long long d = t - t0;
    *k = d <= 0 ? 0 : d >= n ? n - 1 : (Py_ssize_t)d;
    return cells;
}

#endif
