/* The main loop of vah.planning.astar.plan_path, compiled (optional).
 *
 * A line-for-line translation of the Python loop in astar.py: the same labels, the
 * same keys (computed exactly, in 128-bit integers), the same heap order (key, then
 * label id: a total order, so any binary heap pops the same sequence as heapq) and
 * the same Pareto pruning. It reads the reservation table in place (no copy per
 * call): its compiled maps (Counts, Times below) or the Python loops' dicts and lists,
 * and returns the same trajectory; tests compare the two searches
 * on random instances and on whole runs. The Python search stays the reference and
 * the fallback (VAH_NATIVE=0, or no C compiler at install time).
 *
 * search(nbr, n, walls, times, ff, lastv, eres, dh, tail_h, wp, E, legd, gb, span,
 *        t0, t_last, horizon, wd, wn, start, leg0, ht0, h0, sid0, goal,
 *        sealed, holds, static_rest, seal_after, relax_after)
 *   -> (kind, cells, expanded, cell, leg)
 * kind 0: no trajectory; 1: a goal label; 2: a label completed by the static rest
 * (the caller appends static_rest(cell, leg)). cells: start .. the label's cell, waits
 * included (None when kind is 0). dh: the waypoints' distance maps, int32 arrays of n
 * cells (Grid.distances), read in place.
 *
 * descend(nbr, n, c, goal, d, walls): astar._static_path's walk down a map, compiled;
 * seg_search(...): astar._seg_search, the A* when that walk is walled in.
 * prefix(...): keep_prefix's walk along its reference; free_along(...):
 * ReservationTable.free_along (both below, tested against the Python loops).
 * Counts and Times: the table's count maps and reserved times as C data (below);
 * reserve_cells / release_cells: reserve's and release's per-cell loops on them.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../world/_csr.h"

typedef __int128 i128;

#define INF_ ((ll)1 << 30)
#define M_ ((ll)1 << 21)


#define LI(list, i) int_of(PyList_GET_ITEM((list), (i)))

/* One shared int object per value in [0, INTERN_MAX): the cells of returned
   trajectories and the times the table reserves (each would otherwise be an object
   of its own, made and freed per cell; shared, they also stay in cache). */
#define INTERN_MAX ((ll)1 << 21)
static PyObject **g_int = NULL;
static ll g_int_n = 0;

static PyObject *new_int(ll v) {
    if (v >= 0 && v < g_int_n) {
        Py_INCREF(g_int[v]);
        return g_int[v];
    }
    if (v < 0 || v >= INTERN_MAX) return PyLong_FromLongLong(v);
    ll m = g_int_n ? g_int_n : 1024;
    while (m <= v) m *= 2;
    if (m > INTERN_MAX) m = INTERN_MAX;
    PyObject **a = PyMem_Realloc(g_int, sizeof(PyObject *) * (size_t)m);
    if (!a) return PyErr_NoMemory();
    for (ll k = g_int_n; k < m; k++) {
        a[k] = PyLong_FromLongLong(k);
        if (!a[k]) {
            g_int = a, g_int_n = k;
            return NULL;
        }
    }
    g_int = a, g_int_n = m;
    Py_INCREF(g_int[v]);
    return g_int[v];
}

/* list.append(v) of the shared int of v: 0, or -1 with the error set */
static int append_int(PyObject *list, ll v) {
    PyObject *x = new_int(v);
    if (!x) return -1;
    int r = PyList_Append(list, x);
    Py_DECREF(x);
    return r;
}

/* bisect_right / bisect_left over a sorted Python list of ints */
static inline Py_ssize_t bis_right(PyObject *ts, ll x) {
    Py_ssize_t lo = 0, hi = PyList_GET_SIZE(ts);
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) >> 1;
        if (x < LI(ts, mid)) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}
static inline Py_ssize_t bis_left(PyObject *ts, ll x) {
    Py_ssize_t lo = 0, hi = PyList_GET_SIZE(ts);
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) >> 1;
        if (LI(ts, mid) < x) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* ---- the heap: (key, lid), a total order ---- */
typedef struct {
    i128 key;
    ll lid;
} HItem;

typedef struct {
    HItem *a;
    Py_ssize_t len, cap;
} Heap;

static inline int hless(const HItem *x, const HItem *y) {
    return x->key < y->key || (x->key == y->key && x->lid < y->lid);
}

static int hpush(Heap *h, i128 key, ll lid) {
    if (h->len == h->cap) {
        Py_ssize_t nc = h->cap ? h->cap * 2 : 256;
        HItem *na = realloc(h->a, sizeof(HItem) * nc);
        if (!na) return -1;
        h->a = na, h->cap = nc;
    }
    Py_ssize_t i = h->len++;
    HItem it = {key, lid};
    while (i > 0) {
        Py_ssize_t p = (i - 1) >> 1;
        if (!hless(&it, &h->a[p])) break;
        h->a[i] = h->a[p];
        i = p;
    }
    h->a[i] = it;
    return 0;
}

static HItem hpop(Heap *h) {
    HItem top = h->a[0];
    HItem last = h->a[--h->len];
    Py_ssize_t i = 0, n = h->len;
    for (;;) {
        Py_ssize_t l = 2 * i + 1;
        if (l >= n) break;
        Py_ssize_t r = l + 1, s = (r < n && hless(&h->a[r], &h->a[l])) ? r : l;
        if (!hless(&h->a[s], &last)) break;
        h->a[i] = h->a[s];
        i = s;
    }
    if (n > 0) h->a[i] = last;
    return top;
}

/* ---- labels: struct arrays; states: open addressing sid -> head of a list ---- */
typedef struct {
    ll t, m;
    int32_t cell, leg, parent, next; /* next: the state's previous label (its Pareto set) */
    uint8_t alive;
} Label;

typedef struct {
    Label *a;
    Py_ssize_t len, cap;
} Labels;

static int lpush(Labels *L, int32_t cell, ll t, ll m, int32_t leg, int32_t parent) {
    if (L->len == L->cap) {
        Py_ssize_t nc = L->cap ? L->cap * 2 : 256;
        Label *na = realloc(L->a, sizeof(Label) * nc);
        if (!na) return -1;
        L->a = na, L->cap = nc;
    }
    Label *x = &L->a[L->len++];
    x->cell = cell, x->t = t, x->m = m, x->leg = leg, x->parent = parent, x->next = -1;
    x->alive = 1;
    return 0;
}

typedef struct {
    ll *keys;
    int32_t *vals;
    Py_ssize_t cap, used; /* cap: a power of two; key -1 marks an empty slot */
} Map;

static inline size_t mhash(ll k) {
    uint64_t x = (uint64_t)k * 0x9E3779B97F4A7C15ULL;
    return (size_t)(x ^ (x >> 29));
}

static int minit(Map *m, Py_ssize_t cap) {
    m->cap = cap, m->used = 0;
    m->keys = malloc(sizeof(ll) * cap);
    m->vals = malloc(sizeof(int32_t) * cap);
    if (!m->keys || !m->vals) return -1;
    memset(m->keys, 0xff, sizeof(ll) * cap);
    return 0;
}

/* the slot of k (found, or the empty slot where it belongs) */
static inline Py_ssize_t mslot(const Map *m, ll k) {
    size_t mask = (size_t)m->cap - 1, i = mhash(k) & mask;
    while (m->keys[i] != -1 && m->keys[i] != k) i = (i + 1) & mask;
    return (Py_ssize_t)i;
}

static int mgrow(Map *m) {
    Map b;
    if (minit(&b, m->cap * 2) < 0) {
        free(b.keys), free(b.vals);
        return -1;
    }
    for (Py_ssize_t i = 0; i < m->cap; i++)
        if (m->keys[i] != -1) {
            Py_ssize_t s = mslot(&b, m->keys[i]);
            b.keys[s] = m->keys[i];
            b.vals[s] = m->vals[i];
        }
    b.used = m->used;
    free(m->keys), free(m->vals);
    *m = b;
    return 0;
}

/* ---- the search ---- */
typedef struct {
    const int32_t *const *dh;
    PyObject *E, *legd;
    ll t0, span, gb, L;
} HT;

/* htime of astar.py: the arrival bound through the remaining legs' free times */
static inline ll htime(const HT *h, ll c, ll t, ll leg) {
    ll tau = t + h->dh[leg][c];
    for (ll k = leg; k < h->L - 1; k++) {
        ll i = tau - h->t0;
        if (i < h->span) tau = LI(PyList_GET_ITEM(h->E, k), i);
        if (tau >= INF_) return INF_;
        tau += LI(h->legd, k);
    }
    return (tau > h->gb ? tau : h->gb) - t;
}

static int call_bool(PyObject *f, int *out) {
    PyObject *r = PyObject_CallNoArgs(f);
    if (!r) return -1;
    int b = PyObject_IsTrue(r);
    Py_DECREF(r);
    if (b < 0) return -1;
    *out = b;
    return 0;
}

/* ---- Counts: the reservation table's count dicts (``edge``, ``shared``) in C ----

   A hash map int64 key >= 0 -> int64 count, open addressing with linear probing and
   backward-shift deletion (no tombstones), Fibonacci hashing, at most half full. The
   table's hot loops (reserve, release, the search's swap test) then make no int object
   per key and follow no pointer per probe. From Python it is a dict of ints as far as
   the table and its tests use one: len, in, [], get, del, items / keys / values, copy,
   iteration over the keys and == with a dict or another Counts. Its key order is the
   slot order, which nothing but a scan of the whole table sees (tests compare contents). */
typedef struct {
    int64_t k, v;
} CSlot;

typedef struct {
    PyObject_HEAD
    CSlot *s;
    Py_ssize_t cap, len; /* cap: a power of two, or 0 before the first insertion */
    int shift;           /* 64 - log2(cap) */
} Counts;

