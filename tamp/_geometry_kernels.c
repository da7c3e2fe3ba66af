/* Compiled versions of the planner's hottest geometry kernels, bit for bit the arithmetic of
 * their Python versions (tamp/geometry.py: polygon_contains, grid_polygon_unions;
 * tamp/footprint_distance.py: polygons_closer_than; tamp/corridor_span.py: corridor_span and corridor_masks; the
 * shadow and reveal counts), which stay the reference and the fallback.
 *
 * The same IEEE double operations in the same order give the same bits: the build turns off
 * floating-point contraction (no fused multiply-add), and every length that Python takes with
 * math.hypot is computed by the caller and passed in, since C's hypot may round otherwise.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* A read-only (or writable) C-contiguous buffer of `itemsize`-byte items, or NULL with an error. */
static int get_buffer(PyObject *obj, Py_buffer *view, Py_ssize_t itemsize, int writable, const char *name) {
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) return -1;
    if (view->itemsize != itemsize) {
        PyErr_Format(PyExc_TypeError, "%s: items of %zd bytes expected, got %zd", name, itemsize, view->itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* The buffers a kernel holds, released together on every way out. */
#define MAX_BUFFERS 8
typedef struct {
    Py_buffer views[MAX_BUFFERS];
    int n;
} Buffers;

/* get_buffer into the next view of `held`: the view, or NULL with an error. */
static Py_buffer *take(Buffers *held, PyObject *obj, Py_ssize_t itemsize, int writable, const char *name) {
    if (held->n == MAX_BUFFERS) {
        PyErr_SetString(PyExc_RuntimeError, "too many buffers");
        return NULL;
    }
    if (get_buffer(obj, &held->views[held->n], itemsize, writable, name) < 0) return NULL;
    return &held->views[held->n++];
}

static void release(Buffers *held) {
    while (held->n > 0) PyBuffer_Release(&held->views[--held->n]);
}

static PyObject *math_hypot; /* math.hypot: edge lengths exactly as the Python kernel takes them */

#define MAX_VERTS 64 /* the most vertices of a polygon the kernels take */

/* polygon_unions(points, polys, groups, threshold, out)
 *
 * points: N x 2 float64; polys: a list of convex counter-clockwise polygons, each a C-contiguous
 * n x 2 float64 array; groups: a list of sequences of polygon indices; out: G x N uint8.
 * out[g][n] = 1 when point n lies inside some polygon of group g: for every edge a -> b, with
 * e = b - a, the signed distance to its left (ex (y - ay) - ey (x - ax)) / |e| >= threshold,
 * |e| from math.hypot.
 */
typedef struct {
    double ax, ay, ex, ey, length;
} Edge;

static PyObject *polygon_unions(PyObject *self, PyObject *args) {
    PyObject *o_points, *o_polys, *o_groups, *o_out;
    double threshold;
    if (!PyArg_ParseTuple(args, "OO!O!dO", &o_points, &PyList_Type, &o_polys, &PyList_Type, &o_groups, &threshold,
                          &o_out))
        return NULL;
    const Py_ssize_t n_polys = PyList_GET_SIZE(o_polys), n_groups = PyList_GET_SIZE(o_groups);
    Py_ssize_t n_edges = 0, *starts = NULL, *members = NULL, *mstarts = NULL, n_members = 0;
    Edge *edges = NULL;
    Buffers held = {.n = 0};
    PyObject *result = NULL;
    Py_buffer *b_points = take(&held, o_points, 8, 0, "points");
    if (!b_points) return NULL;
    Py_buffer *b_out = take(&held, o_out, 1, 1, "out");
    if (!b_out) goto done;
    starts = PyMem_Malloc((n_polys + 1) * sizeof(Py_ssize_t));
    edges = PyMem_Malloc((n_polys * MAX_VERTS + 1) * sizeof(Edge));
    mstarts = PyMem_Malloc((n_groups + 1) * sizeof(Py_ssize_t));
    if (!starts || !edges || !mstarts) {
        PyErr_NoMemory();
        goto done;
    }
    starts[0] = 0;
    for (Py_ssize_t k = 0; k < n_polys; k++) {
        Py_buffer b_poly;
        if (get_buffer(PyList_GET_ITEM(o_polys, k), &b_poly, 8, 0, "polygon") < 0) goto done;
        const double *v = (const double *)b_poly.buf;
        const Py_ssize_t n = b_poly.len / 16;
        if (n < 1 || n > MAX_VERTS || b_poly.len != n * 16) {
            PyBuffer_Release(&b_poly);
            PyErr_Format(PyExc_ValueError, "polygon_unions: a polygon of 1 to %d (x, y) vertices expected", MAX_VERTS);
            goto done;
        }
        for (Py_ssize_t i = 0; i < n; i++) {
            const Py_ssize_t j = (i + 1) % n;
            Edge *e = &edges[n_edges + i];
            e->ax = v[2 * i];
            e->ay = v[2 * i + 1];
            e->ex = v[2 * j] - e->ax;
            e->ey = v[2 * j + 1] - e->ay;
            PyObject *h = PyObject_CallFunction(math_hypot, "dd", e->ex, e->ey);
            e->length = h ? PyFloat_AsDouble(h) : -1.0;
            Py_XDECREF(h);
            if (PyErr_Occurred()) {
                PyBuffer_Release(&b_poly);
                goto done;
            }
        }
        PyBuffer_Release(&b_poly);
        n_edges += n;
        starts[k + 1] = n_edges;
    }
    mstarts[0] = 0;
    for (Py_ssize_t g = 0; g < n_groups; g++) {
        Py_ssize_t size = PyObject_Length(PyList_GET_ITEM(o_groups, g));
        if (size < 0) goto done;
        n_members += size;
        mstarts[g + 1] = n_members;
    }
    members = PyMem_Malloc((n_members + 1) * sizeof(Py_ssize_t));
    if (!members) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t g = 0; g < n_groups; g++) {
        PyObject *fast = PySequence_Fast(PyList_GET_ITEM(o_groups, g), "a group must be a sequence of indices");
        if (!fast) goto done;
        for (Py_ssize_t m = 0; m < PySequence_Fast_GET_SIZE(fast); m++) {
            const Py_ssize_t k = PyNumber_AsSsize_t(PySequence_Fast_GET_ITEM(fast, m), PyExc_IndexError);
            if (k == -1 && PyErr_Occurred()) {
                Py_DECREF(fast);
                goto done;
            }
            if (k < 0 || k >= n_polys) {
                Py_DECREF(fast);
                PyErr_SetString(PyExc_IndexError, "polygon_unions: a group names no polygon");
                goto done;
            }
            members[mstarts[g] + m] = k;
        }
        Py_DECREF(fast);
    }
    const Py_ssize_t n = b_points->len / 16;
    if (b_out->len != n_groups * n) {
        PyErr_SetString(PyExc_ValueError, "polygon_unions: out must be groups x points");
        goto done;
    }
    {
        const double *pts = (const double *)b_points->buf;
        unsigned char *out = (unsigned char *)b_out->buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t g = 0; g < n_groups; g++) {
            unsigned char *row = out + g * n;
            for (Py_ssize_t p = 0; p < n; p++) {
                const double x = pts[2 * p], y = pts[2 * p + 1];
                unsigned char in_any = 0;
                for (Py_ssize_t m = mstarts[g]; m < mstarts[g + 1] && !in_any; m++) {
                    const Py_ssize_t k = members[m];
                    unsigned char in_all = 1;
                    for (Py_ssize_t v = starts[k]; v < starts[k + 1] && in_all; v++) {
                        const Edge *e = &edges[v];
                        const double d = (e->ex * (y - e->ay) - e->ey * (x - e->ax)) / e->length;
                        in_all = d >= threshold;
                    }
                    in_any = in_all;
                }
                row[p] = in_any;
            }
        }
        Py_END_ALLOW_THREADS
    }
    result = Py_None;
    Py_INCREF(result);
done:
    PyMem_Free(members);
    PyMem_Free(mstarts);
    PyMem_Free(edges);
    PyMem_Free(starts);
    release(&held);
    return result;
}

