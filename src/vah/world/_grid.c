/* Breadth-first distance maps of vah.world.grid.Grid, compiled (optional).
 *
 * bfs_into(neighbours, n, goal, walls, out) -> None: the exact BFS distance from every
 * cell to goal in F minus walls (INF where unreached), written into out, an int32 buffer
 * of n cells that is INF everywhere (the map Grid keeps as an array('i'), which the
 * compiled search reads in place). A BFS distance is unique, so this is the map
 * Grid._bfs_python and the scipy BFS give (tested). goal must be free and not a wall.
 */
#include "_csr.h"

#define INF_ ((ll)1 << 30)

static int32_t *g_dist = NULL, *g_queue = NULL;
static ll g_bufn = 0;
static int traverse_into(int32_t *dist, int init, ll n, ll root, int at_roots, int32_t *dmax);

/* The prepared grid's moves as 4 bits per cell (1: c - w, 2: c - 1, 4: c + 1, 8: c + w)
   when every neighbour is one of those for one row width w > 1 (a row-major grid, as
   Grid numbers its cells), built once per grid: the BFS reads a byte per cell instead
   of its slice of the neighbour list. 0, or -1 when the grid is not such (the BFS then
   reads the list; no error is set). A BFS distance does not depend on the order the
   neighbours are visited in. */
static uint8_t *g_steps = NULL;
static int32_t g_step_w = 0;
static uint64_t g_steps_gen = 0; /* the CSR g_steps was built for (g_grid_gen; 0: none) */
static int g_steps_ok = 0;

static int prepare_steps(void) {
    if (g_steps_gen == g_grid_gen) return g_steps_ok ? 0 : -1;
    g_steps_gen = g_grid_gen, g_steps_ok = 0;
    int32_t w = 0;
    for (ll c = 0; c < g_n; c++)
        for (int32_t k = g_off[c]; k < g_off[c + 1]; k++) {
            int32_t d = g_adj[k] - (int32_t)c;
            if (d < 0) d = -d;
            if (d > 1) {
                if (w && d != w) return -1;
                w = d;
            } else if (d == 0) {
                return -1;
            }
        }
    if (w <= 1) return -1;
    uint8_t *m = realloc(g_steps, g_n > 0 ? (size_t)g_n : 1);
    if (!m) return -1;
    g_steps = m;
    for (ll c = 0; c < g_n; c++) {
        uint8_t b = 0;
        for (int32_t k = g_off[c]; k < g_off[c + 1]; k++) {
            int32_t d = g_adj[k] - (int32_t)c;
            if (d == -w) b |= 1;
            else if (d == -1) b |= 2;
            else if (d == 1) b |= 4;
            else if (d == w) b |= 8;
        }
        /* (a list with a move twice would be read once: BFS distances are the same) */
        m[c] = b;
    }
    g_step_w = w, g_steps_ok = 1;
    return 0;
}

/* g_dist and g_queue for n cells: 0, or -1 (no memory) */
static int ensure_buffers(ll n) {
    if (g_bufn == n) return 0;
    int32_t *d = realloc(g_dist, sizeof(int32_t) * (n > 0 ? n : 1));
    if (d) g_dist = d;
    int32_t *q = realloc(g_queue, sizeof(int32_t) * (n > 0 ? n : 1));
    if (q) g_queue = q;
    if (!d || !q) {
        g_bufn = 0;
        PyErr_NoMemory();
        return -1;
    }
    g_bufn = n;
    return 0;
}

/* The BFS from root into g_dist (INF where unreached) over the grid prepared by
   prepare_grid / prepare_walls; its largest distance in *dmax. at_roots: no edge into a
   wall (root expanded even if a wall); else no edge out of one (a wall gets its
   distance but is never expanded, nor is a walled root). -1: out of memory. */
static int traverse(ll n, ll root, int at_roots, int32_t *dmax) {
    if (ensure_buffers(n) < 0) return -1;
    return traverse_into(g_dist, 1, n, root, at_roots, dmax);
}