static PyTypeObject CountsType;
#define IS_COUNTS(o) (Py_TYPE(o) == &CountsType)
#define C_EMPTY ((int64_t)-1)

static inline size_t c_home(const Counts *c, int64_t key) {
    return (size_t)(((uint64_t)key * UINT64_C(0x9E3779B97F4A7C15)) >> c->shift);
}

/* the slot of key, or -1 */
static inline Py_ssize_t c_find(const Counts *c, int64_t key) {
    if (!c->cap) return -1;
    size_t mask = (size_t)c->cap - 1, i = c_home(c, key);
    for (;;) {
        int64_t k = c->s[i].k;
        if (k == key) return (Py_ssize_t)i;
        if (k == C_EMPTY) return -1;
        i = (i + 1) & mask;
    }
}

static int c_resize(Counts *c, Py_ssize_t cap) {
    CSlot *ns = malloc(sizeof(CSlot) * (size_t)cap);
    if (!ns) {
        PyErr_NoMemory();
        return -1;
    }
    for (Py_ssize_t i = 0; i < cap; i++) ns[i].k = C_EMPTY;
    int shift = 64;
    for (Py_ssize_t x = cap; x > 1; x >>= 1) shift--;
    CSlot *old = c->s;
    Py_ssize_t oc = c->cap;
    c->s = ns, c->cap = cap, c->shift = shift;
    size_t mask = (size_t)cap - 1;
    for (Py_ssize_t j = 0; j < oc; j++) {
        if (old[j].k == C_EMPTY) continue;
        size_t i = c_home(c, old[j].k);
        while (ns[i].k != C_EMPTY) i = (i + 1) & mask;
        ns[i] = old[j];
    }
    free(old);
    return 0;
}

/* c[key] = v: 0, or -1 with the error set */
static int c_put(Counts *c, int64_t key, int64_t v) {
    if ((c->len + 1) * 2 > c->cap && c_resize(c, c->cap ? c->cap * 2 : 64) < 0) return -1;
    size_t mask = (size_t)c->cap - 1, i = c_home(c, key);
    for (;;) {
        int64_t k = c->s[i].k;
        if (k == key) {
            c->s[i].v = v;
            return 0;
        }
        if (k == C_EMPTY) {
            c->s[i].k = key, c->s[i].v = v, c->len++;
            return 0;
        }
        i = (i + 1) & mask;
    }
}

/* empties slot i, shifting back the entries after it that may move (no tombstone) */
static void c_del_at(Counts *c, size_t i) {
    size_t mask = (size_t)c->cap - 1, j = i;
    for (;;) {
        j = (j + 1) & mask;
        int64_t k = c->s[j].k;
        if (k == C_EMPTY) break;
        size_t h = c_home(c, k);
        if (((j - h) & mask) >= ((j - i) & mask)) { /* its home is not in (i, j] */
            c->s[i] = c->s[j];
            i = j;
        }
    }
    c->s[i].k = C_EMPTY;
    c->len--;
}

/* a Python int as a key: 0, or -1 with the error set (TypeError / OverflowError) */
static int c_key(PyObject *o, int64_t *out) {
    if (!PyLong_Check(o)) {
        PyErr_SetString(PyExc_TypeError, "Counts: keys are ints");
        return -1;
    }
    ll k = PyLong_AsLongLong(o);
    if (k == -1 && PyErr_Occurred()) return -1;
    if (k < 0) {
        PyErr_SetString(PyExc_OverflowError, "Counts: keys are >= 0");
        return -1;
    }
    *out = k;
    return 0;
}

static PyObject *counts_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
    if ((kw && PyDict_GET_SIZE(kw)) || !PyArg_ParseTuple(args, ":Counts")) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "Counts() takes no arguments");
        return NULL;
    }
    Counts *c = (Counts *)type->tp_alloc(type, 0);
    if (!c) return NULL;
    c->s = NULL, c->cap = 0, c->len = 0, c->shift = 64;
    return (PyObject *)c;
}

static void counts_dealloc(Counts *c) {
    free(c->s);
    Py_TYPE(c)->tp_free((PyObject *)c);
}

static Py_ssize_t counts_len(Counts *c) { return c->len; }

static int counts_contains(Counts *c, PyObject *o) {
    int64_t k;
    if (!PyLong_Check(o)) return 0;
    if (c_key(o, &k) < 0) {
        PyErr_Clear(); /* a negative or huge int is no key */
        return 0;
    }
    return c_find(c, k) >= 0;
}

static PyObject *counts_getitem(Counts *c, PyObject *o) {
    int64_t k;
    Py_ssize_t i = -1;
    if (PyLong_Check(o)) {
        if (c_key(o, &k) < 0) PyErr_Clear();
        else i = c_find(c, k);
    }
    if (i < 0) {
        PyErr_SetObject(PyExc_KeyError, o);
        return NULL;
    }
    return PyLong_FromLongLong(c->s[i].v);
}

static int counts_setitem(Counts *c, PyObject *o, PyObject *v) {
    int64_t k;
    if (c_key(o, &k) < 0) return -1;
    if (v == NULL) {
        Py_ssize_t i = c_find(c, k);
        if (i < 0) {
            PyErr_SetObject(PyExc_KeyError, o);
            return -1;
        }
        c_del_at(c, (size_t)i);
        return 0;
    }
    ll x = PyLong_AsLongLong(v);
    if (x == -1 && PyErr_Occurred()) return -1;
    return c_put(c, k, x);
}

static PyObject *counts_get(Counts *c, PyObject *args) {
    PyObject *o, *dflt = Py_None;
    if (!PyArg_ParseTuple(args, "O|O:get", &o, &dflt)) return NULL;
    int64_t k;
    Py_ssize_t i = -1;
    if (PyLong_Check(o)) {
        if (c_key(o, &k) < 0) PyErr_Clear();
        else i = c_find(c, k);
    }
    if (i < 0) {
        Py_INCREF(dflt);
        return dflt;
    }
    return PyLong_FromLongLong(c->s[i].v);
}

/* what: 0 keys, 1 values, 2 (key, value) pairs; a list in slot order */
static PyObject *counts_list(Counts *c, int what) {
    PyObject *out = PyList_New(c->len);
    if (!out) return NULL;
    Py_ssize_t m = 0;
    for (Py_ssize_t i = 0; i < c->cap; i++) {
        if (c->s[i].k == C_EMPTY) continue;
        PyObject *x = what == 0   ? PyLong_FromLongLong(c->s[i].k)
                      : what == 1 ? PyLong_FromLongLong(c->s[i].v)
                                  : Py_BuildValue("(LL)", (ll)c->s[i].k, (ll)c->s[i].v);
        if (!x) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, m++, x);
    }
    return out;
}

static PyObject *counts_keys(Counts *c, PyObject *Py_UNUSED(a)) { return counts_list(c, 0); }
static PyObject *counts_values(Counts *c, PyObject *Py_UNUSED(a)) { return counts_list(c, 1); }
static PyObject *counts_items(Counts *c, PyObject *Py_UNUSED(a)) { return counts_list(c, 2); }

static PyObject *counts_iter(Counts *c) {
    PyObject *ks = counts_list(c, 0);
    if (!ks) return NULL;
    PyObject *it = PyObject_GetIter(ks);
    Py_DECREF(ks);
    return it;
}

static PyObject *counts_copy(Counts *c, PyObject *Py_UNUSED(a)) {
    Counts *d = (Counts *)CountsType.tp_alloc(&CountsType, 0);
    if (!d) return NULL;
    d->s = NULL, d->cap = 0, d->len = 0, d->shift = 64;
    if (c->cap) {
        d->s = malloc(sizeof(CSlot) * (size_t)c->cap);
        if (!d->s) {
            Py_DECREF(d);
            return PyErr_NoMemory();
        }
        memcpy(d->s, c->s, sizeof(CSlot) * (size_t)c->cap);
        d->cap = c->cap, d->len = c->len, d->shift = c->shift;
    }
    return (PyObject *)d;
}

/* the contents as a dict (== with a dict, repr) */
static PyObject *counts_dict(Counts *c) {
    PyObject *d = PyDict_New();
    if (!d) return NULL;
    for (Py_ssize_t i = 0; i < c->cap; i++) {
        if (c->s[i].k == C_EMPTY) continue;
        PyObject *k = PyLong_FromLongLong(c->s[i].k), *v = PyLong_FromLongLong(c->s[i].v);
        int r = (k && v) ? PyDict_SetItem(d, k, v) : -1;
        Py_XDECREF(k);
        Py_XDECREF(v);
        if (r < 0) {
            Py_DECREF(d);
            return NULL;
        }
    }
    return d;
}

/* == / != of a compiled map with a Python one: mine (a new reference, NULL on error)
   is its contents as the Python type, compared with b */
static PyObject *eq_contents(PyObject *mine, PyObject *b, int op) {
    if (!mine) return NULL;
    int eq = PyObject_RichCompareBool(mine, b, Py_EQ);
    Py_DECREF(mine);
    if (eq < 0) return NULL;
    return PyBool_FromLong(op == Py_NE ? !eq : eq);
}

static PyObject *counts_richcompare(PyObject *a, PyObject *b, int op) {
    if ((op != Py_EQ && op != Py_NE) || !IS_COUNTS(a) || !(IS_COUNTS(b) || PyDict_Check(b)))
        Py_RETURN_NOTIMPLEMENTED;
    Counts *x = (Counts *)a, *y = (Counts *)b;
    if (!IS_COUNTS(b)) return eq_contents(counts_dict(x), b, op);
    int eq = x->len == y->len;
    for (Py_ssize_t i = 0; eq && i < x->cap; i++) {
        if (x->s[i].k == C_EMPTY) continue;
        Py_ssize_t j = c_find(y, x->s[i].k);
        eq = j >= 0 && y->s[j].v == x->s[i].v;
    }
    return PyBool_FromLong(op == Py_NE ? !eq : eq);
}