/* A sequence of (x, y) pairs into xs, ys; the count, or -1 with an error. */
static Py_ssize_t read_vertices(PyObject *seq, double *xs, double *ys) {
    PyObject *fast = PySequence_Fast(seq, "vertices must be a sequence of (x, y)");
    if (fast == NULL) return -1;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(fast);
    if (n < 1 || n > MAX_VERTS) {
        Py_DECREF(fast);
        PyErr_Format(PyExc_ValueError, "between 1 and %d vertices expected, got %zd", MAX_VERTS, n);
        return -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *pt = PySequence_Fast(PySequence_Fast_GET_ITEM(fast, i), "a vertex must be (x, y)");
        if (pt == NULL || PySequence_Fast_GET_SIZE(pt) != 2) {
            Py_XDECREF(pt);
            Py_DECREF(fast);
            if (!PyErr_Occurred()) PyErr_SetString(PyExc_ValueError, "a vertex must be (x, y)");
            return -1;
        }
        xs[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(pt, 0));
        ys[i] = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(pt, 1));
        Py_DECREF(pt);
        if (PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return n;
}

/* Python's min and max of two floats: the first unless the second is strictly beyond it. */
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_max(double a, double b) { return b > a ? b : a; }

/* footprint_distance._polygons_intersect: no edge normal of either polygon separates them. */
static int polygons_intersect(const double *ax, const double *ay, Py_ssize_t na, const double *bx, const double *by,
                              Py_ssize_t nb) {
    for (int side = 0; side < 2; side++) {
        const double *px = side ? bx : ax, *py = side ? by : ay;
        const Py_ssize_t n = side ? nb : na;
        for (Py_ssize_t i = 0; i < n; i++) {
            const Py_ssize_t j = (i + 1) % n;
            const double ex = px[j] - px[i], ey = py[j] - py[i];
            double a_lo = 0, a_hi = 0, b_lo = 0, b_hi = 0;
            for (Py_ssize_t k = 0; k < na; k++) {
                const double s = -ey * ax[k] + ex * ay[k];
                a_lo = k ? py_min(a_lo, s) : s;
                a_hi = k ? py_max(a_hi, s) : s;
            }
            for (Py_ssize_t k = 0; k < nb; k++) {
                const double s = -ey * bx[k] + ex * by[k];
                b_lo = k ? py_min(b_lo, s) : s;
                b_hi = k ? py_max(b_hi, s) : s;
            }
            if (a_hi < b_lo || b_hi < a_lo) return 0;
        }
    }
    return 1;
}

/* footprint_distance._vertex_closer_than: some point within the gap of an edge of the polygon. */
static int vertex_closer_than(const double *qx, const double *qy, Py_ssize_t nq, const double *px, const double *py,
                              Py_ssize_t n, double gap) {
    if (gap <= 0.0) return 0;
    const double bound = gap * gap * (1.0 + 1e-9);
    const double reach = gap * (1.0 + 1e-6);
    for (Py_ssize_t i = 0; i < n; i++) {
        const double ax = px[i], ay = py[i], bx = px[(i + 1) % n], by = py[(i + 1) % n];
        double x_lo, x_hi, y_lo, y_hi;
        if (ax < bx) {
            x_lo = ax - reach;
            x_hi = bx + reach;
        } else {
            x_lo = bx - reach;
            x_hi = ax + reach;
        }
        if (ay < by) {
            y_lo = ay - reach;
            y_hi = by + reach;
        } else {
            y_lo = by - reach;
            y_hi = ay + reach;
        }
        const double abx = bx - ax, aby = by - ay;
        const double denom = abx * abx + aby * aby;
        for (Py_ssize_t k = 0; k < nq; k++) {
            const double x = qx[k], y = qy[k];
            if (x < x_lo || x > x_hi || y < y_lo || y > y_hi) continue;
            const double t = denom == 0 ? 0.0 : py_min(1.0, py_max(0.0, ((x - ax) * abx + (y - ay) * aby) / denom));
            const double dx = x - (ax + t * abx), dy = y - (ay + t * aby);
            const double d = dx * dx + dy * dy;
            if (d < bound && sqrt(d) < gap) return 1;
        }
    }
    return 0;
}

/* polygons_closer_than(pa, pb, gap): footprint_distance.polygons_closer_than. */
static PyObject *polygons_closer_than(PyObject *self, PyObject *args) {
    PyObject *o_a, *o_b;
    double gap;
    if (!PyArg_ParseTuple(args, "OOd", &o_a, &o_b, &gap)) return NULL;
    if (gap <= 0.0) Py_RETURN_FALSE;
    double ax[MAX_VERTS], ay[MAX_VERTS], bx[MAX_VERTS], by[MAX_VERTS];
    const Py_ssize_t na = read_vertices(o_a, ax, ay);
    if (na < 0) return NULL;
    const Py_ssize_t nb = read_vertices(o_b, bx, by);
    if (nb < 0) return NULL;
    const double reach = gap * (1.0 + 1e-6) + 1e-9;
    double a_x0 = ax[0], a_x1 = ax[0], a_y0 = ay[0], a_y1 = ay[0];
    double b_x0 = bx[0], b_x1 = bx[0], b_y0 = by[0], b_y1 = by[0];
    for (Py_ssize_t k = 1; k < na; k++) {
        a_x0 = py_min(a_x0, ax[k]);
        a_x1 = py_max(a_x1, ax[k]);
        a_y0 = py_min(a_y0, ay[k]);
        a_y1 = py_max(a_y1, ay[k]);
    }
    for (Py_ssize_t k = 1; k < nb; k++) {
        b_x0 = py_min(b_x0, bx[k]);
        b_x1 = py_max(b_x1, bx[k]);
        b_y0 = py_min(b_y0, by[k]);
        b_y1 = py_max(b_y1, by[k]);
    }
    if (a_x0 > b_x1 + reach || b_x0 > a_x1 + reach || a_y0 > b_y1 + reach || b_y0 > a_y1 + reach) Py_RETURN_FALSE;
    if (polygons_intersect(ax, ay, na, bx, by, nb)) Py_RETURN_TRUE; /* 0 < gap */
    if (vertex_closer_than(ax, ay, na, bx, by, nb, gap) || vertex_closer_than(bx, by, nb, ax, ay, na, gap))
        Py_RETURN_TRUE;
    Py_RETURN_FALSE;
}

/* shadow_cells(points_xy, layer_z, layer_start, centre, disc, edges, z0, z1, wedge, out)
 *
 * visibility.VisibilityModel's shadow of one object: which layers of each floor cell it hides
 * from the camera. points_xy: C x 2 float64 (the cells' centres); layer_z: C x NL float64 (the
 * height of each layer's centre); out: C x L uint8, layers layer_start .. layer_start + L - 1;
 * centre: (cx, cy, cz); disc: (x, y, r) of a cylinder, or None; edges: E x 3 float64 of a
 * polygon, (nx, ny, q) per edge as visibility._edge_lines gives them (ignored for a disc); the
 * object spans z0..z1. wedge: (bearing C, distance C, towards, half, nearest) as _wedge_bounds
 * gives it: a cell outside the wedge is not shadowed; None: no wedge.
 * The arithmetic is _wedge's, footprint_interval's, height_interval's and _hit's, operation by
 * operation (numpy's maximum, minimum and remainder included).
 */
static inline double np_max(double a, double b) { return a >= b ? a : b; }
static inline double np_min(double a, double b) { return a <= b ? a : b; }

/* numpy.remainder(a, b) for b > 0: the sign of the divisor. */
static inline double np_remainder(double a, double b) {
    double mod = fmod(a, b);
    if (mod) {
        if ((b < 0) != (mod < 0)) mod += b;
    } else {
        mod = copysign(0.0, b);
    }
    return mod;
}

static PyObject *shadow_cells(PyObject *self, PyObject *args) {
    PyObject *o_pts, *o_z, *o_disc, *o_edges, *o_wedge, *o_out;
    Py_ssize_t layer_start;
    double cx, cy, cz, z0, z1;
    if (!PyArg_ParseTuple(args, "OOn(ddd)OOddOO", &o_pts, &o_z, &layer_start, &cx, &cy, &cz, &o_disc, &o_edges, &z0,
                          &z1, &o_wedge, &o_out))
        return NULL;
    const int is_disc = o_disc != Py_None, has_wedge = o_wedge != Py_None;
    double disc_x = 0, disc_y = 0, disc_r = 0, towards = 0, half = 0, nearest = 0;
    PyObject *o_angle = NULL, *o_dist = NULL;
    if (is_disc && !PyArg_ParseTuple(o_disc, "ddd", &disc_x, &disc_y, &disc_r)) return NULL;
    if (has_wedge && !PyArg_ParseTuple(o_wedge, "OOddd", &o_angle, &o_dist, &towards, &half, &nearest)) return NULL;
    Buffers held = {.n = 0};
    Py_buffer *b_pts = take(&held, o_pts, 8, 0, "points_xy");
    if (!b_pts) goto fail;
    Py_buffer *b_z = take(&held, o_z, 8, 0, "layer_z");
    if (!b_z) goto fail;
    Py_buffer *b_edges = take(&held, o_edges, 8, 0, "edges");
    if (!b_edges) goto fail;
    Py_buffer *b_out = take(&held, o_out, 1, 1, "out");
    if (!b_out) goto fail;
    Py_buffer *b_angle = NULL, *b_dist = NULL;
    if (has_wedge) {
        b_angle = take(&held, o_angle, 8, 0, "bearing");
        if (!b_angle) goto fail;
        b_dist = take(&held, o_dist, 8, 0, "distance");
        if (!b_dist) goto fail;
    }
    {
        const double *pts = (const double *)b_pts->buf, *zs = (const double *)b_z->buf;
        const double *edges = (const double *)b_edges->buf;
        const double *angle = has_wedge ? (const double *)b_angle->buf : NULL;
        const double *dist = has_wedge ? (const double *)b_dist->buf : NULL;
        unsigned char *out = (unsigned char *)b_out->buf;
        const Py_ssize_t n = b_pts->len / 16, n_edges = b_edges->len / 24;
        const Py_ssize_t n_all = n ? b_z->len / 8 / n : 0, layers = n ? b_out->len / n : 0;
        if (b_z->len != n * n_all * 8 || b_out->len != n * layers || layer_start < 0 || layer_start + layers > n_all ||
            (!is_disc && n_edges < 1) || (has_wedge && (b_angle->len != n * 8 || b_dist->len != n * 8))) {
            PyErr_SetString(PyExc_ValueError, "shadow_cells: inconsistent sizes");
            goto fail;
        }
        const int inside_z = z0 <= cz && cz <= z1;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t p = 0; p < n; p++) {
            unsigned char *row = out + p * layers;
            int shadowed = 1;
            if (has_wedge) {
                const double off = fabs(np_remainder(angle[p] - towards + M_PI, 2 * M_PI) - M_PI);
                shadowed = off <= half && dist[p] >= nearest;
            }
            const double dx = pts[2 * p] - cx, dy = pts[2 * p + 1] - cy;
            double lo = -INFINITY, hi = INFINITY;
            if (!shadowed) {
            } else if (is_disc) {
                const double ax = cx - disc_x, ay = cy - disc_y;
                const double qa = dx * dx + dy * dy;
                const double qb = (2.0 * dx) * ax + (2.0 * dy) * ay;
                const double qc = (ax * ax + ay * ay) - disc_r * disc_r;
                const double disc = qb * qb - (4.0 * qa) * qc;
                if (qa == 0) {
                    lo = qc <= 0 ? -INFINITY : INFINITY;
                    hi = qc <= 0 ? INFINITY : -INFINITY;
                } else if (disc >= 0) {
                    const double root = sqrt(disc);
                    lo = (-qb - root) / (2 * qa);
                    hi = (-qb + root) / (2 * qa);
                } else {
                    lo = INFINITY;
                    hi = -INFINITY;
                }
            } else {
                for (Py_ssize_t e = 0; e < n_edges; e++) {
                    const double nx = edges[3 * e], ny = edges[3 * e + 1], q = edges[3 * e + 2];
                    const double nd = dx * nx + dy * ny;
                    if (nd < 0) lo = np_max(lo, q / nd);
                    else if (nd > 0) hi = np_min(hi, q / nd);
                    else if (q < 0) hi = -INFINITY;
                }
            }
            /* Only cells whose segment meets the footprint before the cell can be shadowed. */
            if (!shadowed || !(np_min(hi, 1.0) - np_max(lo, 0.0) > 1e-9 && lo < 1.0 - 1e-9)) {
                for (Py_ssize_t l = 0; l < layers; l++) row[l] = 0;
                continue;
            }
            for (Py_ssize_t l = 0; l < layers; l++) {
                const double dz = zs[p * n_all + layer_start + l] - cz;
                double z_lo, z_hi;
                if (dz == 0) {
                    z_lo = inside_z ? -INFINITY : INFINITY;
                    z_hi = inside_z ? INFINITY : -INFINITY;
                } else {
                    const double s_a = (z0 - cz) / dz, s_b = (z1 - cz) / dz;
                    z_lo = np_min(s_a, s_b);
                    z_hi = np_max(s_a, s_b);
                }
                const double h_lo = np_max(np_max(lo, z_lo), 0.0), h_hi = np_min(np_min(hi, z_hi), 1.0);
                row[l] = (h_hi - h_lo > 1e-9) && (h_lo < 1.0 - 1e-9);
            }
        }
        Py_END_ALLOW_THREADS
    }
    release(&held);
    Py_RETURN_NONE;
fail:
    release(&held);
    return NULL;
}