/* traverse into dist (n cells; with init 0 the caller has set every one to INF) */
static int traverse_into(int32_t *dist, int init, ll n, ll root, int at_roots, int32_t *dmax) {
    if (ensure_buffers(n) < 0) return -1; /* (the queue) */
    int32_t *q = g_queue, top = 0;
    if (init)
        for (ll c = 0; c < n; c++) dist[c] = (int32_t)INF_;
    ll head = 0, tail = 0;
    dist[root] = 0;
    if (at_roots || !g_wall[root]) q[tail++] = (int32_t)root;
#define VISIT(x)                                                                   \
    do {                                                                           \
        int32_t x_ = (x);                                                          \
        if (dist[x_] == (int32_t)INF_) {                                           \
            if (g_wall[x_]) {                                                      \
                if (!at_roots) dist[x_] = top = dn; /* entered, never left */      \
            } else {                                                               \
                dist[x_] = top = dn;                                               \
                q[tail++] = x_;                                                    \
            }                                                                      \
        }                                                                          \
    } while (0)
    if (prepare_steps() == 0) { /* a row-major grid: each cell's moves as 4 bits, no list */
        const int32_t w = g_step_w;
        const uint8_t *m = g_steps;
        while (head < tail) {
            int32_t c = q[head++], dn = dist[c] + 1;
            uint8_t b = m[c];
            if (b & 1) VISIT(c - w);
            if (b & 2) VISIT(c - 1);
            if (b & 4) VISIT(c + 1);
            if (b & 8) VISIT(c + w);
        }
    } else {
        while (head < tail) {
            int32_t c = q[head++], dn = dist[c] + 1;
            for (int32_t k = g_off[c]; k < g_off[c + 1]; k++) VISIT(g_adj[k]);
        }
    }
#undef VISIT
    *dmax = top;
    return 0;
}

/* bfs_into(neighbours, n, goal, walls, out) -> None: the BFS map written into out, a
   writable int32 buffer of n cells that is INF everywhere (Grid._bfs passes a copy of
   an INF map: one pass over the cells, where returning bytes took three). */
static PyObject *bfs_into(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *walls, *out;
    ll n, goal;
    if (!PyArg_ParseTuple(args, "OLLOO", &nbr, &n, &goal, &walls, &out)) return NULL;
    if (goal < 0 || goal >= n) {
        PyErr_SetString(PyExc_ValueError, "bfs_into: goal out of range");
        return NULL;
    }
    if (prepare_grid(nbr, n) < 0 || prepare_walls(walls) < 0) return NULL;
    Py_buffer view;
    if (map_view(out, &view, n, 1, "bfs_into: out") < 0) return NULL;
    int32_t dmax;
    int r = traverse_into((int32_t *)view.buf, 0, n, goal, 1, &dmax); /* the goal is no wall */
    PyBuffer_Release(&view);
    if (r < 0) return NULL;
    Py_RETURN_NONE;
}

/* ---- repair: a cached map made exact for other walls (Grid._derive) ---- */

/* Marks by generation stamps (no clearing per call): cell c is in set k of this call
   when g_mk[k][c] == g_gen. 0: old | new walls, 1: new walls, 2: lost, 3: done. */
static uint32_t *g_mk[4] = {NULL, NULL, NULL, NULL};
static uint32_t g_gen = 0;
static ll g_mkn = 0;

#define IN(k, c) (g_mk[k][c] == g_gen)
#define PUT(k, c) (g_mk[k][c] = g_gen)

/* (d << 32) | cell on the shared heap (`_csr.h`): least d first, then least cell */
static int hpush(ll d, ll c) { return heap_push(((uint64_t)d << 32) | (uint64_t)c); }

static uint64_t hpop(void) { return heap_pop(); }

/* the map being repaired: n int32, read and written in place */
static int32_t *g_d = NULL;
#define D(c) (g_d[(c)])
#define SETD(c, v) (g_d[(c)] = (v))