static PyObject *counts_repr(Counts *c) {
    PyObject *d = counts_dict(c);
    if (!d) return NULL;
    PyObject *r = PyUnicode_FromFormat("Counts(%R)", d);
    Py_DECREF(d);
    return r;
}

static PyMappingMethods counts_as_mapping = {
    (lenfunc)counts_len, (binaryfunc)counts_getitem, (objobjargproc)counts_setitem};
static PySequenceMethods counts_as_sequence = {.sq_contains = (objobjproc)counts_contains};

static PyMethodDef counts_methods[] = {
    {"get", (PyCFunction)counts_get, METH_VARARGS, "c.get(key, default=None), as a dict's."},
    {"keys", (PyCFunction)counts_keys, METH_NOARGS, "The keys, as a list (slot order)."},
    {"values", (PyCFunction)counts_values, METH_NOARGS, "The counts, as a list (slot order)."},
    {"items", (PyCFunction)counts_items, METH_NOARGS, "(key, count) pairs, as a list."},
    {"copy", (PyCFunction)counts_copy, METH_NOARGS, "A copy (one memcpy)."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject CountsType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "vah.planning._sipp.Counts",
    .tp_basicsize = sizeof(Counts),
    .tp_dealloc = (destructor)counts_dealloc,
    .tp_repr = (reprfunc)counts_repr,
    .tp_as_sequence = &counts_as_sequence,
    .tp_as_mapping = &counts_as_mapping,
    .tp_hash = PyObject_HashNotImplemented,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "int key >= 0 -> int count: the reservation table's edge and shared counts.",
    .tp_richcompare = counts_richcompare,
    .tp_iter = (getiterfunc)counts_iter,
    .tp_methods = counts_methods,
    .tp_new = counts_new,
};

/* ---- Times: the reservation table's ``times`` (each cell's reserved times) in C ----

   Per cell a sorted int32 array of the distinct times at which it is reserved; none
   for a cell not reserved now. The table's compiled loops insert and remove times
   in place and the search bisects them with no int object per time. From Python,
   times[c] is a new list of those times (the shared int objects, `new_int`), or None
   for none, as in the list of lists the Python loops keep; iteration gives every
   cell's, == compares with such a list or another Times. */
typedef struct {
    int32_t *a;
    int32_t len, cap;
} TCell;

typedef struct {
    PyObject_HEAD
    TCell *c;
    Py_ssize_t n;
} Times;

static PyTypeObject TimesType;
#define IS_TIMES(o) (Py_TYPE(o) == &TimesType)

static Times *times_alloc(Py_ssize_t n) {
    Times *t = (Times *)TimesType.tp_alloc(&TimesType, 0);
    if (!t) return NULL;
    t->n = n;
    t->c = calloc(n > 0 ? (size_t)n : 1, sizeof(TCell));
    if (!t->c) {
        Py_DECREF(t);
        return (Times *)PyErr_NoMemory();
    }
    return t;
}

static PyObject *times_new(PyTypeObject *type, PyObject *args, PyObject *kw) {
    (void)type;
    Py_ssize_t n;
    if ((kw && PyDict_GET_SIZE(kw)) || !PyArg_ParseTuple(args, "n:Times", &n)) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_TypeError, "Times(n) takes no keywords");
        return NULL;
    }
    if (n < 0) {
        PyErr_SetString(PyExc_ValueError, "Times: the number of cells is >= 0");
        return NULL;
    }
    return (PyObject *)times_alloc(n);
}

static void times_dealloc(Times *t) {
    if (t->c)
        for (Py_ssize_t i = 0; i < t->n; i++) free(t->c[i].a);
    free(t->c);
    Py_TYPE(t)->tp_free((PyObject *)t);
}

static Py_ssize_t times_len(Times *t) { return t->n; }

/* cell c's times as a new list (None when none): c is in range */
static PyObject *times_cell(Times *t, Py_ssize_t c) {
    TCell *tc = &t->c[c];
    if (!tc->len) Py_RETURN_NONE;
    PyObject *out = PyList_New(tc->len);
    if (!out) return NULL;
    for (int32_t k = 0; k < tc->len; k++) {
        PyObject *x = new_int(tc->a[k]);
        if (!x) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, k, x);
    }
    return out;
}

static PyObject *times_item(Times *t, Py_ssize_t c) {
    if (c < 0 || c >= t->n) {
        PyErr_SetString(PyExc_IndexError, "Times: cell out of range");
        return NULL;
    }
    return times_cell(t, c);
}

static PyObject *times_all(Times *t) {
    PyObject *out = PyList_New(t->n);
    if (!out) return NULL;
    for (Py_ssize_t c = 0; c < t->n; c++) {
        PyObject *x = times_cell(t, c);
        if (!x) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, c, x);
    }
    return out;
}

static PyObject *times_iter(Times *t) {
    PyObject *all = times_all(t);
    if (!all) return NULL;
    PyObject *it = PyObject_GetIter(all);
    Py_DECREF(all);
    return it;
}

static PyObject *times_copy(Times *t, PyObject *Py_UNUSED(a)) {
    Times *d = times_alloc(t->n);
    if (!d) return NULL;
    for (Py_ssize_t c = 0; c < t->n; c++) {
        TCell *s = &t->c[c];
        if (!s->len) continue;
        d->c[c].a = malloc(sizeof(int32_t) * (size_t)s->len);
        if (!d->c[c].a) {
            Py_DECREF(d);
            return PyErr_NoMemory();
        }
        memcpy(d->c[c].a, s->a, sizeof(int32_t) * (size_t)s->len);
        d->c[c].len = d->c[c].cap = s->len;
    }
    return (PyObject *)d;
}

static inline Py_ssize_t i32_left(const int32_t *a, Py_ssize_t n, ll x) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) >> 1;
        if (a[mid] < x) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}
static inline Py_ssize_t i32_right(const int32_t *a, Py_ssize_t n, ll x) {
    Py_ssize_t lo = 0, hi = n;
    while (lo < hi) {
        Py_ssize_t mid = (lo + hi) >> 1;
        if (x < a[mid]) hi = mid;
        else lo = mid + 1;
    }
    return lo;
}

static PyObject *times_bisect_right(Times *t, PyObject *args) {
    Py_ssize_t c;
    ll x;
    if (!PyArg_ParseTuple(args, "nL:bisect_right", &c, &x)) return NULL;
    if (c < 0 || c >= t->n) {
        PyErr_SetString(PyExc_IndexError, "Times: cell out of range");
        return NULL;
    }
    return PyLong_FromSsize_t(i32_right(t->c[c].a, t->c[c].len, x));
}

static PyObject *times_between(Times *t, PyObject *args) {
    Py_ssize_t c;
    ll lo, hi;
    if (!PyArg_ParseTuple(args, "nLL:between", &c, &lo, &hi)) return NULL;
    if (c < 0 || c >= t->n) {
        PyErr_SetString(PyExc_IndexError, "Times: cell out of range");
        return NULL;
    }
    const TCell *tc = &t->c[c];
    Py_ssize_t a = i32_left(tc->a, tc->len, lo), b = i32_left(tc->a, tc->len, hi);
    if (b < a) b = a;
    PyObject *out = PyList_New(b - a);
    if (!out) return NULL;
    for (Py_ssize_t k = a; k < b; k++) {
        PyObject *x = new_int(tc->a[k]);
        if (!x) {
            Py_DECREF(out);
            return NULL;
        }
        PyList_SET_ITEM(out, k - a, x);
    }
    return out;
}

/* free_row(c, t0, hi, span, nxt0): plan_path's row E[k] of cell c (list of span ints):
   entry i < hi is the earliest time >= t0 + i at which c is not reserved, where a
   time whose later ones up to t0 + hi are all reserved gets nxt0; entries >= hi are
   INF. The Python loop it replaces walked a queue's hundreds of reserved times. */
static PyObject *times_free_row(Times *t, PyObject *args) {
    Py_ssize_t c, hi, span;
    ll t0, nxt0;
    if (!PyArg_ParseTuple(args, "nLnnL:free_row", &c, &t0, &hi, &span, &nxt0)) return NULL;
    if (c < 0 || c >= t->n || hi < 0 || span < hi) {
        PyErr_SetString(PyExc_ValueError, "free_row: cell, hi or span out of range");
        return NULL;
    }
    const TCell *tc = &t->c[c];
    Py_ssize_t a = i32_left(tc->a, tc->len, t0), b = i32_left(tc->a, tc->len, t0 + hi);
    PyObject *out = PyList_New(span);
    if (!out) return NULL;
    PyObject *inf = NULL;
    for (Py_ssize_t i = span - 1; i >= hi; i--) {
        if (!inf && !(inf = PyLong_FromLongLong(INF_))) goto fail;
        Py_INCREF(inf);
        PyList_SET_ITEM(out, i, inf);
    }
    ll nxt = nxt0; /* the answer for the time after i */
    Py_ssize_t k = b - 1;
    for (Py_ssize_t i = hi - 1; i >= 0; i--) {
        ll x = t0 + i;
        if (k >= a && tc->a[k] == x) {
            k--;
        } else {
            nxt = x;
        }
        PyObject *v = new_int(nxt);
        if (!v) goto fail;
        PyList_SET_ITEM(out, i, v);
    }
    Py_XDECREF(inf);
    return out;
fail:
    Py_XDECREF(inf);
    Py_DECREF(out); /* (unset items are NULL: list_dealloc skips them) */
    return NULL;
}