/* removal_counts(count, seen, unseen, local, cell_start, min_seen, thesis_rule, out)
 *
 * removal_bound.RemovalBound.counts from the summed blockers: count: R x C x L int32, how many
 * objects hide or fill each reveal-band voxel of HT's cells per robot pose; seen: R x C x L uint8,
 * whether the empty shelf shows it; unseen: the count of a voxel it does not; local: M int64,
 * the cell of each pose's footprint entry (pose i's entries cell_start[i] .. cell_start[i+1]-1,
 * the last to M); min_seen: N int64; out: N int64, k_min of each pose (unseen: no pose sees it).
 * A cell's count is its least over the layers; under the thesis's rule (one cell reveals) k_min
 * is the least over robot poses and the pose's cells (numpy.minimum.reduceat's, an empty run
 * giving its first entry); otherwise, per robot pose the min_seen-th smallest count over the
 * pose's cells (0 if it has fewer cells, as argmax of all-false gives), then the least over
 * robot poses. Integers only: exact.
 */
/* Whether every footprint entry names a cell in [0, n_cells); else an IndexError naming the kernel. */
static int entries_in_range(const long long *entries, Py_ssize_t m, Py_ssize_t n_cells, const char *kernel) {
    for (Py_ssize_t e = 0; e < m; e++) {
        if (entries[e] < 0 || entries[e] >= n_cells) {
            PyErr_Format(PyExc_IndexError, "%s: a footprint entry names no cell", kernel);
            return 0;
        }
    }
    return 1;
}

