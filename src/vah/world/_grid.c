/* Breadth-first distance maps of vah.world.grid.Grid, compiled (optional).
 *
 * bfs(neighbours, n, goal, walls) -> (list, bytes): the exact BFS distance from every
 * cell to goal in F minus walls (INF where unreached), as the list the planner
 * indexes and as int32 bytes (the compact cache tier's copy). A BFS distance is
 * unique, so this is the map Grid._bfs_python and the scipy BFS give (tested). The
 * list holds shared int objects (one per distance, made once), so building it costs
 * no allocation per cell, unlike ndarray.tolist. goal must be free and not a wall.
 */
#include "_csr.h"

#define INF_ ((ll)1 << 30)

static int32_t *g_dist = NULL, *g_queue = NULL;
static ll g_bufn = 0;
static PyObject **g_ints = NULL; /* g_ints[d]: the int d, for d < g_nints; and INF */
static ll g_nints = 0;
static PyObject *g_inf = NULL;

static int ensure_ints(ll upto) {
    if (upto < g_nints) return 0;
    ll nn = g_nints ? g_nints : 1024;
    while (nn <= upto) nn *= 2;
    PyObject **a = realloc(g_ints, sizeof(PyObject *) * nn);
    if (!a) {
        PyErr_NoMemory();
        return -1;
    }
    g_ints = a;
    for (ll d = g_nints; d < nn; d++) {
        a[d] = PyLong_FromLongLong(d);
        if (!a[d]) {
            g_nints = d;
            return -1;
        }
    }
    g_nints = nn;
    return 0;
}

static PyObject *bfs(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *walls;
    ll n, goal;
    if (!PyArg_ParseTuple(args, "OLLO", &nbr, &n, &goal, &walls)) return NULL;
    if (goal < 0 || goal >= n) {
        PyErr_SetString(PyExc_ValueError, "bfs: goal out of range");
        return NULL;
    }
    if (prepare_grid(nbr, n) < 0 || prepare_walls(walls) < 0) return NULL;
    if (g_bufn != n) {
        int32_t *d = realloc(g_dist, sizeof(int32_t) * (n > 0 ? n : 1));
        if (d) g_dist = d;
        int32_t *q = realloc(g_queue, sizeof(int32_t) * (n > 0 ? n : 1));
        if (q) g_queue = q;
        if (!d || !q) {
            g_bufn = 0;
            PyErr_NoMemory();
            return NULL;
        }
        g_bufn = n;
    }
    if (!g_inf && !(g_inf = PyLong_FromLongLong(INF_))) return NULL;
    int32_t *dist = g_dist, *q = g_queue;
    for (ll c = 0; c < n; c++) dist[c] = (int32_t)INF_;
    ll head = 0, tail = 0;
    dist[goal] = 0;
    q[tail++] = (int32_t)goal;
    int32_t dmax = 0;
    while (head < tail) {
        int32_t c = q[head++], dn = dist[c] + 1;
        for (int32_t k = g_off[c]; k < g_off[c + 1]; k++) {
            int32_t x = g_adj[k];
            if (dist[x] == (int32_t)INF_ && !g_wall[x]) {
                dist[x] = dn;
                q[tail++] = x;
                dmax = dn;
            }
        }
    }
    if (ensure_ints(dmax) < 0) return NULL;
    PyObject *lst = PyList_New(n);
    if (!lst) return NULL;
    for (ll c = 0; c < n; c++) {
        PyObject *v = dist[c] == (int32_t)INF_ ? g_inf : g_ints[dist[c]];
        Py_INCREF(v);
        PyList_SET_ITEM(lst, c, v);
    }
    PyObject *raw = PyBytes_FromStringAndSize((const char *)dist, sizeof(int32_t) * n);
    if (!raw) {
        Py_DECREF(lst);
        return NULL;
    }
    return Py_BuildValue("(NN)", lst, raw);
}

/* as_list(buf): an int32 buffer (array('i'), an int32 ndarray) as a list of the same
   ints, sharing one object per distance as bfs does (ndarray.tolist / array.tolist
   make one per cell) */
static PyObject *as_list(PyObject *self, PyObject *arg) {
    (void)self;
    Py_buffer view;
    if (PyObject_GetBuffer(arg, &view, PyBUF_FORMAT | PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (view.itemsize != 4 || !view.format || (strcmp(view.format, "i") && strcmp(view.format, "<i") &&
                                               strcmp(view.format, "=i"))) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_TypeError, "as_list: an int32 buffer is needed");
        return NULL;
    }
    Py_ssize_t n = view.len / 4;
    const int32_t *v = (const int32_t *)view.buf;
    int32_t vmax = 0;
    for (Py_ssize_t c = 0; c < n; c++)
        if (v[c] != (int32_t)INF_ && v[c] > vmax) vmax = v[c];
    if ((!g_inf && !(g_inf = PyLong_FromLongLong(INF_))) || ensure_ints(vmax) < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    PyObject *lst = PyList_New(n);
    if (!lst) {
        PyBuffer_Release(&view);
        return NULL;
    }
    for (Py_ssize_t c = 0; c < n; c++) {
        PyObject *x;
        if (v[c] == (int32_t)INF_) x = g_inf;
        else if (v[c] >= 0) x = g_ints[v[c]];
        else x = NULL;
        if (x) {
            Py_INCREF(x);
        } else if (!(x = PyLong_FromLong(v[c]))) {
            Py_DECREF(lst);
            PyBuffer_Release(&view);
            return NULL;
        }
        PyList_SET_ITEM(lst, c, x);
    }
    PyBuffer_Release(&view);
    return lst;
}

static PyMethodDef methods[] = {
    {"bfs", bfs, METH_VARARGS, "Exact BFS distances to goal in F minus walls."},
    {"as_list", as_list, METH_O, "An int32 buffer as a list of shared ints."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_grid", "Compiled BFS maps of vah.world.grid.", -1, methods,
    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__grid(void) { return PyModule_Create(&module); }