static PyObject *times_richcompare(PyObject *a, PyObject *b, int op) {
    if ((op != Py_EQ && op != Py_NE) || !IS_TIMES(a) || !(IS_TIMES(b) || PyList_Check(b)))
        Py_RETURN_NOTIMPLEMENTED;
    Times *x = (Times *)a, *y = (Times *)b;
    if (!IS_TIMES(b)) return eq_contents(times_all(x), b, op);
    int eq = x->n == y->n;
    for (Py_ssize_t c = 0; eq && c < x->n; c++)
        eq = x->c[c].len == y->c[c].len &&
             !memcmp(x->c[c].a, y->c[c].a, sizeof(int32_t) * (size_t)x->c[c].len);
    return PyBool_FromLong(op == Py_NE ? !eq : eq);
}

/* insert t into cell c's times at position at (t not there): 0, or -1 (no memory) */
static int tc_insert(TCell *tc, Py_ssize_t at, ll t) {
    if (tc->len == tc->cap) {
        int32_t nc = tc->cap ? tc->cap * 2 : 4;
        int32_t *na = realloc(tc->a, sizeof(int32_t) * (size_t)nc);
        if (!na) {
            PyErr_NoMemory();
            return -1;
        }
        tc->a = na, tc->cap = nc;
    }
    memmove(tc->a + at + 1, tc->a + at, sizeof(int32_t) * (size_t)(tc->len - at));
    tc->a[at] = (int32_t)t;
    tc->len++;
    return 0;
}

static PySequenceMethods times_as_sequence = {
    .sq_length = (lenfunc)times_len, .sq_item = (ssizeargfunc)times_item};