static PyObject *removal_counts(PyObject *self, PyObject *args) {
    PyObject *o_count, *o_seen, *o_local, *o_start, *o_min, *o_out;
    int unseen, thesis_rule;
    Py_ssize_t n_robot, n_cells, n_layers;
    if (!PyArg_ParseTuple(args, "OO(nnn)iOOOpO", &o_count, &o_seen, &n_robot, &n_cells, &n_layers, &unseen, &o_local,
                          &o_start, &o_min, &thesis_rule, &o_out))
        return NULL;
    Buffers held = {.n = 0};
    int *cell_count = NULL, *hist = NULL;
    PyObject *result = NULL;
    Py_buffer *b_count = take(&held, o_count, 4, 0, "count");
    if (!b_count) return NULL;
    Py_buffer *b_seen = take(&held, o_seen, 1, 0, "seen");
    if (!b_seen) goto done;
    Py_buffer *b_local = take(&held, o_local, 8, 0, "local");
    if (!b_local) goto done;
    Py_buffer *b_start = take(&held, o_start, 8, 0, "cell_start");
    if (!b_start) goto done;
    Py_buffer *b_min = take(&held, o_min, 8, 0, "min_seen");
    if (!b_min) goto done;
    Py_buffer *b_out = take(&held, o_out, 8, 1, "out");
    if (!b_out) goto done;
    const Py_ssize_t n_voxels = n_robot * n_cells * n_layers, m = b_local->len / 8, n = b_start->len / 8;
    const int *count = (const int *)b_count->buf;
    const unsigned char *seen = (const unsigned char *)b_seen->buf;
    const long long *local = (const long long *)b_local->buf, *start = (const long long *)b_start->buf;
    const long long *min_seen = (const long long *)b_min->buf;
    long long *out = (long long *)b_out->buf;
    if (n_robot < 1 || n_layers < 1 || unseen < 0 || b_count->len != n_voxels * 4 || b_seen->len != n_voxels ||
        b_min->len != n * 8 || b_out->len != n * 8) {
        PyErr_SetString(PyExc_ValueError, "removal_counts: inconsistent sizes");
        goto done;
    }
    if (!entries_in_range(local, m, n_cells, "removal_counts")) goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (start[i] < 0 || start[i] > m || (start[i] == m && (thesis_rule || m == 0))) {
            PyErr_SetString(PyExc_IndexError, "removal_counts: a pose's entries start outside them");
            goto done;
        }
    }
    cell_count = PyMem_Malloc((n_robot * n_cells + 1) * sizeof(int));
    hist = PyMem_Malloc(((Py_ssize_t)unseen + 2) * sizeof(int));
    if (!cell_count || !hist) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t rc = 0; rc < n_robot * n_cells; rc++) {
        int least = 0;
        for (Py_ssize_t l = 0; l < n_layers; l++) {
            const Py_ssize_t v = rc * n_layers + l;
            const int c = seen[v] ? count[v] : unseen;
            least = l ? (c < least ? c : least) : c;
        }
        cell_count[rc] = least;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        const Py_ssize_t lo = start[i], hi = i + 1 < n ? start[i + 1] : m;
        long long best = 0;
        if (thesis_rule) {
            /* numpy.minimum.reduceat over the least count of each cell over the robot poses */
            const Py_ssize_t end = hi > lo ? hi : lo + 1;
            for (Py_ssize_t e = lo; e < end; e++) {
                int least = cell_count[local[e]];
                for (Py_ssize_t r = 1; r < n_robot; r++) {
                    const int c = cell_count[r * n_cells + local[e]];
                    least = c < least ? c : least;
                }
                best = e == lo ? least : (least < best ? least : best);
            }
        } else {
            for (Py_ssize_t r = 0; r < n_robot; r++) {
                for (int v = 0; v <= unseen; v++) hist[v] = 0;
                for (Py_ssize_t e = lo; e < hi; e++) {
                    const int c = cell_count[r * n_cells + local[e]];
                    if (c >= 0 && c <= unseen) hist[c]++;
                }
                long long kth = 0, total = 0; /* the first count whose cumulative number reaches min_seen */
                for (int v = 0; v <= unseen; v++) {
                    total += hist[v];
                    if (total >= min_seen[i]) {
                        kth = v;
                        break;
                    }
                }
                best = r == 0 ? kth : (kth < best ? kth : best);
            }
        }
        out[i] = best;
    }
    result = Py_None;
    Py_INCREF(result);