/* the cells of a set, or of its cells as int32 bytes (Grid._cells32), as a list of
   ids (NULL on error) and, with k >= 0, their marks */
static ll *cells_of(PyObject *set, int k, Py_ssize_t *len, ll n) {
    if (PyBytes_CheckExact(set)) {
        Py_ssize_t sz = PyBytes_GET_SIZE(set) / 4, m = 0;
        const int32_t *a = (const int32_t *)PyBytes_AS_STRING(set);
        ll *out = malloc(sizeof(ll) * (sz + 1));
        if (!out) {
            PyErr_NoMemory();
            return NULL;
        }
        for (Py_ssize_t q = 0; q < sz; q++) {
            ll v = a[q];
            if (v >= 0 && v < n) {
                out[m++] = v;
                if (k >= 0) PUT(k, v);
            }
        }
        *len = m;
        return out;
    }
    Py_ssize_t sz = PyObject_Size(set);
    if (sz < 0) return NULL;
    ll *out = malloc(sizeof(ll) * (sz + 1));
    if (!out) {
        PyErr_NoMemory();
        return NULL;
    }
    PyObject *it = PyObject_GetIter(set), *x;
    Py_ssize_t m = 0;
    if (!it) {
        free(out);
        return NULL;
    }
    while ((x = PyIter_Next(it)) != NULL) {
        ll v = PyLong_AsLongLong(x);
        Py_DECREF(x);
        if (v >= 0 && v < n && m < sz) {
            out[m++] = v;
            if (k >= 0) PUT(k, v);
        }
    }
    Py_DECREF(it);
    if (PyErr_Occurred()) {
        free(out);
        return NULL;
    }
    *len = m;
    return out;
}

/* settle each cell of cells that is no wall (mark k) from its best open neighbour
   and push it for the wave */
static int settle(const ll *cells, Py_ssize_t m, int k) {
    for (Py_ssize_t q = 0; q < m; q++) {
        ll c = cells[q];
        if (IN(k, c)) continue;
        int32_t best = (int32_t)INF_;
        for (int32_t e = g_off[c]; e < g_off[c + 1]; e++) {
            int32_t p = g_adj[e], dp = D(p);
            if (dp < best && !IN(k, p)) best = dp;
        }
        if (best < (int32_t)INF_) {
            SETD(c, best + 1);
            if (hpush(best + 1, c) < 0) return -1;
        }
    }
    return 0;
}

/* unit-step Dijkstra from the heap's tentative distances, never into walls (mark k) */
static ll g_budget = 0; /* cell updates left to this repair (< 0: give up) */

static int wave(int k) {
    while (g_hlen && g_budget >= 0) {
        uint64_t x = hpop();
        int32_t dc = (int32_t)(x >> 32), c = (int32_t)(x & 0xffffffffu);
        if (dc > D(c)) continue;
        for (int32_t e = g_off[c]; e < g_off[c + 1]; e++) {
            int32_t m = g_adj[e];
            if (dc + 1 < D(m) && !IN(k, m)) {
                SETD(m, dc + 1);
                if (--g_budget < 0) return 0;
                if (hpush(dc + 1, m) < 0) return -1;
            }
        }
    }
    return 0;
}

/* repair(neighbours, n, map, goal, old_walls, new_walls, budget) -> bool: map (n int32,
   writable: the exact map of goal with old_walls) made exact for new_walls in place, as
   Grid._derive does in Python (_add_walls, then _free_cells); False once it has made
   more than budget cell updates (a BFS is then cheaper; map is then half repaired: the
   caller repairs a copy and drops it). goal must be open in both. */