static PyMethodDef times_methods[] = {
    {"copy", (PyCFunction)times_copy, METH_NOARGS, "A copy."},
    {"bisect_right", (PyCFunction)times_bisect_right, METH_VARARGS,
     "bisect_right(c, t): how many of cell c's times are <= t."},
    {"between", (PyCFunction)times_between, METH_VARARGS,
     "between(c, lo, hi): cell c's times t with lo <= t < hi, ascending."},
    {"free_row", (PyCFunction)times_free_row, METH_VARARGS,
     "free_row(c, t0, hi, span, nxt0): plan_path's earliest-free-time row of cell c."},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject TimesType = {
    PyVarObject_HEAD_INIT(NULL, 0).tp_name = "vah.planning._sipp.Times",
    .tp_basicsize = sizeof(Times),
    .tp_dealloc = (destructor)times_dealloc,
    .tp_as_sequence = &times_as_sequence,
    .tp_hash = PyObject_HashNotImplemented,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Each cell's sorted reserved times: the reservation table's times.",
    .tp_richcompare = times_richcompare,
    .tp_iter = (getiterfunc)times_iter,
    .tp_methods = times_methods,
    .tp_new = times_new,
};

/* a read view of cell c's times in a Times or a list of lists / None */
typedef struct {
    const int32_t *a; /* a Times' array, or NULL */
    PyObject *l;      /* or the list (borrowed) */
    Py_ssize_t n;     /* 0: none */
} TV;

static inline TV tv_of(PyObject *times, int is_t, ll c) {
    TV v;
    if (is_t) {
        const TCell *tc = &((Times *)times)->c[c];
        v.a = tc->a, v.l = NULL, v.n = tc->len;
    } else {
        PyObject *x = PyList_GET_ITEM(times, c);
        v.a = NULL;
        if (PyList_CheckExact(x)) v.l = x, v.n = PyList_GET_SIZE(x);
        else v.l = NULL, v.n = 0;
    }
    return v;
}
static inline ll tv_at(const TV *v, Py_ssize_t i) {
    return v->a ? (ll)v->a[i] : LI(v->l, i);
}
static inline Py_ssize_t tv_left(const TV *v, ll x) {
    if (v->a) return i32_left(v->a, v->n, x);
    return v->n ? bis_left(v->l, x) : 0;
}
static inline Py_ssize_t tv_right(const TV *v, ll x) {
    if (v->a) return i32_right(v->a, v->n, x);
    return v->n ? bis_right(v->l, x) : 0;
}

/* times: a Times or a list of n cells' lists; 1 for a Times, 0 a list, -1 error */
static int times_kind(PyObject *times, ll n, const char *what) {
    if (IS_TIMES(times)) {
        if (((Times *)times)->n == n) return 1;
    } else if (PyList_CheckExact(times)) {
        if (PyList_GET_SIZE(times) == n) return 0;
    } else {
        PyErr_Format(PyExc_TypeError, "%s: times must be a Times or a list", what);
        return -1;
    }
    PyErr_Format(PyExc_ValueError, "%s: times holds another number of cells", what);
    return -1;
}

/* a table's count map: a Counts (the table's own) or a dict (tables built without the
   compiled loops): 0, or -1 with a TypeError naming the argument */
static int counts_or_dict(PyObject *o, const char *what) {
    if (IS_COUNTS(o) || PyDict_Check(o)) return 0;
    PyErr_Format(PyExc_TypeError, "%s must be a Counts or a dict, not %.80s", what,
                 Py_TYPE(o)->tp_name);
    return -1;
}

static int neg_key(void) {
    PyErr_SetString(PyExc_ValueError, "reservation key < 0 (a time before 0?)");
    return -1;
}

/* edge reservation test: key in eres */
static inline int in_dict(PyObject *d, ll key) {
    if (IS_COUNTS(d)) return key >= 0 ? c_find((Counts *)d, key) >= 0 : 0;
    PyObject *k = PyLong_FromLongLong(key);
    if (!k) return -1;
    int r = PyDict_Contains(d, k);
    Py_DECREF(k);
    return r;
}

static PyObject *search(PyObject *self, PyObject *args) {
    PyObject *nbr, *walls, *times, *ff, *lastv, *eres, *dh, *tail_h, *wp, *E, *legd;
    PyObject *sealed, *holds, *static_rest;
    ll n, gb, span, t0, t_last, horizon, wd, wn, start, leg0, ht0, h0, sid0, goal;
    ll seal_after, relax_after;
    if (!PyArg_ParseTuple(args, "OLOOO!O!OO!O!O!O!O!LLLLLLLLLLLLLOOOLL", &nbr, &n, &walls,
                          &times, &PyList_Type, &ff, &PyList_Type, &lastv, &eres,
                          &PyList_Type, &dh, &PyList_Type, &tail_h, &PyList_Type, &wp,
                          &PyList_Type, &E, &PyList_Type, &legd, &gb, &span, &t0, &t_last,
                          &horizon, &wd, &wn, &start, &leg0, &ht0, &h0, &sid0, &goal, &sealed,
                          &holds, &static_rest, &seal_after, &relax_after) ||
        counts_or_dict(eres, "search: eres") < 0)
        return NULL;
    const int is_t = times_kind(times, n, "search");
    if (is_t < 0) return NULL;
    if (PyList_GET_SIZE(dh) != PyList_GET_SIZE(wp) || PyList_GET_SIZE(tail_h) <= PyList_GET_SIZE(wp) ||
        PyList_GET_SIZE(E) + 1 < PyList_GET_SIZE(wp) || PyList_GET_SIZE(legd) + 1 < PyList_GET_SIZE(wp) ||
        PyList_GET_SIZE(ff) != n || PyList_GET_SIZE(lastv) != n) {
        PyErr_SetString(PyExc_ValueError, "search: inconsistent sizes");
        return NULL;
    }
    /* the heuristic maps, read in place: Grid's int32 arrays */
    const Py_ssize_t ndh = PyList_GET_SIZE(dh);
    Py_buffer *views = calloc(ndh > 0 ? ndh : 1, sizeof(Py_buffer));
    const int32_t **dhp = calloc(ndh > 0 ? ndh : 1, sizeof(int32_t *));
    Py_ssize_t nviews = 0;
    if (!views || !dhp) {
        free(views), free(dhp);
        return PyErr_NoMemory();
    }
    for (; nviews < ndh; nviews++) {
        if (map_view(PyList_GET_ITEM(dh, nviews), &views[nviews], n, 0, "search: each of dh") < 0)
            break;
        dhp[nviews] = (const int32_t *)views[nviews].buf;
    }
    if (nviews < ndh) {
        for (Py_ssize_t i = 0; i < nviews; i++) PyBuffer_Release(&views[i]);
        free(views), free(dhp);
        return NULL;
    }
    Heap heap = {NULL, 0, 0};
    Labels lab = {NULL, 0, 0};
    Map labels = {NULL, NULL, 0, 0};
    ll *arr_a = NULL, *arr_j = NULL;
    Py_ssize_t arr_cap = 0;
    PyObject *result = NULL;
    ll expanded = 0, check_at = seal_after, found = -1, static_from = -1;
    int err = 0;
    for (Py_ssize_t i = 0; i < PyList_GET_SIZE(E); i++)
        if (!PyList_Check(PyList_GET_ITEM(E, i)) || PyList_GET_SIZE(PyList_GET_ITEM(E, i)) < span) {
            PyErr_SetString(PyExc_TypeError, "search: E must hold lists of span ints");
            goto fail;
        }
    if (prepare_grid(nbr, n) < 0 || prepare_walls(walls) < 0) goto fail;
    const ll L = PyList_GET_SIZE(wp), L1 = L + 1, nn = n * n, L1n = L1 * n;
    const i128 M = M_, M1 = M_ - 1, wdM = (i128)wd * M_, wnM = (i128)wn * M_;
    HT ht = {dhp, E, legd, t0, span, gb, L};
    PyObject **ffv = ((PyListObject *)ff)->ob_item;
    PyObject **lastvv = ((PyListObject *)lastv)->ob_item;
    const ll ffgoal = PyLong_AsLongLong(ffv[goal]);
    if (minit(&labels, 1024) < 0) goto nomem;
    if (lpush(&lab, (int32_t)start, t0, 0, (int32_t)leg0, -1) < 0) goto nomem;
    {
        Py_ssize_t s = mslot(&labels, sid0);
        labels.keys[s] = sid0, labels.vals[s] = 0, labels.used = 1;
    }
    if (hpush(&heap, ((((i128)t0 * wd + (i128)ht0 * wn) * M + h0) * M + (M1 - t0)), 0) < 0)
        goto nomem;

    while (heap.len) {
        HItem top = hpop(&heap);
        ll lid = top.lid;
        if (lid < 0) { /* a static completion */
            if (!(lid & 1)) {
                static_from = (-2 - lid) >> 1;
                break;
            }
            ll sl = (-1 - lid) >> 1;
            Label *s = &lab.a[sl];
            ll c = s->cell, t = s->t, m = s->m, lg = s->leg;
            PyObject *rest = PyObject_CallFunction(static_rest, "LL", c, lg);
            if (!rest) goto fail;
            if (rest == Py_None) {
                Py_DECREF(rest);
                continue;
            }
            ll rem = (ll)PyObject_Length(rest);
            Py_DECREF(rest);
            if (rem < 0) goto fail;
            if (rem == dhp[lg][c] + LI(tail_h, lg)) {
                static_from = sl;
                break;
            }
            if (t + rem <= horizon &&
                hpush(&heap, (((i128)(t + rem) * wd * M + m + rem) * M + (M1 - t)), -2 - 2 * sl) < 0)
                goto nomem;
            continue;
        }
        if (!lab.a[lid].alive) continue;
        lab.a[lid].alive = 0;
        const ll c = lab.a[lid].cell, t = lab.a[lid].t, m = lab.a[lid].m, leg = lab.a[lid].leg;
        if (leg == L) {
            found = lid;
            break;
        }
        expanded++;
        if (expanded == check_at) {
            int b;
            if (check_at == seal_after) {
                check_at = relax_after;
                if (call_bool(sealed, &b) < 0) goto fail;
                if (b) break;
            } else {
                check_at = -1;
                if (call_bool(holds, &b) < 0) goto fail;
                if (!b) break;
            }
        }
        const int32_t *dl = dhp[leg];
        const ll tl = LI(tail_h, leg);
        if (t >= t_last) {
            ll rem = dl[c] + tl;
            if (rem < INF_ && t + rem <= horizon &&
                hpush(&heap, (((((i128)t * wd + (i128)rem * wn) * M + m + rem) * M + (M1 - t))),
                      -1 - 2 * lid) < 0)
                goto nomem;
            continue;
        }
        if (t >= horizon) continue;
        const TV ts = tv_of(times, is_t, c);
        ll e = INF_;
        if (ts.n) {
            Py_ssize_t k = tv_right(&ts, t);
            if (k < ts.n) e = tv_at(&ts, k) - 1;
        }
        ll ffc = int_of(ffv[c]);
        if (ffc <= e) e = ffc - 1;
        const ll amax = e < horizon ? e + 1 : horizon;
        const ll nm = m + 1;
        const ll wleg = LI(wp, leg);
        const int last_leg = leg == L - 1, two_left = leg == L - 2;
        PyObject *E_leg = NULL;
        ll legd_leg = 0;
        if (two_left) {
            E_leg = PyList_GET_ITEM(E, leg);
            legd_leg = LI(legd, leg);
        }
        const ll legn = leg * n;
        for (int32_t q = g_off[c]; q < g_off[c + 1]; q++) {
            const ll nx = g_adj[q];
            if (g_wall[nx]) continue;
            ll h = 0;
            if (nx != wleg) {
                h = dl[nx] + tl;
                if (h >= INF_) continue;
            }
            const TV tn = tv_of(times, is_t, nx);
            const ll ffn = int_of(ffv[nx]);
            ll a = t + 1;
            Py_ssize_t na = 0;
            if (arr_cap == 0) {
                arr_cap = 64;
                arr_a = malloc(sizeof(ll) * arr_cap);
                arr_j = malloc(sizeof(ll) * arr_cap);
                if (!arr_a || !arr_j) goto nomem;
            }
            if (tn.n == 0) {
                if (a > amax || a >= ffn) continue;
                arr_a[0] = a, arr_j[0] = 0, na = 1;
            } else {
                /* the earliest arrival in every safe interval of nx that departures
                   from c in [t + 1, amax] reach */
                Py_ssize_t j = tv_left(&tn, a), ln = tn.n;
                const ll sk = nx * n + c - nn;
                while (a <= amax && a < ffn) {
                    if (j < ln && tv_at(&tn, j) == a) {
                        a++, j++;
                        continue;
                    }
                    ll iend = j < ln ? tv_at(&tn, j) - 1 : INF_;
                    if (ffn <= iend) iend = ffn - 1;
                    const ll lim = iend < amax ? iend : amax;
                    /* a swap nx -> c arriving at a puts a robot on c at a: c is
                       free on [t + 1, e], so only a = e + 1 can meet one (the table
                       reserves a state for every move's both ends) */
                    while (a <= lim && a > e) {
                        int r = in_dict(eres, a * nn + sk);
                        if (r < 0) goto fail;
                        if (!r) break;
                        a++;
                    }
                    if (a <= lim) {
                        if (na == arr_cap) {
                            Py_ssize_t nc = arr_cap * 2;
                            ll *x = realloc(arr_a, sizeof(ll) * nc);
                            if (!x) goto nomem;
                            arr_a = x;
                            x = realloc(arr_j, sizeof(ll) * nc);
                            if (!x) goto nomem;
                            arr_j = x, arr_cap = nc;
                        }
                        arr_a[na] = a, arr_j[na] = j, na++;
                    }
                    if (j >= ln) break;
                    a = tv_at(&tn, j);
                }
            }
            for (Py_ssize_t r = 0; r < na; r++) {
                const ll a = arr_a[r], j = arr_j[r];
                ll nleg, htv, sid;
                if (nx == wleg) {
                    nleg = leg;
                    while (nleg < L - 1 && nx == LI(wp, nleg)) nleg++;
                    if (nleg == L - 1 && nx == goal && ffgoal >= INF_ &&
                        int_of(lastvv[goal]) <= a)
                        nleg = L;
                    if (nleg == L) {
                        h = htv = 0;
                    } else {
                        h = dhp[nleg][nx] + LI(tail_h, nleg);
                        htv = htime(&ht, nx, a, nleg);
                    }
                    if (h >= INF_) continue;
                    sid = (j * L1 + nleg) * n + nx;
                } else {
                    nleg = leg;
                    if (last_leg) {
                        htv = a + h >= gb ? h : gb - a;
                    } else if (two_left) {
                        ll tau = a + dl[nx];
                        if (tau - t0 < span) {
                            tau = LI(E_leg, tau - t0);
                            if (tau >= INF_) continue;
                        }
                        tau += legd_leg;
                        htv = (tau > gb ? tau : gb) - a;
                    } else {
                        htv = htime(&ht, nx, a, leg);
                    }
                    sid = j * L1n + legn + nx;
                }
                if (htv >= INF_) continue;
                Py_ssize_t s = mslot(&labels, sid);
                const int32_t nlab = (int32_t)lab.len;
                if (labels.keys[s] == -1) {
                    labels.keys[s] = sid;
                    labels.vals[s] = nlab;
                    if (++labels.used * 2 > labels.cap && mgrow(&labels) < 0) goto nomem;
                    if (lpush(&lab, (int32_t)nx, a, nm, (int32_t)nleg, (int32_t)lid) < 0)
                        goto nomem;
                } else {
                    int dominated = 0;
                    for (int32_t o = labels.vals[s]; o >= 0; o = lab.a[o].next)
                        if (lab.a[o].t <= a && lab.a[o].m <= nm) {
                            dominated = 1;
                            break;
                        }
                    if (dominated) continue;
                    /* drop the labels the new one dominates, then add it */
                    int32_t head = -1, tailq = -1;
                    for (int32_t o = labels.vals[s]; o >= 0;) {
                        int32_t nxt = lab.a[o].next;
                        if (a <= lab.a[o].t && nm <= lab.a[o].m) {
                            lab.a[o].alive = 0;
                        } else {
                            if (tailq < 0) head = o;
                            else lab.a[tailq].next = o;
                            tailq = o;
                        }
                        o = nxt;
                    }
                    if (lpush(&lab, (int32_t)nx, a, nm, (int32_t)nleg, (int32_t)lid) < 0)
                        goto nomem;
                    if (tailq >= 0) lab.a[tailq].next = nlab;
                    else head = nlab;
                    labels.vals[s] = head;
                }
                if (hpush(&heap, (((i128)a * wdM + (i128)htv * wnM + nm + h) * M + M1 - a),
                          nlab) < 0)
                    goto nomem;
            }
        }
        if (PyErr_Occurred()) goto fail;
    }
    if (PyErr_Occurred()) goto fail;
    {
        ll kind = 0, fin = -1;
        if (found >= 0) kind = 1, fin = found;
        else if (static_from >= 0) kind = 2, fin = static_from;
        if (kind == 0) {
            result = Py_BuildValue("(LOLLL)", 0LL, Py_None, expanded, -1LL, -1LL);
        } else {
            /* the cells after the start, last first, then reversed */
            Py_ssize_t cnt = 1;
            for (ll id = fin; id > 0; id = lab.a[id].parent) {
                Label *x = &lab.a[id], *p = &lab.a[x->parent];
                cnt += 1 + (x->t - 1 > p->t ? x->t - 1 - p->t : 0);
            }
            PyObject *cells = PyList_New(cnt);
            if (!cells) goto fail;
            Py_ssize_t pos = cnt - 1;
            for (ll id = fin; id > 0; id = lab.a[id].parent) {
                Label *x = &lab.a[id], *p = &lab.a[x->parent];
                PyList_SET_ITEM(cells, pos--, new_int(x->cell));
                for (ll w = x->t - 1 - p->t; w > 0; w--)
                    PyList_SET_ITEM(cells, pos--, new_int(p->cell));
            }
            PyList_SET_ITEM(cells, pos, new_int(start));
            for (Py_ssize_t i = 0; i < cnt; i++)
                if (!PyList_GET_ITEM(cells, i)) {
                    Py_DECREF(cells);
                    goto fail;
                }
            result = Py_BuildValue("(LNLLL)", kind, cells, expanded, (ll)lab.a[fin].cell,
                                   (ll)lab.a[fin].leg);
        }
    }
    goto done;
nomem:
    PyErr_NoMemory();
fail:
    err = 1;
done:
    free(heap.a), free(lab.a), free(labels.keys), free(labels.vals), free(arr_a), free(arr_j);
    for (Py_ssize_t i = 0; i < nviews; i++) PyBuffer_Release(&views[i]);
    free(views), free(dhp);
    if (err) {
        Py_XDECREF(result);
        return NULL;
    }
    return result;
}

/* ---- ReservationTable.reserve / release: the per-cell part (reservations.py) ---- */

/* d[key] += delta (delta +1 or -1) for a dict of counts in which an absent key stands
   for the count ``absent`` and no entry is ``absent`` or less: returns the new count;
   -2 when a -1 found no entry and absent is 0 (nothing to take away), -1 on error.
   The edge dict counts from 0 (`bump`), `shared` from 1 (`bump_shared`). */
static ll bump_from(PyObject *d, ll key, int delta, ll absent) {
    if (IS_COUNTS(d)) {
        Counts *c = (Counts *)d;
        if (key < 0) return neg_key();
        Py_ssize_t i = c_find(c, key);
        if (i < 0 && delta < 0) return absent > 0 ? absent + delta : -2;
        ll cnt = (i >= 0 ? c->s[i].v : absent) + delta;
        if (cnt > absent) {
            if (i >= 0) c->s[i].v = cnt;
            else if (c_put(c, key, cnt) < 0) return -1;
        } else {
            c_del_at(c, (size_t)i); /* (found: a count above absent goes down to it) */
        }
        return cnt;
    }
    PyObject *k = PyLong_FromLongLong(key);
    if (!k) return -1;
    PyObject *v = PyDict_GetItemWithError(d, k);
    if (!v && (PyErr_Occurred() || delta < 0)) {
        Py_DECREF(k);
        return PyErr_Occurred() ? -1 : absent > 0 ? absent + delta : -2;
    }
    ll cnt = (v ? int_of(v) : absent) + delta;
    int r;
    if (cnt > absent) {
        PyObject *nv = PyLong_FromLongLong(cnt);
        r = nv ? PyDict_SetItem(d, k, nv) : -1;
        Py_XDECREF(nv);
    } else {
        r = PyDict_DelItem(d, k);
    }
    Py_DECREF(k);
    return r < 0 ? -1 : cnt;
}

/* d[key] += delta in a dict of counts (a count of 0 is deleted): the new count, 0 when
   deleted, -2 when a -1 found no entry, -1 on error */
static ll bump(PyObject *d, ll key, int delta) { return bump_from(d, key, delta, 0); }

/* d[key] = 1 for a key known to be absent (one dict operation, not two) */
static PyObject *g_one = NULL;

static int put_one(PyObject *d, ll key) {
    if (IS_COUNTS(d)) return key >= 0 ? c_put((Counts *)d, key, 1) : neg_key();
    if (!g_one && !(g_one = PyLong_FromLong(1))) return -1;
    PyObject *k = PyLong_FromLongLong(key);
    if (!k) return -1;
    int r = PyDict_SetItem(d, k, g_one);
    Py_DECREF(k);
    return r;
}

/* del d[key] for a key whose count is 1 when present: 0, -2 when absent, -1 on error */
static int del_one(PyObject *d, ll key) {
    if (IS_COUNTS(d)) {
        Py_ssize_t i = key >= 0 ? c_find((Counts *)d, key) : -1;
        if (i < 0) return -2;
        c_del_at((Counts *)d, (size_t)i);
        return 0;
    }
    PyObject *k = PyLong_FromLongLong(key);
    if (!k) return -1;
    int r = PyDict_DelItem(d, k);
    Py_DECREF(k);
    if (r < 0 && PyErr_ExceptionMatches(PyExc_KeyError)) {
        PyErr_Clear();
        return -2;
    }
    return r;
}

/* shared[key]: the count of a state held by two or more trajectories; absent: one or
   none (times[c] says which). bump_shared(d, key, +1) for a state already held once or
   more: returns the new count; bump_shared(d, key, -1): the new count, 0 when the key
   was absent (the state was held once), -1 on error. */
static ll bump_shared(PyObject *d, ll key, int delta) { return bump_from(d, key, delta, 1); }

/* reserve_cells(shared, edge, times, lastv, n, t0, cells) -> (dv, de): every state and
   move of the trajectory into the table's maps (times: a Times), as the loop of
   ReservationTable.reserve; dv, de: how many vertex / move counts became 2. A state
   absent from times[c] is free, and then so is the move into it (every reserved move
   has its states reserved): it is put with one insertion and one map operation. */
static PyObject *reserve_cells(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *shared, *edge, *times, *lastv, *cells;
    ll n, t0, dv = 0, de = 0;
    if (!PyArg_ParseTuple(args, "OOO!O!LLO!", &shared, &edge, &TimesType, &times,
                          &PyList_Type, &lastv, &n, &t0, &PyTuple_Type, &cells) ||
        counts_or_dict(shared, "reserve: shared") < 0 || counts_or_dict(edge, "reserve: edge") < 0)
        return NULL;
    Times *T = (Times *)times;
    if (T->n != PyList_GET_SIZE(lastv)) {
        PyErr_SetString(PyExc_ValueError, "reserve: inconsistent sizes");
        return NULL;
    }
    if (t0 < 0 || t0 + PyTuple_GET_SIZE(cells) > INT32_MAX) {
        PyErr_SetString(PyExc_OverflowError, "reserve: times out of range");
        return NULL;
    }
    ll prev = -1, t = t0 - 1;
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(cells); i++) {
        ll c = int_of(PyTuple_GET_ITEM(cells, i));
        if (c < 0 || c >= T->n) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_IndexError, "reserve: cell out of range");
            return NULL;
        }
        t++;
        TCell *tc = &T->c[c];
        Py_ssize_t len = tc->len, at = len;
        int present = 0;
        if (len && tc->a[len - 1] >= t) {
            at = i32_left(tc->a, len, t);
            present = at < len && tc->a[at] == t;
        }
        int fresh = !present; /* (c, t) not yet reserved */
        if (fresh) {
            if (tc_insert(tc, at, t) < 0) return NULL;
            if (t > LI(lastv, c)) {
                PyObject *tv = new_int(t);
                if (!tv || PyList_SetItem(lastv, c, tv) < 0) return NULL; /* steals tv */
            }
        } else {
            ll cnt = bump_shared(shared, t * n + c, 1);
            if (cnt < 0) return NULL;
            dv += cnt == 2;
        }
        if (prev != c && prev >= 0) {
            ll ek = ((t - 1) * n + prev) * n + c;
            if (fresh) {
                if (put_one(edge, ek) < 0) return NULL;
            } else {
                ll cnt = bump(edge, ek, 1);
                if (cnt < 0) return NULL;
                de += cnt == 2;
            }
        }
        prev = c;
    }
    return Py_BuildValue("(LL)", dv, de);
}