done:
    PyMem_Free(hist);
    PyMem_Free(cell_count);
    release(&held);
    return result;
}

/* revealed_counts(visible, masks, n_cells, n_band, cells, cell_start, min_seen, out)
 *
 * reveal.RevealModel.revealed_counts: visible and each of masks are little-endian bitsets of
 * band voxels (bytes; bit l * n_cells + c is band layer l of floor cell c); for each mask, the
 * seen voxels are visible & ~mask, a cell is seen when one of its layers is, and a pose is
 * revealed when at least min_seen[i] of its footprint entries (cells[cell_start[i]] .. up to the
 * next start, the last to the end; numpy.add.reduceat's, an empty run giving its first entry)
 * are seen; out[m] counts the revealed poses. Bits only: exact.
 */
static PyObject *revealed_counts(PyObject *self, PyObject *args) {
    Buffers held = {.n = 0};
    PyObject *o_vis, *o_masks, *o_cells, *o_start, *o_min, *o_out;
    Py_ssize_t n_cells, n_band;
    if (!PyArg_ParseTuple(args, "OO!nnOOOO", &o_vis, &PyList_Type, &o_masks, &n_cells, &n_band, &o_cells, &o_start,
                          &o_min, &o_out))
        return NULL;
    PyObject *result = NULL;
    Py_ssize_t *slot = NULL, *unique = NULL, *entry_slot = NULL, *bit_byte = NULL;
    unsigned char *bit_shift = NULL, *seen = NULL;
    Py_buffer *b_vis = take(&held, o_vis, 1, 0, "visible");
    if (!b_vis) goto done;
    Py_buffer *b_cells = take(&held, o_cells, 8, 0, "cells");
    if (!b_cells) goto done;
    Py_buffer *b_start = take(&held, o_start, 8, 0, "cell_start");
    if (!b_start) goto done;
    Py_buffer *b_min = take(&held, o_min, 8, 0, "min_seen");
    if (!b_min) goto done;
    Py_buffer *b_out = take(&held, o_out, 8, 1, "out");
    if (!b_out) goto done;
    const Py_ssize_t n_masks = PyList_GET_SIZE(o_masks), m = b_cells->len / 8, n = b_start->len / 8;
    const long long *cells = (const long long *)b_cells->buf, *start = (const long long *)b_start->buf;
    const long long *min_seen = (const long long *)b_min->buf;
    long long *out = (long long *)b_out->buf;
    const Py_ssize_t n_bytes = (n_cells * n_band + 7) / 8;
    if (n_cells < 0 || n_band < 0 || b_min->len != n * 8 || b_out->len != n_masks * 8) {
        PyErr_SetString(PyExc_ValueError, "revealed_counts: inconsistent sizes");
        goto done;
    }
    if (!entries_in_range(cells, m, n_cells, "revealed_counts")) goto done;
    for (Py_ssize_t i = 0; i < n; i++) {
        if (start[i] < 0 || start[i] >= m) {
            PyErr_SetString(PyExc_IndexError, "revealed_counts: a pose's entries start outside them");
            goto done;
        }
    }
    /* The distinct cells of the footprints, each entry's among them, and each of their band
     * voxels' byte and bit: per mask, only those are looked at. */
    slot = PyMem_Malloc((n_cells + 1) * sizeof(Py_ssize_t));
    unique = PyMem_Malloc((m + 1) * sizeof(Py_ssize_t));
    entry_slot = PyMem_Malloc((m + 1) * sizeof(Py_ssize_t));
    if (!slot || !unique || !entry_slot) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t c = 0; c < n_cells; c++) slot[c] = -1;
    Py_ssize_t n_unique = 0;
    for (Py_ssize_t e = 0; e < m; e++) {
        const Py_ssize_t c = cells[e];
        if (slot[c] < 0) {
            slot[c] = n_unique;
            unique[n_unique++] = c;
        }
        entry_slot[e] = slot[c];
    }
    bit_byte = PyMem_Malloc((n_unique * n_band + 1) * sizeof(Py_ssize_t));
    bit_shift = PyMem_Malloc(n_unique * n_band + 1);
    seen = PyMem_Malloc(n_unique + 1);
    if (!bit_byte || !bit_shift || !seen) {
        PyErr_NoMemory();
        goto done;
    }
    for (Py_ssize_t u = 0; u < n_unique; u++) {
        for (Py_ssize_t l = 0; l < n_band; l++) {
            const Py_ssize_t bit = l * n_cells + unique[u];
            bit_byte[u * n_band + l] = bit >> 3;
            bit_shift[u * n_band + l] = (unsigned char)(bit & 7);
        }
    }
    const unsigned char *vis = (const unsigned char *)b_vis->buf;
    for (Py_ssize_t k = 0; k < n_masks; k++) {
        PyObject *mask = PyList_GET_ITEM(o_masks, k);
        if (!PyBytes_Check(mask) || PyBytes_GET_SIZE(mask) < n_bytes || b_vis->len < n_bytes) {
            PyErr_SetString(PyExc_ValueError, "revealed_counts: visible and masks must be bytes of the band's voxels");
            goto done;
        }
        const unsigned char *mb = (const unsigned char *)PyBytes_AS_STRING(mask);
        for (Py_ssize_t u = 0; u < n_unique; u++) {
            unsigned char any = 0;
            for (Py_ssize_t l = 0; l < n_band && !any; l++) {
                const Py_ssize_t b = bit_byte[u * n_band + l];
                any = ((vis[b] & (unsigned char)~mb[b]) >> bit_shift[u * n_band + l]) & 1;
            }
            seen[u] = any;
        }
        long long revealed = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            const Py_ssize_t lo = start[i], hi = i + 1 < n ? start[i + 1] : m;
            const Py_ssize_t end = hi > lo ? hi : lo + 1;
            long long count = 0;
            for (Py_ssize_t e = lo; e < end; e++) count += seen[entry_slot[e]];
            revealed += count >= min_seen[i];
        }
        out[k] = revealed;
    }
    result = Py_None;
    Py_INCREF(result);