static PyObject *repair(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *buf, *w_old, *w_new;
    ll n, goal;
    if (!PyArg_ParseTuple(args, "OLOLOOL", &nbr, &n, &buf, &goal, &w_old, &w_new, &g_budget))
        return NULL;
    if (goal < 0 || goal >= n) {
        PyErr_SetString(PyExc_ValueError, "repair: goal out of range");
        return NULL;
    }
    Py_buffer view;
    if (map_view(buf, &view, n, 1, "repair: the map") < 0) return NULL;
    if (prepare_grid(nbr, n) < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    if (g_mkn != n) {
        for (int k = 0; k < 4; k++) {
            free(g_mk[k]);
            g_mk[k] = calloc(n > 0 ? n : 1, sizeof(uint32_t));
            if (!g_mk[k]) {
                g_mkn = 0;
                PyBuffer_Release(&view);
                return PyErr_NoMemory();
            }
        }
        g_mkn = n, g_gen = 0;
    }
    if (++g_gen == 0) {
        for (int k = 0; k < 4; k++) memset(g_mk[k], 0, sizeof(uint32_t) * (size_t)n);
        g_gen = 1;
    }
    ll *olds = NULL, *news = NULL, *lost = NULL;
    Py_ssize_t no = 0, nn = 0, nl = 0, cap_l = 0;
    g_d = (int32_t *)view.buf;
    /* mark 0: old | new walls; mark 1: new walls; mark 3 holds the old walls for now */
    if (!(olds = cells_of(w_old, 3, &no, n)) || !(news = cells_of(w_new, 1, &nn, n))) goto fail;
    for (Py_ssize_t q = 0; q < no; q++) PUT(0, olds[q]);
    for (Py_ssize_t q = 0; q < nn; q++) PUT(0, news[q]);
    g_hlen = 0;
    /* added walls (new, not old): distances only grow; find the cells that lose theirs
       in order of their old distance, then settle them from intact neighbours */
    for (Py_ssize_t q = 0; q < nn; q++) {
        ll a = news[q];
        if (IN(3, a)) continue;
        int32_t da = D(a);
        if (da >= (int32_t)INF_ || IN(2, a)) continue;
        PUT(2, a);
        if (nl == cap_l) {
            cap_l = cap_l ? cap_l * 2 : 1024;
            ll *x = realloc(lost, sizeof(ll) * cap_l);
            if (!x) goto nomem;
            lost = x;
        }
        lost[nl++] = a;
        for (int32_t e = g_off[a]; e < g_off[a + 1]; e++)
            if (D(g_adj[e]) == da + 1 && hpush(da + 1, g_adj[e]) < 0) goto nomem;
    }
    /* the old walls' marks (3) end here: mark 3 is "done" from now on */
    Py_ssize_t freed = 0;
    for (Py_ssize_t q = 0; q < no; q++) {
        g_mk[3][olds[q]] = g_gen - 1; /* (any value but g_gen) */
        if (!IN(1, olds[q])) olds[freed++] = olds[q];
    }
    if (nl) {
        while (g_hlen) {
            uint64_t x = hpop();
            int32_t dm = (int32_t)(x >> 32), m = (int32_t)(x & 0xffffffffu);
            if (IN(3, m) || IN(2, m)) continue;
            PUT(3, m);
            int kept = 0;
            for (int32_t e = g_off[m]; e < g_off[m + 1]; e++) {
                int32_t p = g_adj[e];
                if (D(p) == dm - 1 && !IN(2, p)) {
                    kept = 1;
                    break;
                }
            }
            if (kept) continue;
            PUT(2, m);
            if (--g_budget < 0) break;
            if (nl == cap_l) {
                cap_l = cap_l ? cap_l * 2 : 1024;
                ll *y = realloc(lost, sizeof(ll) * cap_l);
                if (!y) goto nomem;
                lost = y;
            }
            lost[nl++] = m;
            for (int32_t e = g_off[m]; e < g_off[m + 1]; e++)
                if (D(g_adj[e]) == dm + 1 && hpush(dm + 1, g_adj[e]) < 0) goto nomem;
        }
        if (g_budget >= 0) {
            for (Py_ssize_t q = 0; q < nl; q++) SETD(lost[q], (int32_t)INF_);
            if (settle(lost, nl, 0) < 0 || wave(0) < 0) goto nomem;
        }
    }
    if (freed && g_budget >= 0) { /* then free what the new walls lack: distances only shrink */
        g_hlen = 0;
        if (settle(olds, freed, 1) < 0 || wave(1) < 0) goto nomem;
    }
    if (PyErr_Occurred()) goto fail;
    free(olds), free(news), free(lost);
    g_d = NULL;
    PyBuffer_Release(&view);
    return PyBool_FromLong(g_budget >= 0);
nomem:
    PyErr_NoMemory();
fail:
    free(olds), free(news), free(lost);
    g_d = NULL;
    PyBuffer_Release(&view);
    return NULL;
}

/* point(neighbours, n, a, b, walls, d0) -> int: the length of a shortest path a -> b
   in F minus walls (INF if none), by A* guided by d0, the wall-free map of b (an int32
   buffer: exact without walls, hence consistent); Grid.distance's search. a and b
   must be open. First the walk down d0 (the first open neighbour one step nearer,
   each step): when it reaches b, d0[a] is the length and no search is needed. */
static uint32_t *g_gs_stamp = NULL, g_gs_gen = 0;
static int32_t *g_gs = NULL;
static ll g_gsn = 0;

static PyObject *point(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *walls, *buf;
    ll n, a, b;
    if (!PyArg_ParseTuple(args, "OLLLOO", &nbr, &n, &a, &b, &walls, &buf)) return NULL;
    if (a < 0 || a >= n || b < 0 || b >= n) {
        PyErr_SetString(PyExc_ValueError, "point: cell out of range");
        return NULL;
    }
    if (prepare_grid(nbr, n) < 0 || prepare_walls(walls) < 0) return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(buf, &view, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (view.itemsize != 4 || view.len != 4 * n) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_TypeError, "point: d0 must be n int32");
        return NULL;
    }
    const int32_t *d0 = (const int32_t *)view.buf;
    if (d0[a] < (int32_t)INF_) {
        ll c = a;
        for (ll steps = 0; c != b && steps < n; steps++) {
            const int32_t dc = d0[c] - 1;
            ll next = -1;
            for (int32_t e = g_off[c]; e < g_off[c + 1]; e++) {
                const int32_t x = g_adj[e];
                if (d0[x] == dc && !g_wall[x]) {
                    next = x;
                    break;
                }
            }
            if (next < 0) break;
            c = next;
        }
        if (c == b) {
            PyBuffer_Release(&view);
            return PyLong_FromLongLong(d0[a]);
        }
    }
    if (g_gsn != n) {
        free(g_gs_stamp), free(g_gs);
        g_gs_stamp = calloc(n > 0 ? n : 1, sizeof(uint32_t));
        g_gs = malloc(sizeof(int32_t) * (n > 0 ? n : 1));
        if (!g_gs_stamp || !g_gs) {
            g_gsn = 0;
            PyBuffer_Release(&view);
            return PyErr_NoMemory();
        }
        g_gsn = n, g_gs_gen = 0;
    }
    if (++g_gs_gen == 0) {
        memset(g_gs_stamp, 0, sizeof(uint32_t) * (size_t)n);
        g_gs_gen = 1;
    }
    /* heap key: (f << 32) | (INF - g) << 0 ... packed as f, then deeper first, then cell */
    g_hlen = 0;
    ll out = INF_;
#define GS(x) (g_gs_stamp[x] == g_gs_gen ? g_gs[x] : (int32_t)INF_)
    g_gs_stamp[a] = g_gs_gen, g_gs[a] = 0;
    if (hpush(d0[a], a) < 0) goto nomem;
    while (g_hlen) {
        uint64_t top = hpop();
        int32_t f = (int32_t)(top >> 32), x = (int32_t)(top & 0xffffffffu);
        if (x == b) {
            out = f;
            break;
        }
        int32_t gx = GS(x);
        if (f > gx + d0[x]) continue; /* a stale entry */
        int32_t gn = gx + 1;
        for (int32_t e = g_off[x]; e < g_off[x + 1]; e++) {
            int32_t y = g_adj[e];
            if (g_wall[y] || GS(y) <= gn || d0[y] >= (int32_t)INF_) continue;
            g_gs_stamp[y] = g_gs_gen, g_gs[y] = gn;
            if (hpush(gn + d0[y], y) < 0) goto nomem;
        }
    }
#undef GS
    PyBuffer_Release(&view);
    return PyLong_FromLongLong(out);
nomem:
    PyBuffer_Release(&view);
    return PyErr_NoMemory();
}