/* release_cells(shared, edge, times, lastv, n, t0, cells, multi_v, multi_e) -> (dv, de):
   the loop of ReservationTable.release (times: a Times; KeyError when a state was not
   reserved); dv, de: how many vertex / move counts went from 2 to 1. multi_v (multi_e):
   how many vertex (move) counts are above 1; with none, no state is shared (shared is
   not looked at) and a move's count is 1, deleted with one map operation. */
static PyObject *release_cells(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *shared, *edge, *times, *lastv, *cells;
    ll n, t0, multi_v, multi_e, dv = 0, de = 0;
    if (!PyArg_ParseTuple(args, "OOO!O!LLO!LL", &shared, &edge, &TimesType, &times,
                          &PyList_Type, &lastv, &n, &t0, &PyTuple_Type, &cells, &multi_v,
                          &multi_e) ||
        counts_or_dict(shared, "release: shared") < 0 || counts_or_dict(edge, "release: edge") < 0)
        return NULL;
    Times *T = (Times *)times;
    if (T->n != PyList_GET_SIZE(lastv)) {
        PyErr_SetString(PyExc_ValueError, "release: inconsistent sizes");
        return NULL;
    }
    ll prev = -1;
    for (Py_ssize_t i = 0; i < PyTuple_GET_SIZE(cells); i++) {
        ll c = int_of(PyTuple_GET_ITEM(cells, i));
        if (c < 0 || c >= T->n) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_IndexError, "release: cell out of range");
            return NULL;
        }
        ll t = t0 + i, cnt = 0;
        if (multi_v > 0) { /* still held by another trajectory: one count less */
            cnt = bump_shared(shared, t * n + c, -1);
            if (cnt < 0) return NULL;
            dv += cnt == 1;
        }
        if (cnt == 0) {
            TCell *tc = &T->c[c];
            Py_ssize_t k = i32_left(tc->a, tc->len, t);
            if (k >= tc->len || tc->a[k] != t) {
                if (!PyErr_Occurred())
                    PyErr_Format(PyExc_KeyError, "release: cell %lld at t=%lld is not reserved", c,
                                 t);
                return NULL;
            }
            memmove(tc->a + k, tc->a + k + 1, sizeof(int32_t) * (size_t)(tc->len - k - 1));
            tc->len--;
            PyObject *nv = new_int(tc->len ? (ll)tc->a[tc->len - 1] : -1);
            if (!nv || PyList_SetItem(lastv, c, nv) < 0) return NULL;
        }
        if (prev >= 0 && prev != c) {
            ll ek = ((t - 1) * n + prev) * n + c, e;
            if (multi_e == 0) {
                e = del_one(edge, ek);
            } else {
                e = bump(edge, ek, -1);
                de += e == 1;
            }
            if (e == -2) {
                PyErr_Format(PyExc_KeyError, "release: move at t=%lld is not reserved", t - 1);
                return NULL;
            }
            if (e < 0) return NULL;
        }
        prev = c;
    }
    return Py_BuildValue("(LL)", dv, de);
}