done:
    PyMem_Free(seen);
    PyMem_Free(bit_shift);
    PyMem_Free(bit_byte);
    PyMem_Free(entry_slot);
    PyMem_Free(unique);
    PyMem_Free(slot);
    release(&held);
    return result;
}

/* An approach corridor's floor cells: tamp.corridor_span.corridor_masks packed as bits (bit k:
 * cell k of the flattened grid), the same polygons from the same arithmetic (CorridorSpan.rectangle
 * and .band, corridor_polygons, crosses_board, grid_polygon_unions): (bytes of the whole corridor,
 * bytes of its part up to the far side), each None where a vertex lies past a board by more than
 * the tolerance.
 */
typedef struct {
    double sx, sy, x, y, start_x;
} Approach;

static void rectangle(const Approach *a, double far, double h, double *v) {
    const double dx = a->x - a->sx, dy = a->y - a->sy;
    const double dist = sqrt(dx * dx + dy * dy);
    const double ux = dx / dist, uy = dy / dist;
    const double nx = -uy, ny = ux;
    double t0 = ux > 1e-9 ? (a->start_x - a->sx) / ux : 0.0;
    t0 = dist < t0 ? dist : t0; /* Python's min(t0, dist) */
    t0 = t0 > 0.0 ? t0 : 0.0;   /* max(0.0, ...) */
    const double ax = a->sx + ux * t0, ay = a->sy + uy * t0;
    const double bx = a->sx + ux * (dist + far), by = a->sy + uy * (dist + far);
    const double q[8] = {ax - nx * h, ay - ny * h, bx - nx * h, by - ny * h,
                         bx + nx * h, by + ny * h, ax + nx * h, ay + ny * h};
    memcpy(v, q, sizeof q);
}

static void band(const Approach *a, double a0, double a1, double c0, double c1, double *v) {
    const double dx = a->x - a->sx, dy = a->y - a->sy;
    const double dist = sqrt(dx * dx + dy * dy);
    const double ux = dx / dist, uy = dy / dist;
    const double nx = -uy, ny = ux;
    const double x = a->x, y = a->y;
    const double q[8] = {x + ux * a0 + nx * c0, y + uy * a0 + ny * c0, x + ux * a1 + nx * c0, y + uy * a1 + ny * c0,
                         x + ux * a1 + nx * c1, y + uy * a1 + ny * c1, x + ux * a0 + nx * c1, y + uy * a0 + ny * c1};
    memcpy(v, q, sizeof q);
}

#define CORRIDOR_POLYS 5