/* bfs_at(neighbours, n, root, walls, at_roots, cols) -> bytes: the BFS distances from
   root read at cols (an int32 buffer), as int64 (INF where unreached): Grid's
   distance_rows on a large grid. at_roots: no edge into a wall (a walled root still
   leaves); else no edge out of one (a wall is entered last, a walled root never left). */
static PyObject *bfs_at(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *nbr, *walls, *cols;
    ll n, root;
    int at_roots;
    if (!PyArg_ParseTuple(args, "OLLOpO", &nbr, &n, &root, &walls, &at_roots, &cols)) return NULL;
    if (root < 0 || root >= n) {
        PyErr_SetString(PyExc_ValueError, "bfs_at: root out of range");
        return NULL;
    }
    if (prepare_grid(nbr, n) < 0 || prepare_walls(walls) < 0) return NULL;
    Py_buffer view;
    if (PyObject_GetBuffer(cols, &view, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (view.itemsize != 4) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_TypeError, "bfs_at: cols must be int32");
        return NULL;
    }
    int32_t dmax;
    if (traverse(n, root, at_roots, &dmax) < 0) {
        PyBuffer_Release(&view);
        return NULL;
    }
    const int32_t *dist = g_dist;
    Py_ssize_t m = view.len / 4;
    PyObject *out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)sizeof(int64_t) * m);
    if (out) {
        int64_t *o = (int64_t *)PyBytes_AS_STRING(out);
        const int32_t *cs = (const int32_t *)view.buf;
        for (Py_ssize_t k = 0; k < m; k++)
            o[k] = (cs[k] >= 0 && cs[k] < n) ? (int64_t)dist[cs[k]] : (int64_t)INF_;
    }
    PyBuffer_Release(&view);
    return out;
}