/* holds_allow(neighbours, n, start, t0, waypoints, forever_from, walls) -> bool:
   astar._holds_allow (its docstring): the waypoints reached in order by a BFS of
   earliest arrivals in which cell x closes from forever_from[x] on */
static uint32_t *g_seen = NULL, g_seen_gen = 0;
static int32_t *g_arr = NULL, *g_q = NULL;
static ll g_seen_n = 0;

static PyObject *holds_allow(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *wp, *ff, *walls;
    ll n, start, t0;
    if (!PyArg_ParseTuple(args, "OLLLO!O!O", &nbr, &n, &start, &t0, &PyList_Type, &wp,
                          &PyList_Type, &ff, &walls))
        return NULL;
    if (PyList_GET_SIZE(ff) != n || start < 0 || start >= n) {
        PyErr_SetString(PyExc_ValueError, "holds_allow: inconsistent sizes");
        return NULL;
    }
    if (prepare_grid(nbr, n) < 0 || prepare_walls(walls) < 0) return NULL;
    if (g_seen_n != n) {
        free(g_seen), free(g_arr), free(g_q);
        g_seen = calloc(n > 0 ? n : 1, sizeof(uint32_t));
        g_arr = malloc(sizeof(int32_t) * (n > 0 ? n : 1));
        g_q = malloc(sizeof(int32_t) * (n > 0 ? n : 1));
        if (!g_seen || !g_arr || !g_q) {
            g_seen_n = 0;
            return PyErr_NoMemory();
        }
        g_seen_n = n, g_seen_gen = 0;
    }
    PyObject **ffv = ((PyListObject *)ff)->ob_item;
    ll cur = start, t = t0;
    for (Py_ssize_t k = 0; k < PyList_GET_SIZE(wp); k++) {
        ll g = int_of(PyList_GET_ITEM(wp, k));
        if (g < 0 || g >= n) {
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "holds_allow: waypoint");
            return NULL;
        }
        if (cur == g) continue;
        if (++g_seen_gen == 0) {
            memset(g_seen, 0, sizeof(uint32_t) * (size_t)n);
            g_seen_gen = 1;
        }
        ll head = 0, tail = 0;
        g_seen[cur] = g_seen_gen, g_arr[cur] = (int32_t)t;
        g_q[tail++] = (int32_t)cur;
        int reached = 0;
        while (head < tail && !reached) {
            int32_t c = g_q[head++];
            ll a = (ll)g_arr[c] + 1;
            for (int32_t e = g_off[c]; e < g_off[c + 1]; e++) {
                int32_t x = g_adj[e];
                if (g_seen[x] == g_seen_gen || g_wall[x] || a >= int_of(ffv[x])) continue;
                g_seen[x] = g_seen_gen, g_arr[x] = (int32_t)a;
                if (x == g) {
                    reached = 1;
                    break;
                }
                g_q[tail++] = x;
            }
        }
        if (PyErr_Occurred()) return NULL;
        if (!reached) Py_RETURN_FALSE;
        cur = g, t = g_arr[g];
    }
    Py_RETURN_TRUE;
}

/* seg_search(nbr, n, a, goal, d, walls) -> (path, None) or (None, reached):
   astar._seg_search, compiled: the point-to-point A* from a to goal in the grid minus
   walls guided by the int32 map d (cells with d >= INF never entered), the heap ordered
   by (g + d, -g, cell) as the Python tuples are -- every entry distinct, so any heap
   pops them in the same order and the same path comes out. path: the cells after a;
   reached: every cell given a g (the start included) when goal is not reached. */
static uint32_t *g_sa_stamp = NULL, g_sa_gen = 0;
static int32_t *g_sa_g = NULL, *g_sa_par = NULL;
static ll g_sa_n = 0;
#define SA_M ((uint64_t)1 << 21)

static PyObject *seg_search(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *dmap, *walls;
    ll n, a, goal;
    if (!PyArg_ParseTuple(args, "OLLLOO", &nbr, &n, &a, &goal, &dmap, &walls)) return NULL;
    if (a < 0 || a >= n || goal < 0 || goal >= n || n >= (ll)SA_M / 2) {
        /* (n < 2^20: g, cell and f = g + d < 2n fit their fields of the key) */
        PyErr_SetString(PyExc_ValueError, "seg_search: cell out of range, or n >= 2^20");
        return NULL;
    }
    const int is_set = PyAnySet_Check(walls);
    if (prepare_grid(nbr, n) < 0) return NULL;
    if (g_sa_n != n) {
        uint32_t *st = realloc(g_sa_stamp, sizeof(uint32_t) * (size_t)n);
        if (st) g_sa_stamp = st;
        int32_t *gg = realloc(g_sa_g, sizeof(int32_t) * (size_t)n);
        if (gg) g_sa_g = gg;
        int32_t *pp = realloc(g_sa_par, sizeof(int32_t) * (size_t)n);
        if (pp) g_sa_par = pp;
        if (!st || !gg || !pp) {
            g_sa_n = 0;
            return PyErr_NoMemory();
        }
        memset(g_sa_stamp, 0, sizeof(uint32_t) * (size_t)n);
        g_sa_n = n, g_sa_gen = 0;
    }
    if (++g_sa_gen == 0) { /* (wrapped: clear the stamps once) */
        memset(g_sa_stamp, 0, sizeof(uint32_t) * (size_t)n);
        g_sa_gen = 1;
    }
    const uint32_t gen = g_sa_gen;
    Py_buffer view;
    if (map_view(dmap, &view, n, 0, "seg_search: d") < 0) return NULL;
    const int32_t *d = (const int32_t *)view.buf;
    PyObject *reached = NULL, *path = NULL;
    g_hlen = 0; /* the shared heap (`_csr.h`) */
    /* key: f << 42 | (M - 1 - g) << 21 | cell: (f, -g, cell) ascending */
#define SA_KEY(f, g, c) (((uint64_t)(f) << 42) | ((SA_M - 1 - (uint64_t)(g)) << 21) | (uint64_t)(c))
    g_sa_stamp[a] = gen, g_sa_g[a] = 0, g_sa_par[a] = -1;
    if (heap_push(SA_KEY(d[a], 0, a)) < 0) goto nomem;
    int found = 0;
    while (g_hlen > 0) {
        uint64_t k = heap_pop();
        int32_t x = (int32_t)(k & (SA_M - 1));
        int32_t gx = (int32_t)(SA_M - 1 - ((k >> 21) & (SA_M - 1)));
        if (x == goal) {
            found = 1;
            break;
        }
        if (gx > g_sa_g[x]) continue;
        int32_t gn = gx + 1;
        for (int32_t e = g_off[x]; e < g_off[x + 1]; e++) {
            int32_t y = g_adj[e];
            if (d[y] >= (int32_t)INF_) continue;
            if (g_sa_stamp[y] == gen && g_sa_g[y] <= gn) continue;
            PyObject *key = new_int(y);
            if (!key) goto fail;
            int in = is_set ? PySet_Contains(walls, key) : PySequence_Contains(walls, key);
            Py_DECREF(key);
            if (in < 0) goto fail;
            if (in) continue;
            g_sa_stamp[y] = gen, g_sa_g[y] = gn, g_sa_par[y] = x;
            if ((uint64_t)gn >= SA_M - 1 || heap_push(SA_KEY(gn + d[y], gn, y)) < 0) goto nomem;
        }
    }
#undef SA_KEY
    if (found) {
        ll m = 0;
        for (ll x = goal; x != a; x = g_sa_par[x]) m++;
        path = PyList_New((Py_ssize_t)m);
        if (!path) goto fail;
        ll x = goal;
        for (ll i = m - 1; i >= 0; i--) {
            PyObject *v = new_int(x);
            if (!v) goto fail;
            PyList_SET_ITEM(path, (Py_ssize_t)i, v);
            x = g_sa_par[x];
        }
        PyBuffer_Release(&view);
        PyObject *out = Py_BuildValue("(NO)", path, Py_None);
        return out;
    }
    reached = PyList_New(0);
    if (!reached) goto fail;
    for (ll c = 0; c < n; c++)
        if (g_sa_stamp[c] == gen && append_int(reached, c) < 0) goto fail;
    PyBuffer_Release(&view);
    return Py_BuildValue("(ON)", Py_None, reached);
nomem:
    PyErr_NoMemory();
fail:
    PyBuffer_Release(&view);
    Py_XDECREF(path);
    Py_XDECREF(reached);
    return NULL;
}

/* descend(nbr, n, c, goal, d, walls) -> list or None: astar._static_path, compiled: the
   walk down the int32 map d from c to goal (the first neighbour in the grid's order one
   step nearer that is no wall, each step), the cells after c; None when every downhill
   step of some cell is walled (or d has no way down). */