/* The cells of the union of rectangles `members` (n of them, 4 vertices each in `v`, edge lengths
 * in `len`) as a bytes object of the grid's bits, or None when one crosses a board. */
static PyObject *union_bits(const double *v, const double *len, const int *members, int n, const double *cells,
                            Py_ssize_t nx, Py_ssize_t ny, double min_y, double max_y, double max_x, double tol) {
    double lo_x = INFINITY, hi_x = -INFINITY, lo_y = INFINITY, hi_y = -INFINITY;
    for (int m = 0; m < n; m++) {
        const double *p = v + 8 * members[m];
        for (int i = 0; i < 4; i++) {
            const double px = p[2 * i], py = p[2 * i + 1];
            if (py < min_y - tol || py > max_y + tol || px > max_x + tol) Py_RETURN_NONE;
            lo_x = px < lo_x ? px : lo_x;
            hi_x = px > hi_x ? px : hi_x;
            lo_y = py < lo_y ? py : lo_y;
            hi_y = py > hi_y ? py : hi_y;
        }
    }
    const Py_ssize_t n_bytes = (nx * ny + 7) / 8;
    PyObject *out = PyBytes_FromStringAndSize(NULL, n_bytes);
    if (!out) return NULL;
    unsigned char *bits = (unsigned char *)PyBytes_AS_STRING(out);
    memset(bits, 0, n_bytes);
    /* The window of cells that may lie inside (tamp.geometry._window); the rest are outside. */
    const double slack = 1e-6, x0 = cells[0], y0 = cells[1];
    const double vx = nx > 1 ? cells[2 * ny] - x0 : 1.0, vy = ny > 1 ? cells[3] - y0 : 1.0;
    double f;
    f = floor((lo_x - slack - x0) / vx);
    const Py_ssize_t i0 = f > 0 ? (Py_ssize_t)f : 0;
    f = ceil((hi_x + slack - x0) / vx) + 1;
    const Py_ssize_t i1 = f < (double)nx ? (Py_ssize_t)f : nx;
    f = floor((lo_y - slack - y0) / vy);
    const Py_ssize_t j0 = f > 0 ? (Py_ssize_t)f : 0;
    f = ceil((hi_y + slack - y0) / vy) + 1;
    const Py_ssize_t j1 = f < (double)ny ? (Py_ssize_t)f : ny;
    const double threshold = -1e-12; /* grid_polygon_unions' */
    for (Py_ssize_t i = i0; i < i1; i++) {
        for (Py_ssize_t j = j0; j < j1; j++) {
            const Py_ssize_t k = i * ny + j;
            const double x = cells[2 * k], y = cells[2 * k + 1];
            int in_any = 0;
            for (int m = 0; m < n && !in_any; m++) {
                const double *p = v + 8 * members[m];
                const double *l = len + 4 * members[m];
                int in_all = 1;
                for (int e = 0; e < 4 && in_all; e++) {
                    const int f2 = (e + 1) % 4;
                    const double ax = p[2 * e], ay = p[2 * e + 1];
                    const double ex = p[2 * f2] - ax, ey = p[2 * f2 + 1] - ay;
                    in_all = (ex * (y - ay) - ey * (x - ax)) / l[e] >= threshold;
                }
                in_any = in_all;
            }
            if (in_any) bits[k >> 3] |= (unsigned char)(1u << (k & 7));
        }
    }
    return out;
}

typedef struct {
    double half, far, far_side, body_half, palm_far, palm_half;
} Span;

typedef struct {
    double finger, voxel, min_y, max_y, max_x, tol;
} Frame;

static PyObject *corridor_bits_of(const Approach *a, const Span *sp, const Frame *fr, PyObject *o_cells) {
    Py_buffer b_cells;
    if (get_buffer(o_cells, &b_cells, 8, 0, "cells") < 0) return NULL;
    if (b_cells.ndim != 3 || b_cells.shape[2] != 2 || b_cells.shape[0] < 1 || b_cells.shape[1] < 1) {
        PyBuffer_Release(&b_cells);
        PyErr_SetString(PyExc_ValueError, "corridor_cells_at: cells must be nx x ny x 2 float64");
        return NULL;
    }
    const double half = sp->half, far = sp->far, far_side = sp->far_side;
    double v[8 * CORRIDOR_POLYS], len[4 * CORRIDOR_POLYS];
    int n = 0;
    rectangle(a, far_side < far ? far_side : far, half, v + 8 * n++);
    if (sp->body_half >= 0) rectangle(a, far_side, sp->body_half, v + 8 * n++);
    if (far > far_side) {
        const double inner = half - fr->finger > 0.0 ? half - fr->finger : 0.0, edge = half + fr->voxel / 2;
        band(a, far_side, far, inner, edge, v + 8 * n++);
        band(a, far_side, far, -edge, -inner, v + 8 * n++);
    }
    int near[2] = {0, -1}, n_near = 1;
    {
        double palm[8];
        rectangle(a, sp->palm_far, sp->palm_half, palm);
        const double *p0 = v;
        if ((palm[2] - palm[0]) * (p0[2] - p0[0]) + (palm[3] - palm[1]) * (p0[3] - p0[1]) > 1e-12) {
            near[n_near++] = n;
            memcpy(v + 8 * n++, palm, sizeof palm);
        }
    }
    for (int k = 0; k < 4 * n; k++) {
        const double *p = v + 8 * (k / 4);
        const int e = k % 4, f2 = (e + 1) % 4;
        PyObject *h = PyObject_CallFunction(math_hypot, "dd", p[2 * f2] - p[2 * e], p[2 * f2 + 1] - p[2 * e + 1]);
        len[k] = h ? PyFloat_AsDouble(h) : -1.0;
        Py_XDECREF(h);
        if (PyErr_Occurred()) {
            PyBuffer_Release(&b_cells);
            return NULL;
        }
    }
    const int all[CORRIDOR_POLYS] = {0, 1, 2, 3, 4};
    const double *cells = (const double *)b_cells.buf;
    const Py_ssize_t nx = b_cells.shape[0], ny = b_cells.shape[1];
    PyObject *past = union_bits(v, len, all, n, cells, nx, ny, fr->min_y, fr->max_y, fr->max_x, fr->tol);
    PyObject *up_to =
        past ? union_bits(v, len, near, n_near, cells, nx, ny, fr->min_y, fr->max_y, fr->max_x, fr->tol) : NULL;
    PyBuffer_Release(&b_cells);
    if (!up_to) {
        Py_XDECREF(past);
        return NULL;
    }
    PyObject *result = PyTuple_Pack(2, past, up_to);
    Py_DECREF(past);
    Py_DECREF(up_to);
    return result;
}