/* label(free, h, w) -> (bytes, k): the 4-connected components of the h x w cells whose
   byte in free is nonzero, as h * w int32 labels 1..k numbered in raster order of each
   component's first cell (0 off free): scipy.ndimage.label's answer (morph.label; tested
   against it). A flood fill from each unlabelled free cell, in raster order. */
static PyObject *label(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer view;
    ll h, w;
    if (!PyArg_ParseTuple(args, "y*LL", &view, &h, &w)) return NULL;
    if (h < 0 || w < 0 || view.len != h * w) {
        PyBuffer_Release(&view);
        PyErr_SetString(PyExc_ValueError, "label: free must have h * w bytes");
        return NULL;
    }
    ll n = h * w;
    const unsigned char *free_ = (const unsigned char *)view.buf;
    PyObject *out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)sizeof(int32_t) * (n > 0 ? n : 0));
    int32_t *q = out ? malloc(sizeof(int32_t) * (n > 0 ? n : 1)) : NULL;
    if (!out || !q) {
        Py_XDECREF(out);
        PyBuffer_Release(&view);
        return PyErr_NoMemory();
    }
    int32_t *lab = (int32_t *)PyBytes_AS_STRING(out), k = 0;
    memset(lab, 0, sizeof(int32_t) * n);
    for (ll s = 0; s < n; s++) {
        if (!free_[s] || lab[s]) continue;
        ll head = 0, tail = 0;
        lab[s] = ++k;
        q[tail++] = (int32_t)s;
        while (head < tail) {
            int32_t c = q[head++];
            ll y = c / w, x = c % w;
            int32_t nb[4];
            int m = 0;
            if (x > 0) nb[m++] = c - 1;
            if (x + 1 < w) nb[m++] = c + 1;
            if (y > 0) nb[m++] = c - (int32_t)w;
            if (y + 1 < h) nb[m++] = c + (int32_t)w;
            for (int j = 0; j < m; j++)
                if (free_[nb[j]] && !lab[nb[j]]) lab[nb[j]] = k, q[tail++] = nb[j];
        }
    }
    free(q);
    PyBuffer_Release(&view);
    return Py_BuildValue("(Ni)", out, (int)k);
}