static PyObject *descend(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *dmap, *walls;
    ll n, c, goal;
    if (!PyArg_ParseTuple(args, "OLLLOO", &nbr, &n, &c, &goal, &dmap, &walls)) return NULL;
    if (c < 0 || c >= n || goal < 0 || goal >= n) {
        PyErr_SetString(PyExc_ValueError, "descend: cell out of range");
        return NULL;
    }
    const int is_set = PyAnySet_Check(walls); /* else any container (`in`, as Python's) */
    if (prepare_grid(nbr, n) < 0) return NULL;
    Py_buffer view;
    if (map_view(dmap, &view, n, 0, "descend: d") < 0) return NULL;
    const int32_t *d = (const int32_t *)view.buf;
    PyObject *out = PyList_New(0);
    if (!out) goto fail;
    for (ll steps = 0; c != goal; steps++) {
        int32_t dc = d[c] - 1;
        ll next = -1;
        if (steps >= n) break; /* (a map that is no distance map: no way down) */
        for (int32_t e = g_off[c]; e < g_off[c + 1]; e++) {
            int32_t x = g_adj[e];
            if (d[x] != dc) continue;
            PyObject *key = new_int(x);
            if (!key) goto fail;
            int in = is_set ? PySet_Contains(walls, key) : PySequence_Contains(walls, key);
            Py_DECREF(key);
            if (in < 0) goto fail;
            if (!in) {
                next = x;
                break;
            }
        }
        if (next < 0) break;
        c = next;
        if (append_int(out, c) < 0) goto fail;
    }
    PyBuffer_Release(&view);
    if (c != goal) {
        Py_DECREF(out);
        Py_RETURN_NONE;
    }
    return out;
fail:
    PyBuffer_Release(&view);
    Py_XDECREF(out);
    return NULL;
}

static PyObject *py_new_int(PyObject *self, PyObject *v) {
    (void)self;
    ll x = PyLong_AsLongLong(v);
    if (x == -1 && PyErr_Occurred()) return NULL;
    return new_int(x);
}

/* ---- keep_prefix's walk along its reference, and free_along (prefer.py, reservations.py) ---- */

/* ReservationTable.vertex_free(c, t): 1 free, 0 not */
static inline int vfree(PyObject *ff, PyObject *times, ll c, ll t) {
    if (LI(ff, c) <= t) return 0;
    const TV ts = tv_of(times, IS_TIMES(times), c);
    if (ts.n == 0 || tv_at(&ts, ts.n - 1) < t) return 1;
    return tv_at(&ts, tv_left(&ts, t)) != t;
}

/* ReservationTable.move_free(a, b, t): 1 free, 0 not, -1 error */
static inline int mfree(PyObject *ff, PyObject *times, PyObject *eres, ll n, ll a, ll b, ll t) {
    if (!vfree(ff, times, b, t + 1)) return 0;
    int in = in_dict(eres, (t * n + b) * n + a);
    return in < 0 ? -1 : !in;
}

/* prefix(reference, limit, t0, wp, leg0, walls, blocked, ff, times, eres, n)
     -> (legs, moves): keep_prefix's walk (prefer.py), the same lists: from k = 1 while
   k < limit and the reference's step k - 1 -> k is admissible (no wall, free in the
   table) and does not reach the last waypoint, the waypoint index and the moves after
   step k. reference: a tuple of cells; wp: a list. */
static PyObject *prefix(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *ref, *wp, *walls, *blocked, *ff, *times, *eres;
    ll limit, t0, leg, n;
    if (!PyArg_ParseTuple(args, "O!LLO!LOO!O!OOL", &PyTuple_Type, &ref, &limit, &t0,
                          &PyList_Type, &wp, &leg, &walls, &PyBytes_Type, &blocked,
                          &PyList_Type, &ff, &times, &eres, &n) ||
        counts_or_dict(eres, "prefix: eres") < 0 || times_kind(times, n, "prefix") < 0)
        return NULL;
    Py_ssize_t L = PyList_GET_SIZE(wp), R = PyTuple_GET_SIZE(ref);
    if (!PyAnySet_Check(walls) || L < 1 || limit > R || PyList_GET_SIZE(ff) != n ||
        PyBytes_GET_SIZE(blocked) != n) {
        PyErr_SetString(PyExc_ValueError, "prefix: inconsistent arguments");
        return NULL;
    }
    const char *bl = PyBytes_AS_STRING(blocked);
    ll goal = LI(wp, L - 1), mv = 0;
    PyObject *legs = PyList_New(0), *moves = PyList_New(0);
    if (!legs || !moves || append_int(legs, leg) < 0 || append_int(moves, 0) < 0) goto fail;
    for (ll k = 1; k < limit; k++) {
        ll a = int_of(PyTuple_GET_ITEM(ref, k - 1)), b = int_of(PyTuple_GET_ITEM(ref, k));
        ll t = t0 + k - 1;
        if (b < 0 || b >= n || a < 0 || a >= n) {
            PyErr_SetString(PyExc_ValueError, "prefix: a cell out of range");
            goto fail;
        }
        if (a == b) {
            if (!vfree(ff, times, b, t + 1)) break;
        } else {
            if (bl[b]) break;
            int w = PySet_Contains(walls, PyTuple_GET_ITEM(ref, k));
            if (w < 0) goto fail;
            if (w) break;
            int f = mfree(ff, times, eres, n, a, b, t);
            if (f < 0) goto fail;
            if (!f) break;
        }
        if (leg == L - 1 && b == goal) break; /* the continuation must still reach the goal */
        while (leg < L - 1 && b == LI(wp, leg)) leg++;
        mv += (a != b);
        if (append_int(legs, leg) < 0 || append_int(moves, mv) < 0) goto fail;
    }
    return Py_BuildValue("(NN)", legs, moves);
fail:
    Py_XDECREF(legs);
    Py_XDECREF(moves);
    return NULL;
}

/* free_along(cells, t0, ff, times, eres, lastv, n) -> bool: ReservationTable.free_along
   of the trajectory (t0, cells) (every state and move free, and it may end where it
   ends). cells: a tuple. */
static PyObject *free_along(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *cells, *ff, *times, *eres, *lastv;
    ll t0, n;
    if (!PyArg_ParseTuple(args, "O!LO!OOO!L", &PyTuple_Type, &cells, &t0, &PyList_Type, &ff,
                          &times, &eres, &PyList_Type, &lastv, &n) ||
        counts_or_dict(eres, "free_along: eres") < 0 || times_kind(times, n, "free_along") < 0)
        return NULL;
    Py_ssize_t m = PyTuple_GET_SIZE(cells);
    if (m < 1 || PyList_GET_SIZE(ff) != n ||
        PyList_GET_SIZE(lastv) != n) {
        PyErr_SetString(PyExc_ValueError, "free_along: inconsistent arguments");
        return NULL;
    }
    ll prev = -1;
    for (Py_ssize_t k = 0; k < m; k++) { /* each cell checked as the loop reaches it */
        ll c = int_of(PyTuple_GET_ITEM(cells, k));
        if (c < 0 || c >= n) {
            PyErr_SetString(PyExc_ValueError, "free_along: a cell out of range");
            return NULL;
        }
        int f = k == 0 ? vfree(ff, times, c, t0) : mfree(ff, times, eres, n, prev, c, t0 + k - 1);
        if (f < 0) return NULL;
        if (!f) Py_RETURN_FALSE;
        prev = c;
    }
    ll last = prev, end = t0 + m - 1;
    /* can_end: nobody holds it forever, nobody uses it later */
    if (LI(ff, last) >= INF_ && LI(lastv, last) <= end) Py_RETURN_TRUE;
    Py_RETURN_FALSE;
}

/* count_moves(cells) -> int: Trajectory.moves, the steps of a tuple that change cell
   (sum(map(ne, c, c[1:])); ints compared by value, anything else by !=) */
static PyObject *count_moves(PyObject *self, PyObject *cells) {
    (void)self;
    if (!PyTuple_Check(cells)) {
        PyErr_SetString(PyExc_TypeError, "count_moves: cells must be a tuple");
        return NULL;
    }
    Py_ssize_t n = PyTuple_GET_SIZE(cells), m = 0;
    for (Py_ssize_t i = 1; i < n; i++) {
        PyObject *a = PyTuple_GET_ITEM(cells, i - 1), *b = PyTuple_GET_ITEM(cells, i);
        if (a == b) continue;
        if (PyLong_CheckExact(a) && PyLong_CheckExact(b)) {
            int ov_a = 0, ov_b = 0;
            long long x = PyLong_AsLongLongAndOverflow(a, &ov_a);
            long long y = PyLong_AsLongLongAndOverflow(b, &ov_b);
            if (!ov_a && !ov_b) {
                if (x != y) m++;
                continue;
            }
            PyErr_Clear();
        }
        int ne = PyObject_RichCompareBool(a, b, Py_NE);
        if (ne < 0) return NULL;
        m += ne;
    }
    return PyLong_FromSsize_t(m);
}

static PyMethodDef methods[] = {
    {"search", search, METH_VARARGS, "The safe-interval search loop of plan_path."},
    {"reserve_cells", reserve_cells, METH_VARARGS, "The per-cell loop of reserve."},
    {"new_int", py_new_int, METH_O, "The shared int object of a value (tests)."},
    {"release_cells", release_cells, METH_VARARGS, "The per-cell loop of release."},
    {"holds_allow", holds_allow, METH_VARARGS, "astar._holds_allow, compiled."},
    {"descend", descend, METH_VARARGS, "astar._static_path, compiled."},
    {"seg_search", seg_search, METH_VARARGS, "astar._seg_search, compiled."},
    {"prefix", prefix, METH_VARARGS, "keep_prefix's walk along its reference, compiled."},
    {"free_along", free_along, METH_VARARGS, "ReservationTable.free_along, compiled."},
    {"count_moves", count_moves, METH_O, "Trajectory.moves, compiled."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_sipp",
                                    "Compiled main loop of vah.planning.astar.plan_path.", -1,
                                    methods};

PyMODINIT_FUNC PyInit__sipp(void) {
    if (PyType_Ready(&CountsType) < 0 || PyType_Ready(&TimesType) < 0) return NULL;
    PyObject *m = PyModule_Create(&module);
    if (!m) return NULL;
    Py_INCREF(&CountsType);
    if (PyModule_AddObject(m, "Counts", (PyObject *)&CountsType) < 0) {
        Py_DECREF(&CountsType);
        Py_DECREF(m);
        return NULL;
    }
    Py_INCREF(&TimesType);
    if (PyModule_AddObject(m, "Times", (PyObject *)&TimesType) < 0) {
        Py_DECREF(&TimesType);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