/* CPython's math.degrees and math.radians: one multiplication by these. */
static const double RAD_TO_DEG = 180.0 / 3.14159265358979323846;
static const double DEG_TO_RAD = 3.14159265358979323846 / 180.0;

/* corridor_cells_at(sx, sy, x, y, yaw_deg, radius, vertices, to_far_side, arm, frame, cells)
 *
 * The corridor's cells (as above) of tamp.corridor_span.corridor_span's span, computed here with its arithmetic:
 * the approach's yaw, the object's width across it and depth along it (radius >= 0: a disc;
 * else `vertices`, its footprint's (x, y) in the object frame), the grasp's shift
 * (manipulation.grasp_shift_m, back_board_shift_m). arm: (palm_width, finger_thickness,
 * fingertip_reach, palm_behind, clearance, palm_contact, fingertip_inset, hold_depth,
 * back_board_slack); frame: (start_x, voxel, min_y, max_y, max_x, tolerance).
 */
static PyObject *corridor_cells_at(PyObject *self, PyObject *args) {
    Approach a;
    Span sp;
    Frame fr;
    double yaw, radius, pw, ft, reach, behind, cl, contact, inset, hold, slack;
    int to_far;
    PyObject *o_vertices, *o_cells;
    if (!PyArg_ParseTuple(args, "ddddddOp(ddddddddd)(dddddd)O", &a.sx, &a.sy, &a.x, &a.y, &yaw, &radius, &o_vertices,
                          &to_far, &pw, &ft, &reach, &behind, &cl, &contact, &inset, &hold, &slack, &a.start_x,
                          &fr.voxel, &fr.min_y, &fr.max_y, &fr.max_x, &fr.tol, &o_cells))
        return NULL;
    fr.finger = ft;
    const double approach = atan2(a.y - a.sy, a.x - a.sx) * RAD_TO_DEG;
    double width, lo = 0.0, hi = 0.0;
    if (radius >= 0) {
        width = 2 * radius;
        lo = -radius;
        hi = radius;
    } else {
        double xs[MAX_VERTS], ys[MAX_VERTS];
        const Py_ssize_t n = read_vertices(o_vertices, xs, ys);
        if (n < 0) return NULL;
        const double rel = yaw - approach;
        const double c = cos(rel * DEG_TO_RAD), s = sin(rel * DEG_TO_RAD);
        double y_lo = 0, y_hi = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            const double across = xs[i] * s + ys[i] * c, along = xs[i] * c + ys[i] * (-s);
            if (i == 0 || across < y_lo) y_lo = across;
            if (i == 0 || across > y_hi) y_hi = across;
            if (i == 0 || along < lo) lo = along;
            if (i == 0 || along > hi) hi = along;
        }
        width = y_hi - y_lo;
    }
    /* manipulation.grasp_shift_m */
    const double near_face = -lo;
    const double palm = near_face - behind - contact;
    const double tips = reach + inset - hi, holding = near_face - hold;
    const double shallow = holding < tips ? holding : tips;
    double grasp_shift = 0.0;
    if (palm > grasp_shift) grasp_shift = palm;
    if (shallow > grasp_shift) grasp_shift = shallow;
    const double open = width / 2 + ft + cl;
    sp.half = open < pw / 2 ? open : pw / 2;
    double shift = 0.0;
    if (to_far) {
        const double ux = cos(approach * DEG_TO_RAD);
        const double limit = fr.max_x - cl - reach - slack; /* back_board_shift_m */
        const double back = (a.x <= limit || ux <= 1e-6) ? 0.0 : (a.x - limit) / ux;
        shift = back > grasp_shift ? back : grasp_shift;
    }
    sp.far = to_far ? reach - shift : 0.0;
    sp.far_side = hi;
    sp.body_half = (to_far && sp.far < hi) ? width / 2 + cl : -1.0;
    sp.palm_far = -(behind + shift);
    sp.palm_half = pw / 2 + cl;
    return corridor_bits_of(&a, &sp, &fr, o_cells);
}

static PyMethodDef methods[] = {
    {"corridor_cells_at", corridor_cells_at, METH_VARARGS,
     "An approach corridor's floor cells as bits, from the object's pose (tamp.corridor_span.CorridorKernel)."},
    {"polygon_unions", polygon_unions, METH_VARARGS,
     "Points inside each group's union of convex polygons (see tamp.geometry.grid_polygon_unions)."},
    {"polygons_closer_than", polygons_closer_than, METH_VARARGS,
     "Whether two convex polygons are closer than a gap (tamp.footprint_distance.polygons_closer_than)."},
    {"shadow_cells", shadow_cells, METH_VARARGS,
     "Which layers of each cell an object hides from the camera (tamp.visibility, _shadow_grid)."},
    {"removal_counts", removal_counts, METH_VARARGS,
     "k_min of every possible target pose from the summed blockers (tamp.removal_bound.RemovalBound.counts)."},
    {"revealed_counts", revealed_counts, METH_VARARGS,
     "How many possible target poses each mask leaves revealed (tamp.reveal.RevealModel.revealed_counts)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_geometry_kernels",
                                    "Compiled geometry kernels of the planner (see tamp/geometry.py).", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__geometry_kernels(void) {
    PyObject *math = PyImport_ImportModule("math");
    if (math == NULL) return NULL;
    math_hypot = PyObject_GetAttrString(math, "hypot");
    Py_DECREF(math);
    if (math_hypot == NULL) return NULL;
    return PyModule_Create(&module);
}