static int cmp_i32(const void *a, const void *b) {
    int32_t x = *(const int32_t *)a, y = *(const int32_t *)b;
    return (x > y) - (x < y);
}

/* sort m int32 in place (ascending, every copy kept): through a bitmap of [0, max] when they are cell ids
   dense enough for one (a fleet's walls: hundreds of the grid's tens of thousands of
   cells; the bitmap's words cost less than qsort's compares), else qsort */
static void sort_cells(int32_t *a, Py_ssize_t m) {
    if (m < 2) return;
    int32_t lo = a[0], hi = a[0];
    for (Py_ssize_t k = 1; k < m; k++) {
        if (a[k] < lo) lo = a[k];
        if (a[k] > hi) hi = a[k];
    }
    size_t words = ((size_t)hi >> 6) + 1;
    uint64_t *bits = lo >= 0 && words <= (size_t)m * 16 ? calloc(words, sizeof(uint64_t)) : NULL;
    if (!bits) {
        qsort(a, (size_t)m, sizeof(int32_t), cmp_i32);
        return;
    }
    for (Py_ssize_t k = 0; k < m; k++) bits[a[k] >> 6] |= (uint64_t)1 << (a[k] & 63);
    Py_ssize_t j = 0;
    for (size_t w = 0; w < words; w++) j += __builtin_popcountll(bits[w]);
    if (j != m) { /* (a value twice: not a set's; qsort keeps every copy) */
        free(bits);
        qsort(a, (size_t)m, sizeof(int32_t), cmp_i32);
        return;
    }
    j = 0;
    for (size_t w = 0; w < words; w++)
        for (uint64_t b = bits[w]; b; b &= b - 1) a[j++] = (int32_t)((w << 6) | (size_t)__builtin_ctzll(b));
    free(bits);
}

/* cells32(set) -> bytes: the set's ints (cell ids in int32) sorted, as int32 bytes
   (Grid._cells32: what repair and differ read instead of iterating the set) */
static PyObject *cells32(PyObject *self, PyObject *set) {
    (void)self;
    Py_ssize_t sz = PyObject_Size(set);
    if (sz < 0) return NULL;
    PyObject *out = PyBytes_FromStringAndSize(NULL, (Py_ssize_t)sizeof(int32_t) * sz);
    if (!out) return NULL;
    int32_t *a = (int32_t *)PyBytes_AS_STRING(out);
    PyObject *it = PyObject_GetIter(set), *x;
    if (!it) {
        Py_DECREF(out);
        return NULL;
    }
    Py_ssize_t m = 0;
    while ((x = PyIter_Next(it)) != NULL) {
        ll v = PyLong_AsLongLong(x);
        Py_DECREF(x);
        if (m < sz && v >= INT32_MIN && v <= INT32_MAX) a[m++] = (int32_t)v;
        else if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "cells32: a cell id out of range");
        if (PyErr_Occurred()) break;
    }
    Py_DECREF(it);
    if (PyErr_Occurred() || m != sz) {
        if (!PyErr_Occurred()) PyErr_SetString(PyExc_RuntimeError, "cells32: the set changed size");
        Py_DECREF(out);
        return NULL;
    }
    sort_cells(a, m);
    return out;
}

