/* The grid's 4-neighbour lists as a CSR, and a walls bitmap, kept across calls.
 * Included by the compiled modules (each keeps its own copy). prepare_grid rebuilds
 * them when the neighbours tuple changes (a new Grid), prepare_walls when the walls
 * object does (a frozenset is kept alive by the reference held, so its identity
 * stands for its content). */
#ifndef VAH_CSR_H
#define VAH_CSR_H
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

typedef long long ll;

/* An int object's value. On CPython 3.11 an int below 2^30 in magnitude is one 30-bit
   digit (the distances, times and cells read in the hot loops): read it in place, not
   through a call; everything else, and later Pythons (another layout), take the call. */
static inline ll int_of(PyObject *v) {
#if PY_VERSION_HEX >= 0x030B0000 && PY_VERSION_HEX < 0x030C0000 && PYLONG_BITS_IN_DIGIT == 30
    if (PyLong_CheckExact(v)) {
        Py_ssize_t size = Py_SIZE(v);
        const digit *dg = ((PyLongObject *)v)->ob_digit;
        if (size == 0) return 0;
        if (size == 1) return (ll)dg[0];
        if (size == -1) return -(ll)dg[0];
        if (size == 2) return (ll)dg[0] | ((ll)dg[1] << PyLong_SHIFT);
    }
#endif
    return PyLong_AsLongLong(v);
}

static PyObject *g_nbr = NULL; /* the neighbours tuple the CSR below was built from */
static ll g_n = 0;
static uint64_t g_grid_gen = 0; /* counts the CSR's rebuilds (what is derived from it checks) */
static int32_t *g_off = NULL, *g_adj = NULL;
static PyObject *g_walls = NULL; /* the walls g_wall was built from */
static uint8_t *g_wall = NULL;

static int prepare_grid(PyObject *nbr, ll n) {
    if (nbr == g_nbr && n == g_n) return 0;
    if (!PyTuple_Check(nbr) || PyTuple_GET_SIZE(nbr) != n) {
        PyErr_SetString(PyExc_TypeError, "neighbours must be a tuple of n tuples");
        return -1;
    }
    ll total = 0;
    for (ll c = 0; c < n; c++) {
        PyObject *row = PyTuple_GET_ITEM(nbr, c);
        if (!PyTuple_Check(row)) {
            PyErr_SetString(PyExc_TypeError, "neighbours[c] must be a tuple");
            return -1;
        }
        total += PyTuple_GET_SIZE(row);
    }
    int32_t *off = malloc(sizeof(int32_t) * (n + 1));
    int32_t *adj = malloc(sizeof(int32_t) * (total > 0 ? total : 1));
    uint8_t *wl = calloc(n > 0 ? n : 1, 1);
    if (!off || !adj || !wl) {
        free(off), free(adj), free(wl);
        PyErr_NoMemory();
        return -1;
    }
    ll k = 0;
    for (ll c = 0; c < n; c++) {
        PyObject *row = PyTuple_GET_ITEM(nbr, c);
        off[c] = (int32_t)k;
        for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(row); i++)
            adj[k++] = (int32_t)PyLong_AsLongLong(PyTuple_GET_ITEM(row, i));
    }
    off[n] = (int32_t)k;
    if (PyErr_Occurred()) {
        free(off), free(adj), free(wl);
        return -1;
    }
    free(g_off), free(g_adj), free(g_wall);
    g_off = off, g_adj = adj, g_wall = wl;
    Py_XDECREF(g_walls);
    g_walls = NULL;
    Py_INCREF(nbr);
    Py_XDECREF(g_nbr);
    g_nbr = nbr;
    g_n = n;
    g_grid_gen++;
    return 0;
}

static int prepare_walls(PyObject *walls) {
    if (walls == g_walls) return 0; /* a frozenset, kept alive by the reference below */
    memset(g_wall, 0, (size_t)g_n);
    PyObject *it = PyObject_GetIter(walls);
    if (!it) return -1;
    PyObject *x;
    while ((x = PyIter_Next(it)) != NULL) {
        ll v = PyLong_AsLongLong(x);
        Py_DECREF(x);
        if (v >= 0 && v < g_n) g_wall[v] = 1;
    }
    Py_DECREF(it);
    if (PyErr_Occurred()) {
        Py_XDECREF(g_walls);
        g_walls = NULL;
        return -1;
    }
    Py_XDECREF(g_walls);
    g_walls = NULL;
    if (PyFrozenSet_CheckExact(walls)) { /* immutable: the map stays right while it lives */
        Py_INCREF(walls);
        g_walls = walls;
    }
    return 0;
}

/* A distance map of n cells (Grid.distances: an int32 array('i')) as a buffer view:
   0 with *view held (the caller releases it), or -1 with a TypeError naming what. */
static int map_view(PyObject *obj, Py_buffer *view, ll n, int writable, const char *what) {
    int flags = PyBUF_FORMAT | PyBUF_C_CONTIGUOUS | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->itemsize != 4 || view->len != 4 * n || !view->format || !strchr(view->format, 'i')) {
        PyBuffer_Release(view);
        PyErr_Format(PyExc_TypeError, "%s must be an int32 map of n cells", what);
        return -1;
    }
    return 0;
}

/* A binary min-heap of uint64 keys, kept across calls (each module its own): the
   compiled searches pack their order into one key (distance, tie-breaks, cell).
   g_hlen = 0 empties it. heap_push: 0, or -1 when out of memory. */
static uint64_t *g_heap = NULL;
static Py_ssize_t g_hlen = 0, g_hcap = 0;

static int heap_push(uint64_t x) {
    if (g_hlen == g_hcap) {
        Py_ssize_t nc = g_hcap ? g_hcap * 2 : 4096;
        uint64_t *a = realloc(g_heap, sizeof(uint64_t) * (size_t)nc);
        if (!a) return -1;
        g_heap = a, g_hcap = nc;
    }
    Py_ssize_t i = g_hlen++;
    while (i > 0) {
        Py_ssize_t p = (i - 1) >> 1;
        if (g_heap[p] <= x) break;
        g_heap[i] = g_heap[p];
        i = p;
    }
    g_heap[i] = x;
    return 0;
}

/* the least key, removed (the heap is not empty) */
static uint64_t heap_pop(void) {
    uint64_t top = g_heap[0], last = g_heap[--g_hlen];
    Py_ssize_t i = 0, n = g_hlen;
    for (;;) {
        Py_ssize_t l = 2 * i + 1;
        if (l >= n) break;
        Py_ssize_t r = l + 1, s = (r < n && g_heap[r] < g_heap[l]) ? r : l;
        if (g_heap[s] >= last) break;
        g_heap[i] = g_heap[s];
        i = s;
    }
    if (n > 0) g_heap[i] = last;
    return top;
}

#endif