/* differ(a, b, bound) -> int: |a ^ b| for two sets, or for two sets' cells as sorted
   int32 bytes (cells32: one merge), if it is below bound, else bound (Grid._derive's
   choice of a cached map to repair: no new set, stopped once the bound is reached). */
static PyObject *differ(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *a, *b;
    Py_ssize_t bound;
    if (!PyArg_ParseTuple(args, "OOn", &a, &b, &bound)) return NULL;
    if (PyBytes_CheckExact(a) && PyBytes_CheckExact(b)) {
        /* two sets' cells as sorted int32 bytes (Grid._cells32): one merge */
        const int32_t *x = (const int32_t *)PyBytes_AS_STRING(a);
        const int32_t *y = (const int32_t *)PyBytes_AS_STRING(b);
        Py_ssize_t nx = PyBytes_GET_SIZE(a) / 4, ny = PyBytes_GET_SIZE(b) / 4, i = 0, j = 0;
        Py_ssize_t d = nx > ny ? nx - ny : ny - nx;
        if (d >= bound) return PyLong_FromSsize_t(bound);
        d = 0;
        while (i < nx && j < ny) {
            if (x[i] == y[j]) i++, j++;
            else {
                if (x[i] < y[j]) i++;
                else j++;
                if (++d >= bound) return PyLong_FromSsize_t(bound);
            }
        }
        d += (nx - i) + (ny - j);
        return PyLong_FromSsize_t(d < bound ? d : bound);
    }
    if (!PyAnySet_Check(a) || !PyAnySet_Check(b)) {
        PyErr_SetString(PyExc_TypeError, "differ: a and b must be sets");
        return NULL;
    }
    Py_ssize_t na = PySet_GET_SIZE(a), nb = PySet_GET_SIZE(b);
    if (na > nb) {
        PyObject *x = a;
        a = b, b = x;
        Py_ssize_t y = na;
        na = nb, nb = y;
    }
    /* |a ^ b| = na + nb - 2 |a & b| = nb - na + 2 * (cells of a not in b) */
    Py_ssize_t d = nb - na;
    if (d >= bound) return PyLong_FromSsize_t(bound);
#if PY_VERSION_HEX < 0x030D0000 /* _PySet_NextEntry: public until 3.12 (no iterator) */
    Py_ssize_t pos = 0;
    PyObject *x;
    Py_hash_t h;
    while (_PySet_NextEntry(a, &pos, &x, &h)) { /* x borrowed */
        int in = PySet_Contains(b, x);
        if (in < 0) return NULL;
        if (!in && (d += 2) >= bound) {
            d = bound;
            break;
        }
    }
#else
    PyObject *it = PyObject_GetIter(a), *x;
    if (!it) return NULL;
    while ((x = PyIter_Next(it))) {
        int in = PySet_Contains(b, x);
        Py_DECREF(x);
        if (in < 0) {
            Py_DECREF(it);
            return NULL;
        }
        if (!in && (d += 2) >= bound) {
            d = bound;
            break;
        }
    }
    Py_DECREF(it);
    if (PyErr_Occurred()) return NULL;
#endif
    return PyLong_FromSsize_t(d);
}

static PyMethodDef methods[] = {
    {"bfs_into", bfs_into, METH_VARARGS, "Exact BFS distances to goal in F minus walls, in place."},
    {"repair", repair, METH_VARARGS, "A cached map made exact for other walls, in place."},
    {"point", point, METH_VARARGS, "A shortest path's length by A* on a wall-free map."},
    {"bfs_at", bfs_at, METH_VARARGS, "BFS distances from a root, read at cols."},
    {"differ", differ, METH_VARARGS, "|a ^ b| of two sets, or bound if not below it."},
    {"cells32", cells32, METH_O, "A set's ints sorted, as int32 bytes."},
    {"label", label, METH_VARARGS, "4-connected component labels in raster order."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_grid", "Compiled BFS maps of vah.world.grid.", -1, methods,
    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__grid(void) { return PyModule_Create(&module); }
