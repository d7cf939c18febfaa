/* One colour-gradient D2Q9 time step in C, vectorised along x: the CPU twin of lbm/kernels.py.
 *
 * The same model, the same fields (populations (Q, ny, nx) per colour and buffer, image order; the
 * planes plane entries apart, see native_lattice.plane_stride), the same arithmetic as the Taichi
 * kernels (their docstrings state the model); what differs is
 * how the loops are laid out, because Taichi's CPU backend emits scalar code for a node update
 * (benchmarks/codegen.py):
 *
 * - one sweep over the rows does the whole step, or two steps (sweep_block): each thread takes a block of
 *   rows and keeps the phase field of the rows around the one it collides in a small ring of rows, computing
 *   row y + H just before it collides row y (H = max(1, h_min): the colour gradient needs one row
 *   either side, the near-contact march h_min). Each population is pulled once: the moments of
 *   row y + H keep what the collision of that row will take (f_i = fR_i + fB_i, rho, each colour's
 *   mass) in a second ring of H + 1 rows, and phi never goes to memory; only fluid nodes
 *   are pulled. A second step follows the first H + 2 rows behind, on the rows the first has just
 *   written, so the lattice is read from L3 or memory once for two steps;
 * - the steps are in place, one buffer of populations (the Python side gives both buffer indices the
 *   same planes): a row's collision overwrites entries that nothing pulls any more, and each thread
 *   copies the rows round its block, which the neighbouring blocks write, before any thread writes
 *   (copy_ghosts). Half the populations' memory, and at 850 x 250 (15 MB instead of 31) the
 *   lattice stays in the L3 cache of a machine with 32 MB (BENCHMARKS.md);
 * - the interior of each row is a list of runs of fluid nodes (made once from the flags), and
 *   each run is one `#pragma omp simd` loop over x with no branch in its body: the interface and
 *   the near-contact repulsion are selects, not ifs;
 * - the near-contact search (a march along the normal) visits the interface nodes of a row only,
 *   all of them marching k = 1..h_min in step (one vector loop per k), and leaves the repulsion's
 *   factor (A_h or 0) per node for the collision;
 * - the domain's edge rows and columns (periodic wrap, inlets, outlets) take the same node
 *   function with wrapped neighbour indices, in scalar loops;
 * - while a row collides, the lines the next row's moments will pull from L3 are prefetched into L2
 *   (prefetch_of), so that fetching them overlaps the collision's arithmetic;
 * - the step keeps no velocity field (the read-out, lb_update_moments, computes u from the
 *   populations): an outlet takes the u of its left neighbour, collided just before it.
 *
 * Each colour's rest population is the remainder of its mass, summed exactly as in the Taichi kernels
 * (kernels.py: rest_populations, to_mass): what keeps a float32 run's colour masses exact.
 *
 * The D2Q9 constants (CX, CY, W, B, INV_NORM), REAL with its SQRT, FABS and ROUND, and the node
 * kinds are #defined by lbm/native_build.py from lbm/lattice.py and lbm/kernels.py.
 */
#include <math.h>
#include <omp.h>
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__SSE__)
#include <immintrin.h>
/* Each thread flushes denormals (FTZ | DAZ) while it steps and restores its own mode after: the results
 * must not depend on the mode a thread happens to have (a library may have set it in Python's thread),
 * and denormal arithmetic is slow; the far tails of a colour's populations go to 0 instead of 1e-40. */
#define FLUSH_DENORMALS unsigned int saved_csr = _mm_getcsr(); _mm_setcsr(saved_csr | 0x8040)
#define RESTORE_MODE _mm_setcsr(saved_csr)
#else
#define FLUSH_DENORMALS
#define RESTORE_MODE
#endif

#define R(v) ((REAL)(v))
/* Each colour's mass is summed exactly (kernels.py: Lattice.to_mass): float32 lattices in int32 counts
 * of 1/MASS_SCALE, truncated (integer sums: associative whatever -ffast-math does, one vector register
 * for 16 nodes where float64 takes two, 1.05-1.15x the step; BENCHMARKS.md), float64 ones in float64 */
#if REAL_BYTES == 4
typedef int32_t MASS;
#define TO_MASS(v) ((int32_t)((v) * MASS_SCALE))
#define FROM_MASS(m) ((REAL)(m) * (1.0f / MASS_SCALE))
#else
typedef double MASS;
#define TO_MASS(v) ((double)(v))
#define FROM_MASS(m) ((REAL)(m))
#endif
#define INLINE static inline __attribute__((always_inline))

static const int cx[9] = {CX};
static const int cy[9] = {CY};
static const REAL w[9] = {W};
static const REAL bw[9] = {B};
static const REAL inv_norm[9] = {INV_NORM};
/* direction pairs (i, opposite(i)) */
static const int pair_i[4] = {1, 2, 5, 6};
static const int pair_o[4] = {3, 4, 7, 8};

typedef struct {
    int ny, nx, threads;
    int plane;                   /* entries from one population plane to the next (see native_lattice.py) */
    int pitch;                   /* entries from one population row to the next: nx rounded up to whole lines, the
                                    planes placed so that node x = 1 starts a line (native_lattice.py) */
    REAL *fR[2], *fB[2];
    REAL *phi, *rho, *ux, *uy, *force_x, *force_y, *inlet_ux, *inlet_uy, *inlet_phi;
    const int8_t *flag;
    const int32_t *links;        /* (n_links, 6): ys, xs, j, yf, xf, opp(j) */
    const int32_t *inlet_links;  /* (n_inlet_links, 8): ... cx_j, cy_j */
    const REAL *inlet_share;
    const int32_t *runs;         /* (n_runs, 2): x0, x1 of the interior rows' fluid runs, row by row (an outlet's
                                    left neighbour is left out: it is collided on its own, storing its u) */
    const int32_t *run_start;    /* (ny + 1,): row y's runs are runs[run_start[y] .. run_start[y + 1]) */
    const int32_t *solid;        /* (ny, nx): 1 at walls (int32: the vector loops read it, the search gathers it) */
    double *row_cost;            /* (ny,): seconds each row's update took, averaged over the last steps */
    int32_t *bulk_nodes;         /* (ny,): nodes of each row the last step updated as bulk (collide_runs) */
    const int32_t *row_walls;    /* (ny,): wall nodes in each row */
    const int32_t *link_start;   /* (ny + 1,): the links of row ys are links[link_start[ys] .. link_start[ys + 1]) */
    const int32_t *inlet_link_start; /* (ny + 1,): the same for inlet_links */
    int n_links, n_inlet_links;
    REAL omega0, a_nu, b_nu, A, tau_interface, beta, bfx, bfy, wall_phi, outlet_rho, A_h;
    int h_min;
    int bulk_update; /* 1: bulk vectors take the short node update (collide_runs); 0: the full one everywhere */
    int sweep_steps; /* time steps a sweep over the rows takes where two are asked for (sweep_block): 1, 2, or 0
                        to choose by the rows a thread has (lb_step) */
} Lattice;

/* scratch on a 64-byte boundary, like every array the Python side passes in (see native_lattice.aligned_zeros):
 * where the compiler peels iterations to align a vector loop, the same nodes are peeled in every process */
static void *scratch(size_t bytes) { return aligned_alloc(64, (bytes + 63) / 64 * 64); }

INLINE int modulo(int i, int n) {
    int k = i % n;
    return k < 0 ? k + n : k;
}

/* Rows of the phase field by unwrapped row number yy: row modulo(yy, ny) of the domain, stored at
 * slot modulo(yy, n_rows) (a thread's ring of rows, or the whole field with n_rows = ny). */
typedef struct {
    REAL *rows;
    int n_rows, nx;
} PhiRows;

INLINE REAL *phi_row(PhiRows g, int yy) { return g.rows + (size_t)modulo(yy, g.n_rows) * g.nx; }

/* Where a row's populations lie: node x of plane i at red[i * plane + x] and blue[i * plane + x]. */
typedef struct {
    REAL *red, *blue;
    size_t plane;
} RowPlanes;

/* The rows a thread reads and writes, by unwrapped row number yy (domain row modulo(yy, ny)): those of its
 * block [y0, y1) in the lattice (buffer src), stepped in place; the `ghost` rows either side of the block,
 * [y0 - ghost, y0) and [y1, y1 + ghost), in a block of the thread's own (copies of the lattice's rows made
 * before any thread writes, then stepped in place there: see sweep_block). With ghost = 0 every row is
 * the lattice's (the read-out). */
typedef struct {
    const Lattice *L;
    int src, y0, y1, ghost;
    REAL *ghost_R, *ghost_B; /* ghost row k (top rows first) of plane i at ghost_R + i * ghost_plane + k * pitch */
    size_t ghost_plane;
} Rows;

INLINE RowPlanes planes_of(const Rows *v, int yy) {
    const Lattice *L = v->L;
    int k = yy < v->y0 ? yy - v->y0 + v->ghost : (yy >= v->y1 ? v->ghost + yy - v->y1 : -1);
    if (k >= 0 && k < 2 * v->ghost) {
        size_t at = (size_t)k * L->pitch;
        RowPlanes p = {v->ghost_R + at, v->ghost_B + at, v->ghost_plane};
        return p;
    }
    size_t at = (size_t)modulo(yy, L->ny) * L->pitch;
    RowPlanes p = {L->fR[v->src] + at, L->fB[v->src] + at, (size_t)L->plane};
    return p;
}

/* What a node's update reads: its domain row y and column x, the rows and columns either side (wrapped at
 * the domain's edges), the phase field of rows y - 1, y, y + 1 and where their populations lie. */
typedef struct {
    int y, ym, yp, x, xm, xp;
    const REAL *phi_m, *phi_c, *phi_p;
    RowPlanes fm, fc, fp;
} Stencil;

/* the stencil of node x of unwrapped row yy, without populations (the near-contact search) */
INLINE Stencil phi_stencil(const Lattice *L, PhiRows g, int yy, int x) {
    int y = modulo(yy, L->ny);
    Stencil s = {y, y == 0 ? L->ny - 1 : y - 1, y == L->ny - 1 ? 0 : y + 1, x, x == 0 ? L->nx - 1 : x - 1,
                 x == L->nx - 1 ? 0 : x + 1, phi_row(g, yy - 1), phi_row(g, yy), phi_row(g, yy + 1),
                 {0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
    return s;
}

INLINE Stencil stencil(const Rows *v, PhiRows g, int yy, int x) {
    Stencil s = phi_stencil(v->L, g, yy, x);
    s.fm = planes_of(v, yy - 1);
    s.fc = planes_of(v, yy);
    s.fp = planes_of(v, yy + 1);
    return s;
}

/* the same for an interior node, from precomputed rows (no wrap tests in the vector loops) */
INLINE Stencil interior(Stencil row, int x) {
    row.x = x;
    row.xm = x - 1;
    row.xp = x + 1;
    return row;
}

INLINE int col_at(Stencil s, int dx) { return dx == 0 ? s.x : (dx > 0 ? s.xp : s.xm); }
INLINE REAL phi_at(Stencil s, int dy, int dx) {
    return (dy == 0 ? s.phi_c : (dy > 0 ? s.phi_p : s.phi_m))[col_at(s, dx)];
}
INLINE RowPlanes planes_at(Stencil s, int dy) { return dy == 0 ? s.fc : (dy > 0 ? s.fp : s.fm); }

/* index in its row's planes of direction i's population pulled into the node: from (y - cy_i, x - cx_i) */
INLINE size_t pulled(Stencil s, int i) { return (size_t)i * planes_at(s, -cy[i]).plane + col_at(s, -cx[i]); }

/* grad phi = 3 sum_i w_i c_i phi(x + c_i) */
INLINE void colour_gradient(Stencil s, REAL *gx, REAL *gy) {
    REAL ax = 0, ay = 0;
#pragma GCC unroll 9
    for (int i = 1; i < 9; i++) {
        REAL p = phi_at(s, cy[i], cx[i]);
        ax += R(3.0) * w[i] * cx[i] * p;
        ay += R(3.0) * w[i] * cy[i] * p;
    }
    *gx = ax;
    *gy = ay;
}

INLINE REAL inverse_norm(REAL g2) { return g2 > R(1e-12) ? R(1) / SQRT(g2) : R(0); }

/* ------------------------------------------------------------------------------------ moments */
/* What the collision of a row takes from its pulled populations, kept from when the moments of the row
 * were summed (a few rows earlier, so the populations are pulled once a step): f_i = fR_i + fB_i, rho and
 * each colour's mass (TO_MASS, the sums in the order of the Taichi kernels). One row of a thread's ring
 * of H + 1 rows; entries x = 0 .. nx - 1 (only the fluid nodes' are used). */
typedef struct {
    REAL *f; /* 9 planes, plane i at f + i * stride */
    REAL *rho;
    MASS *mass_R, *mass_B;
    size_t stride;
} Pulled;

/* The pulled rows' entry x lies RING_SHIFT entries on, so that x = 1, where the interior runs mostly start,
 * starts a line as it does in the lattice (pitch): a vector loop over a run then stores whole lines (a store
 * across two lines costs two). One pulled row: 10 REAL planes and 2 MASS planes of stride nx + RING_SHIFT
 * rounded up to 16. */
#define RING_SHIFT (64 / (int)sizeof(REAL) - 1)
INLINE size_t pulled_stride(int nx) { return ((size_t)nx + RING_SHIFT + 15) / 16 * 16; }
INLINE size_t pulled_row_bytes(int nx) { return pulled_stride(nx) * (10 * sizeof(REAL) + 2 * sizeof(MASS)); }

/* row k of a ring of pulled rows starting at block (64-byte aligned) */
INLINE Pulled pulled_row(void *block, int k, int nx) {
    size_t stride = pulled_stride(nx);
    char *base = (char *)block + k * pulled_row_bytes(nx);
    MASS *masses = (MASS *)(base + 10 * stride * sizeof(REAL));
    Pulled p = {(REAL *)base + RING_SHIFT, (REAL *)base + 9 * stride + RING_SHIFT, masses + RING_SHIFT,
                masses + stride + RING_SHIFT, stride};
    return p;
}

INLINE void pull_node(Stencil s, Pulled p, REAL *red, REAL *blue) {
    REAL r = 0, b = 0;
    MASS mR = 0, mB = 0;
#pragma GCC unroll 9
    for (int i = 0; i < 9; i++) {
        RowPlanes q = planes_at(s, -cy[i]);
        size_t k = pulled(s, i);
        REAL fr = q.red[k], fb = q.blue[k];
        r += fr;
        b += fb;
        mR += TO_MASS(fr);
        mB += TO_MASS(fb);
        p.f[i * p.stride + s.x] = fr + fb;
    }
    p.rho[s.x] = r + b;
    p.mass_R[s.x] = mR;
    p.mass_B[s.x] = mB;
    *red = r;
    *blue = b;
}

/* phi of a node the vector loops do not take: pulled with wrap (fluid), imposed (walls, inlets) or from
 * its own populations (outlet); rho = 1 at walls, an inlet's is left alone (see lb_update_moments) */
static void edge_moments(const Lattice *L, Stencil s, REAL *phi, Pulled p) {
    size_t n = (size_t)s.y * L->nx + s.x;
    int kind = L->flag[n];
    REAL r = 0, b = 0;
    if (kind == KIND_SOLID) {
        phi[s.x] = L->wall_phi;
        p.rho[s.x] = R(1);
        return;
    }
    if (kind == KIND_INLET) {
        phi[s.x] = L->inlet_phi[n];
        return;
    }
    if (kind == KIND_OUTLET) {
        for (int i = 0; i < 9; i++) {
            r += s.fc.red[(size_t)i * s.fc.plane + s.x];
            b += s.fc.blue[(size_t)i * s.fc.plane + s.x];
        }
        p.rho[s.x] = r + b;
    } else {
        pull_node(s, p, &r, &b);
    }
    phi[s.x] = (r - b) / (r + b);
}

/* phi of unwrapped row yy into the row array phi (nx) and its pulled populations into p */
static void row_moments(const Rows *v, int yy, REAL *phi, Pulled p) {
    const Lattice l = *v->L; /* a local copy: no store in the loops can change its pointers */
    PhiRows none = {phi, 1, l.nx};
    Stencil row = stencil(v, none, yy, 0);
    int y = row.y, edge = y == 0 || y == l.ny - 1;
    if (!edge) {
        /* an interior column is fluid or wall (inlets and outlets are edge columns): walls first, then the
         * fluid runs pulled (a wall's populations are never pulled: the tapered channel is half walls) */
        for (int x = 1; x < l.nx - 1; x++) {
            phi[x] = l.wall_phi;
            p.rho[x] = R(1);
        }
        for (int k = l.run_start[y]; k < l.run_start[y + 1]; k++) {
#pragma omp simd
            for (int x = l.runs[2 * k]; x < l.runs[2 * k + 1]; x++) {
                REAL r, b;
                pull_node(interior(row, x), p, &r, &b);
                phi[x] = (r - b) / (r + b);
            }
        }
        if (l.flag[(size_t)y * l.nx + l.nx - 1] == KIND_OUTLET) /* its left neighbour is not in the runs */
            edge_moments(&l, stencil(v, none, yy, l.nx - 2), phi, p);
    }
    for (int x = 0; x < l.nx; x += edge ? 1 : l.nx - 1) edge_moments(&l, stencil(v, none, yy, x), phi, p);
}

/* ------------------------------------------------------------------------------- near contact */
/* Per-thread scratch of the near-contact search over one row's interface nodes (nx entries each). */
typedef struct {
    REAL *contact, *p0, *nxu, *nyu, *pmin;
    int32_t *x, *state;
} Search;

/* The march of contact_row, k = 1 .. h_min, of its m interface nodes (w.state 0 marching, 1 hit, -1 stopped);
 * walls: whether any of the rows it can reach has a wall (a compile-time constant) */
INLINE void march_rays(const Lattice *L, PhiRows g, int y, int H, Search w, int m, const int32_t *phi_at_dy,
                       const int32_t *solid_at_dy, int walls) {
    const int32_t *solid = L->solid;
    int nx = L->nx;
    for (int k = 1; k <= L->h_min; k++) {
#pragma omp simd
        for (int j = 0; j < m; j++) {
            if (w.state[j] != 0) continue;
            int x = w.x[j];
            int xs = (int)ROUND(x - k * w.nxu[j]), dy = (int)ROUND(y - k * w.nyu[j]) - y; /* |dy| <= h_min <= H */
            xs += xs < 0 ? nx : (xs >= nx ? -nx : 0);
            int inside = (unsigned)xs < (unsigned)nx && dy >= -H && dy <= H;
            int at = inside ? dy + H : H, col = inside ? xs : x;
            if (!inside || (walls && solid[solid_at_dy[at] + col])) {
                w.state[j] = -1;
                continue;
            }
            REAL p = g.rows[phi_at_dy[at] + col], p0 = w.p0[j];
            REAL pmin = p < w.pmin[j] ? p : w.pmin[j];
            w.pmin[j] = pmin;
            if (pmin < p0 - R(0.1) && p > p0) w.state[j] = 1;
        }
    }
}

/* contact[x] for every node of row y: A_h where the repulsion acts, else 0 (a REAL, not a byte: a byte
 * in the collision's vector loop would make it 32 lanes wide).
 *
 * The search of kernels.py (Lattice.in_near_contact), for all of the row's interface nodes at once:
 * from an interface node (fluid, |phi| < 0.9, |grad phi|^2 > 1e-6) march to x - k n, k = 1..h_min,
 * n = grad phi/|grad phi| (nearest node); a wall stops the march; a hit is phi first dropping 0.1
 * below phi(x), then climbing back above it. The nodes march in step, k by k, each k one vector
 * loop over them (state 0 marching, 1 hit, -1 stopped), so the gathers along the rays vectorise. */
static void contact_row(const Lattice *L, PhiRows g, int y, int H, Search w) {
    int nx = L->nx, ny = L->ny, m = 0; /* y: the unwrapped row (the ring's rows are by unwrapped row) */
    const REAL *restrict phi = phi_row(g, y);
    const int8_t *restrict flag = L->flag + (size_t)modulo(y, ny) * nx;
    int32_t phi_at_dy[2 * H + 1], solid_at_dy[2 * H + 1]; /* offsets of the rows y + dy in ring and lattice */
    for (int d = -H; d <= H; d++) {
        phi_at_dy[d + H] = (int32_t)(phi_row(g, y + d) - g.rows);
        solid_at_dy[d + H] = modulo(y + d, ny) * nx;
    }
    for (int x = 0; x < nx; x++) w.contact[x] = R(0);
    int x = 0;
#if defined(__AVX512BW__) && defined(__AVX512VL__) && REAL_BYTES == 4
    /* the interface nodes of 16 columns at a time, by a mask and a compressed store (GCC does not vectorise
     * the compaction below, and this scan was most of the search's time) */
    const __m512i lanes = _mm512_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    for (; x + 16 <= nx; x += 16) {
        __mmask16 k = _mm512_cmp_ps_mask(_mm512_abs_ps(_mm512_loadu_ps(phi + x)), _mm512_set1_ps(0.9f), _CMP_LT_OQ);
        k &= _mm_cmpeq_epi8_mask(_mm_loadu_si128((const __m128i *)(flag + x)), _mm_set1_epi8(KIND_FLUID));
        if (k) {
            /* compressed in a register, then stored whole (m <= x: the 16 entries stay inside w.x): a
             * compressing store to memory is microcoded on AMD's Zen 4, tens of times slower */
            _mm512_storeu_si512(w.x + m, _mm512_maskz_compress_epi32(k, _mm512_add_epi32(lanes, _mm512_set1_epi32(x))));
            m += __builtin_popcount(k);
        }
    }
#endif
    for (; x < nx; x++)
        if (flag[x] == KIND_FLUID && FABS(phi[x]) < R(0.9)) w.x[m++] = x;
    Stencil row = phi_stencil(L, g, y, 0);
#pragma omp simd
    for (int j = 0; j < m; j++) {
        int x = w.x[j];
        Stencil s = interior(row, x);
        s.xm = x == 0 ? nx - 1 : x - 1;
        s.xp = x == nx - 1 ? 0 : x + 1;
        REAL gx, gy;
        colour_gradient(s, &gx, &gy);
        REAL g2 = gx * gx + gy * gy, ig = inverse_norm(g2), nxu = gx * ig, nyu = gy * ig;
        w.p0[j] = w.pmin[j] = phi[x];
        w.nxu[j] = nxu;
        w.nyu[j] = nyu;
        /* a non-finite normal (the run has blown up) does not march */
        w.state[j] = g2 > R(1e-6) && FABS(nxu) <= R(1) && FABS(nyu) <= R(1) ? 0 : -1;
    }
    /* a wall stops a ray: where rows y - H .. y + H have none (most of a channel's rows), the march looks
     * for none (one gather a step of the march instead of two) */
    int walls = 0;
    for (int d = -H; d <= H; d++) walls |= L->row_walls[modulo(y + d, L->ny)] != 0;
    if (walls)
        march_rays(L, g, y, H, w, m, phi_at_dy, solid_at_dy, 1);
    else
        march_rays(L, g, y, H, w, m, phi_at_dy, solid_at_dy, 0);
    for (int j = 0; j < m; j++)
        if (w.state[j] == 1) w.contact[w.x[j]] = L->A_h;
}

/* ------------------------------------------------------------------------------------- forces */
/* uniform + per-node force + near-contact repulsion A_h grad phi where the search hit (repel = A_h there) */
INLINE void body_force(const Lattice *L, size_t n, REAL repel, REAL gx, REAL gy, int force_field, int repulsion,
                       REAL *Fx, REAL *Fy) {
    REAL fx = L->bfx, fy = L->bfy;
    if (force_field) {
        fx += L->force_x[n];
        fy += L->force_y[n];
    }
    if (repulsion) {
        fx += repel * gx;
        fy += repel * gy;
    }
    *Fx = fx;
    *Fy = fy;
}

/* ---------------------------------------------------------------------------------- collision */
/* BGK + Guo + perturbation + recolouring of the pulled populations pu, write both colours to the node's
 * own entries, s.fc (kernels.py: fluid_node); u, where not NULL, takes the node's velocity. bulk: a node with
 * no colour gradient and no force (collide_runs), whose update leaves out the terms that vanish there. */
INLINE void fluid_node(const Lattice *L, Pulled pu, Stencil s, const REAL *contact, int force_field, int repulsion,
                       int viscosity_ratio, REAL *u, int bulk) {
    size_t N = s.fc.plane, n = (size_t)s.y * L->nx + s.x, m = s.x;
    REAL f[9];
#pragma GCC unroll 9
    for (int i = 0; i < 9; i++) f[i] = pu.f[i * pu.stride + s.x];
    /* each colour's mass, less its moving populations as they are written */
    MASS rest_R = pu.mass_R[s.x], rest_B = pu.mass_B[s.x];
    REAL r = pu.rho[s.x], p = s.phi_c[s.x]; /* rho and phi as the moments have them */
    /* bulk: no colour gradient and no force (collide_runs), so inv_g = 0 and F = 0 */
    REAL gx = 0, gy = 0, g2 = 0, inv_g = 0, Fx = 0, Fy = 0;
    if (!bulk) {
        colour_gradient(s, &gx, &gy);
        g2 = gx * gx + gy * gy;
        inv_g = inverse_norm(g2);
        body_force(L, n, repulsion ? contact[s.x] : R(0), gx, gy, force_field, repulsion, &Fx, &Fy);
    }
    REAL jx = f[1] - f[3] + f[5] - f[6] - f[7] + f[8];
    REAL jy = f[2] - f[4] + f[5] + f[6] - f[7] - f[8];
    REAL inv_r = R(1) / r;
    REAL ux = (jx + R(0.5) * Fx) * inv_r, uy = (jy + R(0.5) * Fy) * inv_r;
    if (u) { /* for an outlet to its right only: the read-out recomputes u (lb_update_moments) */
        u[0] = ux;
        u[1] = uy;
    }
    /* omega = 1/tau, 1/nu = a_nu + b_nu phi, tau = 3 nu + 1/2 */
    REAL omega = viscosity_ratio ? R(1) / (R(3) / (L->a_nu + L->b_nu * p) + R(0.5)) : L->omega0;
    /* one pass over the direction pairs (i, opposite(i)), which share the even parts:
     * BGK toward f^eq(rho, u); Guo forcing S_i = (1 - omega/2) w_i [3 (c_i - u).F + 9 (c_i.u)(c_i.F)]
     * (zero where F = 0); the perturbation (A'/2)|g| [w_i (c_i.g)^2/|g|^2 - B_i], A' = A tau_interface/tau(phi);
     * the recolouring. The last two vanish where inv_g = 0 (no interface), leaving each colour its share cR.
     * The rest populations are not collided: each colour's is the remainder of its mass (below). */
    REAL usq = R(1.5) * (ux * ux + uy * uy);
    REAL guo = R(1) - R(0.5) * omega, uF3 = R(3) * (ux * Fx + uy * Fy);
    REAL cR = FROM_MASS(rest_R) * inv_r;
    REAL g = g2 * inv_g;
    REAL half_A = R(0.5) * L->A * (viscosity_ratio ? L->tau_interface * omega : R(1));
    REAL seg = L->beta * R(0.25) * r * (R(1) - p * p) * inv_g;
#pragma GCC unroll 4
    for (int k = 0; k < 4; k++) {
        int i = pair_i[k], o = pair_o[k];
        REAL cu = cx[i] * ux + cy[i] * uy, wr = w[i] * r;
        REAL even = wr * (R(1) + R(4.5) * cu * cu - usq), odd = R(3) * wr * cu;
        REAL fi = f[i] + omega * (even + odd - f[i]), fo = f[o] + omega * (even - odd - f[o]);
        REAL rec = 0;
        if (!bulk) {
            REAL cF = cx[i] * Fx + cy[i] * Fy, gw = guo * w[i];
            REAL even_s = gw * (R(9) * cu * cF - uF3), odd_s = R(3) * gw * cF;
            fi += even_s + odd_s;
            fo += even_s - odd_s;
            REAL cg = cx[i] * gx + cy[i] * gy;
            REAL pert = half_A * (w[i] * cg * cg * inv_g - bw[i] * g);
            rec = seg * w[i] * inv_norm[i] * cg;
            fi += pert;
            fo += pert;
        }
        REAL fri = cR * fi + rec, fro = cR * fo - rec;
        REAL fbi = fi - fri, fbo = fo - fro;
        s.fc.red[i * N + m] = fri;
        s.fc.blue[i * N + m] = fbi;
        s.fc.red[o * N + m] = fro;
        s.fc.blue[o * N + m] = fbo;
        rest_R -= TO_MASS(fri) + TO_MASS(fro);
        rest_B -= TO_MASS(fbi) + TO_MASS(fbo);
    }
    /* each colour's rest population is what its moving ones leave of the colour's mass */
    s.fc.red[m] = FROM_MASS(rest_R);
    s.fc.blue[m] = FROM_MASS(rest_B);
}

/* pressure outlet: equilibrium at outlet_rho with the velocity (ux, uy) and colour of the left neighbour */
static void outlet_node(const Lattice *L, Stencil s, REAL ux, REAL uy) {
    size_t N = s.fc.plane, m = s.x;
    REAL r = L->outlet_rho, cR = R(0.5) * (R(1) + s.phi_c[s.x - 1]);
    REAL usq = R(1.5) * (ux * ux + uy * uy);
    for (int i = 0; i < 9; i++) {
        REAL cu = cx[i] * ux + cy[i] * uy;
        REAL feq = w[i] * r * (R(1) + R(3) * cu + R(4.5) * cu * cu - usq);
        s.fc.red[i * N + m] = cR * feq;
        s.fc.blue[i * N + m] = feq - cR * feq;
    }
}

/* ------------------------------------------------------------------------------------ prefetch */
/* While row y collides, the lines of the row the next row's moments pull first (row y + H + 2: the rows
 * y + H and y + H + 1 they pull too were pulled before) are fetched into L2, a few between every CHUNK
 * nodes of the collision, so that the fetch from L3 overlaps the collision's arithmetic, where the moments
 * used to wait for it (about 4 ns a node on one thread): the step ran 1.02-1.07x (simple) and 1.10-1.15x
 * (tapered, whose lattice lives in DRAM) of the step without it (BENCHMARKS.md). Into L2, not L1
 * (_MM_HINT_T0 ran 0.87x: the row is 61 KB, twice L1); one row ahead (two ran no faster). Line-major:
 * line j of all 18 planes, then line j + 1, the order the moments read them in. */
#define PLANES 18
#define LINE (64 / (int)sizeof(REAL))
#define CHUNK 64

typedef struct {
    const REAL *plane[PLANES]; /* the first line of the row's span in each plane */
    int lines, j;              /* lines of the span; the next to fetch: line j of every plane */
} Prefetch;

/* the next n lines of every plane */
INLINE void prefetch_lines(Prefetch *p, int n) {
#if defined(__SSE__)
    for (; n > 0 && p->j < p->lines; n--, p->j++) {
#pragma GCC unroll 18
        for (int k = 0; k < PLANES; k++) _mm_prefetch((const char *)(p->plane[k] + (size_t)p->j * LINE), _MM_HINT_T1);
    }
#else
    (void)p;
    (void)n;
#endif
}

/* the lines the moments of domain row y pull from unwrapped row r: its runs' span, one column either side
 * (none for an edge row, which edge_moments pulls) */
static Prefetch prefetch_of(const Rows *v, int y, int r) {
    const Lattice *L = v->L;
    Prefetch p = {{0}, 0, 0};
    int k0 = L->run_start[y], k1 = L->run_start[y + 1];
    if (y == 0 || y == L->ny - 1 || k0 == k1) return p;
    int x0 = L->runs[2 * k0] - 1, x1 = L->runs[2 * k1 - 1] + 1;
    RowPlanes q = planes_of(v, r);
    for (int i = 0; i < PLANES; i++) {
        const REAL *at = (i < 9 ? q.red : q.blue) + (size_t)(i % 9) * q.plane + x0;
        p.plane[i] = (const REAL *)((uintptr_t)at & ~(uintptr_t)63);
    }
    p.lines = (x1 - x0) / LINE + 2; /* the span from the start of x0's line */
    return p;
}

/* the end of the chunk from node c: the next node x = 1 + CHUNK k (where a line of the lattice starts).
 * Chunks ending elsewhere changed which nodes the compiler's peeled iterations take, and their rounding. */
INLINE int chunk_end(int c, int end) {
    int e = ((c - 1) / CHUNK + 1) * CHUNK + 1;
    return e < end ? e : end;
}

/* 1 if any of the 16 flags from a is set (the flags are padded with 0 to a whole vector) */
INLINE int any_of_16(const int32_t *a) {
    int32_t any = 0;
#pragma omp simd reduction(| : any)
    for (int j = 0; j < 16; j++) any |= a[j];
    return any != 0;
}

/* Below this |grad phi|^2 at all of its nodes a 16-node vector is bulk (collide_runs): a quarter of
 * inverse_norm's threshold. The full node update sums the gradient again, in the order -ffast-math gives
 * it there, and near the bulk the sum cancels to a few float32 roundings (~1e-7 in |grad phi|), so the
 * margin keeps the bulk vectors where the full update finds no gradient either. */
#define GRADIENT_FLOOR R(0.25e-12)

/* nodes a .. b - 1 of row y (interior, fluid), in chunks with prefetches between them */
INLINE void collide_span(const Lattice *l, Pulled pu, Stencil row, const REAL *contact, int a, int b,
                         int force_field, int repulsion, int viscosity_ratio, int bulk, Prefetch *pf) {
    for (int c = a, e; c < b; c = e) {
        e = chunk_end(c, b);
#pragma omp simd
        for (int x = c; x < e; x++)
            fluid_node(l, pu, interior(row, x), contact, force_field, repulsion, viscosity_ratio, NULL, bulk);
        prefetch_lines(pf, CHUNK / LINE); /* the lines a chunk of the row spans: the moments keep pace */
    }
}

/* Row y's fluid runs, with the three switches as compile-time constants. Where no force acts, a run goes in
 * 16-node vectors from its first node, and each stretch of like vectors is one vector loop: a bulk vector
 * (no colour gradient at any node: |grad phi|^2 <= GRADIENT_FLOOR, so inv_g = 0 and no repulsion) takes the
 * node update without the terms that vanish there (Guo's, the perturbation, the recolouring but each
 * colour's share), 0.58 of the full update's instructions. The populations are the full update's, to the
 * rounding of sums done in another order (tests/test_lbm_native.py). Most of a channel's vectors are bulk
 * (BENCHMARKS.md). The flags go in the search's scratch, free once the contact is out. Returns the bulk nodes. */
INLINE int collide_runs(const Lattice *L, Pulled pu, Stencil row, Search w, int force_field, int repulsion,
                        int viscosity_ratio, Prefetch *pf) {
    const Lattice l = *L; /* a local copy: no store in the loops can change its pointers */
    int32_t *gradient = w.state; /* 1 where |grad phi|^2 > GRADIENT_FLOOR, nx + 16 entries */
    int bulk_allowed = l.bulk_update && !force_field && l.bfx == R(0) && l.bfy == R(0), bulk_nodes = 0;
    for (int k = l.run_start[row.y]; k < l.run_start[row.y + 1]; k++) {
        int x0 = l.runs[2 * k], x1 = l.runs[2 * k + 1];
        int32_t *at = gradient - x0;
        if (!bulk_allowed) { /* a force acts (or bulk_update is off): every vector takes the full update */
            collide_span(&l, pu, row, w.contact, x0, x1, force_field, repulsion, viscosity_ratio, 0, pf);
            continue;
        }
#pragma omp simd
        for (int x = x0; x < x1; x++) {
            REAL gx, gy;
            colour_gradient(interior(row, x), &gx, &gy);
            at[x] = gx * gx + gy * gy > GRADIENT_FLOOR;
        }
        for (int x = x1; x < x1 + 16; x++) at[x] = 0;
        for (int a = x0, b; a < x1; a = b) {
            int bulk = !any_of_16(at + a);
            for (b = a + 16; b < x1 && !any_of_16(at + b) == bulk; b += 16) {}
            b = b < x1 ? b : x1;
            if (bulk) {
                bulk_nodes += b - a;
                collide_span(&l, pu, row, w.contact, a, b, 0, 0, viscosity_ratio, 1, pf);
            } else {
                collide_span(&l, pu, row, w.contact, a, b, force_field, repulsion, viscosity_ratio, 0, pf);
            }
        }
    }
    return bulk_nodes;
}

/* Collide unwrapped row yy (its pulled populations pu, the contact in w); returns its bulk nodes */
static int collide_row(const Rows *v, PhiRows g, Pulled pu, int yy, Search w, int ff, int rep, int visc,
                       Prefetch *pf) {
    const Lattice *L = v->L;
    const REAL *contact = w.contact;
    Stencil row = stencil(v, g, yy, 0);
    int bulk;
    switch (ff * 4 + rep * 2 + visc) {
        case 0: bulk = collide_runs(L, pu, row, w, 0, 0, 0, pf); break;
        case 1: bulk = collide_runs(L, pu, row, w, 0, 0, 1, pf); break;
        case 2: bulk = collide_runs(L, pu, row, w, 0, 1, 0, pf); break;
        case 3: bulk = collide_runs(L, pu, row, w, 0, 1, 1, pf); break;
        case 4: bulk = collide_runs(L, pu, row, w, 1, 0, 0, pf); break;
        case 5: bulk = collide_runs(L, pu, row, w, 1, 0, 1, pf); break;
        case 6: bulk = collide_runs(L, pu, row, w, 1, 1, 0, pf); break;
        default: bulk = collide_runs(L, pu, row, w, 1, 1, 1, pf); break;
    }
    int y = row.y, edge = y == 0 || y == L->ny - 1, nx = L->nx;
    const int8_t *flag = L->flag + (size_t)y * nx;
    REAL u[2]; /* the u of the last edge node: an outlet's left neighbour's, where the outlet takes it */
    for (int x = 0; x < nx; x += edge ? 1 : nx - 1) /* the nodes of the edge rows and columns */
        if (flag[x] == KIND_FLUID) fluid_node(L, pu, stencil(v, g, yy, x), contact, ff, rep, visc, u, 0);
    if (flag[nx - 1] == KIND_OUTLET) { /* it reads the u of its left neighbour, which the runs leave out */
        size_t left = (size_t)y * nx + nx - 2;
        if (flag[nx - 2] != KIND_FLUID) { /* a wall: the read-out's u */
            u[0] = L->ux[left];
            u[1] = L->uy[left];
        } else if (!edge) {
            fluid_node(L, pu, stencil(v, g, yy, nx - 2), contact, ff, rep, visc, u, 0);
        }
        outlet_node(L, stencil(v, g, yy, nx - 1), u[0], u[1]);
    }
    return bulk;
}

/* A block of rows [y0, y1) is stepped S = 1 or 2 time steps in place. Each stage s = 0 .. S - 1 of a
 * sweep is one time step: it sums the moments of row m (pulling rows m - 1 .. m + 1 of the stage before's
 * output) into its ring, H rows ahead of the row r = m - H it collides, whose output overwrites its input:
 * nothing pulls that row's input any more. Stage s + 1 follows stage s LAG = H + 2 rows behind: its
 * moments of row m pull rows up to m + 1, whose links (which read rows up to m + 2) stage s applied just
 * after colliding row m + 2 (row_links; the last stage's links are lb_step's, over the whole lattice).
 * So the lattice is read from memory once for S time steps.
 *
 * The neighbouring blocks' threads write the rows round the block, so before any thread writes each thread
 * copies those it reads into its ghost rows: stage s collides rows [y0 - (S - 1 - s) LAG, y1 + (S - 1 - s)
 * LAG), the outer ones in the ghost rows (the neighbours step them too: the halo is computed twice), and
 * the first stage reads (S - 1) LAG + H + 1 rows either side of the block. Every row is updated as one
 * thread's step would update it: the populations are those of S single steps (tests/test_lbm_native.py). */
#define LAG(H) ((H) + 2)
INLINE int ghost_rows(int S, int H) { return (S - 1) * LAG(H) + H + 1; }

/* a stage's rings: phi of rows r - H .. r + H (2 H + 1 rows, by unwrapped row) and the pulled populations
 * of rows r .. r + H (H + 1 rows) */
typedef struct {
    PhiRows phi;
    void *pulled;
} Stage;

INLINE size_t stage_bytes(int H, int nx) {
    return sizeof(REAL) * (size_t)(2 * H + 1) * nx + (size_t)(H + 1) * pulled_row_bytes(nx);
}
INLINE Stage stage_of(char *block, int H, int nx) {
    Stage st = {{(REAL *)block, 2 * H + 1, nx}, block + sizeof(REAL) * (size_t)(2 * H + 1) * nx};
    return st;
}

/* The ghost rows' planes: 2 ghost rows each, node x = 1 of every row at the start of a line (as in the
 * lattice: native_lattice.row_pitch), the planes PLANE_SHIFT lines apart modulo 64 like the lattice's
 * (native_lattice.plane_stride: any two planes' rows then fall in different sets of the L1 cache) */
#define PLANE_SHIFT 39
INLINE size_t ghost_plane(int ghost, int pitch) {
    size_t lines = ((size_t)2 * ghost * pitch + LINE - 1 + LINE - 1) / LINE;
    return (lines + (size_t)((PLANE_SHIFT - (long)(lines % 64) + 64) % 64)) * LINE;
}
INLINE size_t ghost_bytes(int ghost, int pitch) { return sizeof(REAL) * PLANES * ghost_plane(ghost, pitch); }

/* the block [y0, y1) with its ghost rows in the scratch at `at` (ghost_bytes) */
INLINE Rows block_rows(const Lattice *L, int src, int y0, int y1, int ghost, char *at) {
    size_t gp = ghost_plane(ghost, L->pitch);
    REAL *R = (REAL *)at + LINE - 1; /* node x = 1 of ghost row 0 starts a line */
    Rows v = {L, src, y0, y1, ghost, R, R + 9 * gp, gp};
    return v;
}

/* the ghost rows copied from the lattice (before any thread writes) */
static void copy_ghosts(const Rows *v) {
    const Lattice *L = v->L;
    for (int k = 0; k < 2 * v->ghost; k++) {
        int yy = k < v->ghost ? v->y0 - v->ghost + k : v->y1 + k - v->ghost;
        size_t from = (size_t)modulo(yy, L->ny) * L->pitch, to = (size_t)k * L->pitch;
        for (int i = 0; i < 9; i++) {
            memcpy(v->ghost_R + i * v->ghost_plane + to, L->fR[v->src] + (size_t)i * L->plane + from,
                   sizeof(REAL) * L->pitch);
            memcpy(v->ghost_B + i * v->ghost_plane + to, L->fB[v->src] + (size_t)i * L->plane + from,
                   sizeof(REAL) * L->pitch);
        }
    }
}

/* the row the links of row ys reach to (yf = ys + c_j, |c_jy| <= 1; ny >= 3), unwrapped like yy */
INLINE int linked_row(int yy, int ys, int yf, int ny) {
    int d = yf - ys;
    return yy + (d > 1 ? d - ny : (d < -1 ? d + ny : d));
}

/* The wall links (walls) and the inlet links (inlets) of unwrapped row yy: bounce-back, the populations a fluid
 * node sent into a wall or inlet node given back to it (an inlet's with its share of the inflow added).
 * Between a sweep's stages (sweep_block) and over the whole lattice after its last (lb_step): one compiled
 * body for both (noinline), so that the rounding of the inlet's sums is the same in both and two steps in a
 * sweep give the populations of one and one. */
__attribute__((noinline)) static void row_links(const Rows *v, int yy, int walls, int inlets) {
    const Lattice *L = v->L;
    int ny = L->ny, y = modulo(yy, ny);
    RowPlanes s = planes_of(v, yy);
    for (int k = walls ? L->link_start[y] : 0; k < (walls ? L->link_start[y + 1] : 0); k++) {
        const int32_t *l = L->links + 6 * k;
        RowPlanes f = planes_of(v, linked_row(yy, l[0], l[3], ny));
        size_t a = (size_t)l[2] * s.plane + l[1], b = (size_t)l[5] * f.plane + l[4];
        s.red[a] = f.red[b];
        s.blue[a] = f.blue[b];
    }
    for (int k = inlets ? L->inlet_link_start[y] : 0; k < (inlets ? L->inlet_link_start[y + 1] : 0); k++) {
        const int32_t *l = L->inlet_links + 8 * k;
        size_t node = (size_t)l[0] * L->nx + l[1];
        RowPlanes f = planes_of(v, linked_row(yy, l[0], l[3], ny));
        size_t a = (size_t)l[2] * s.plane + l[1], b = (size_t)l[5] * f.plane + l[4];
        REAL cu = l[6] * L->inlet_ux[node] + l[7] * L->inlet_uy[node];
        REAL m = L->inlet_share[k] * cu; /* rho0 = 1 */
        REAL mR = R(0.5) * (R(1) + L->inlet_phi[node]) * m;
        s.red[a] = f.red[b] + mR;
        s.blue[a] = f.blue[b] + (m - mR);
    }
}

/* S time steps of the block v (after copy_ghosts), stage s with the rings stage[s] */
static void sweep_block(const Rows *v, int S, int H, Stage *stage, Search w, int ff, int rep, int visc) {
    const Lattice *L = v->L;
    int nx = L->nx, lag = LAG(H);
    double clock = omp_get_wtime();
    for (int a = v->y0 - (S - 1) * lag - 2 * H; a < v->y1 + (S - 1) * lag; a++) {
        for (int s = 0; s < S; s++) {
            int lo = v->y0 - (S - 1 - s) * lag, hi = v->y1 + (S - 1 - s) * lag; /* the rows stage s collides */
            int r = a - s * lag, m = r + H;
            Stage st = stage[s];
            if (m >= lo - H && m < hi + H)
                row_moments(v, m, phi_row(st.phi, m), pulled_row(st.pulled, modulo(m, H + 1), nx));
            if (r < lo || r >= hi) continue;
            if (rep) contact_row(L, st.phi, r, H, w);
            /* the first stage's next moments pull row m + 2 first, from L3 or memory: fetched into L2 while
             * this row collides (a later stage's come from the stage before, a few rows earlier) */
            Prefetch pf = {{0}, 0, 0};
            if (s == 0 && m + 1 < hi + H) pf = prefetch_of(v, modulo(m + 1, L->ny), m + 2);
            int bulk = collide_row(v, st.phi, pulled_row(st.pulled, modulo(r, H + 1), nx), r, w, ff, rep, visc, &pf);
            prefetch_lines(&pf, pf.lines); /* what the collision left */
            if (s < S - 1 && r - 1 > lo && r - 1 < hi - 1) row_links(v, r - 1, 1, 1); /* the rows stage s + 1 pulls */
            if (s == S - 1) L->bulk_nodes[r] = bulk; /* r: a row of the block */
        }
        int r = a - (S - 1) * lag; /* the row the last stage collided: the time since, its cost */
        double now = omp_get_wtime();
        if (r >= v->y0) L->row_cost[r] += 0.25 * (now - clock - L->row_cost[r]);
        clock = now;
    }
}

/* Rows split into blocks of equal cost (split[b] .. split[b + 1]), each of at least one row: the rows'
 * costs differ (walls cost next to nothing, interfaces most) and so may the cores' speeds, and the step
 * waits for its slowest block. Before any cost is measured, blocks of equal rows. Which thread updates
 * a row changes nothing in it (tests/test_lbm_native.py), so the split may follow the timings. */
static void balance_rows(const Lattice *L, int blocks, int *split) {
    int ny = L->ny;
    double total = 0;
    for (int y = 0; y < ny; y++) total += L->row_cost[y];
    split[0] = 0;
    split[blocks] = ny;
    double sum = 0;
    for (int b = 1, y = 0; b < blocks; b++) {
        double goal = total * b / blocks;
        while (y < ny && sum + L->row_cost[y] <= goal) sum += L->row_cost[y++];
        int at = total > 0 ? y : b * ny / blocks;
        int lo = split[b - 1] + 1, hi = ny - (blocks - b); /* room for one row in each block */
        split[b] = at < lo ? lo : (at > hi ? hi : at);
    }
}

/* -------------------------------------------------------------------------------- bounce-back */
/* The links of every row, shared by the threads of the enclosing parallel region (orphaned omp for; each link
 * writes its own entry), so that a step forks its threads once. */
static void all_links(const Lattice *L, int buf, int walls, int inlets) {
    Rows whole = {L, buf, 0, L->ny, 0, NULL, NULL, 0};
#pragma omp for schedule(static)
    for (int y = 0; y < L->ny; y++) row_links(&whole, y, walls, inlets);
}

void lb_bounce_back(const Lattice *L, int buf) {
#pragma omp parallel num_threads(L->threads)
    all_links(L, buf, 1, 0);
}

void lb_inlet_bounce_back(const Lattice *L, int buf) {
#pragma omp parallel num_threads(L->threads)
    {
        FLUSH_DENORMALS;
        all_links(L, buf, 0, 1);
        RESTORE_MODE;
    }
}

/* -------------------------------------------------------------------------------- entry points */
/* sizeof(Lattice): the Python side checks its ctypes mirror against it */
size_t lb_struct_size(void) { return sizeof(Lattice); }

/* The search's arrays of thread t in one block of SEARCH_ARRAYS arrays of search_stride entries per thread
 * (nx + 16 at least: collide_runs pads its flags in state to a whole vector). */
#define SEARCH_ARRAYS 7
INLINE size_t search_stride(int nx) { return pulled_stride(nx) + 16; }
INLINE Search search_of(void *block, int t, int nx) {
    size_t n = search_stride(nx);
    REAL *r = (REAL *)block + SEARCH_ARRAYS * n * t;
    Search s = {r, r + n, r + 2 * n, r + 3 * n, r + 4 * n, (int32_t *)(r + 5 * n), (int32_t *)(r + 6 * n)};
    return s;
}

/* S time steps (1 or 2) in one sweep over the rows, in place (sweep_block) */
static int sweep(const Lattice *L, int src, int force_field, int S) {
    int rep = L->A_h > R(0) && L->h_min > 0, visc = L->b_nu != R(0);
    int H = rep && L->h_min > 1 ? L->h_min : 1, ny = L->ny, nx = L->nx, ghost = ghost_rows(S, H);
    int blocks = L->threads < ny ? L->threads : ny; /* of rows, one a thread */
    int split[blocks + 1];
    balance_rows(L, blocks, split);
    /* a block's scratch: its ghost rows, then its stages' rings (all sizes whole lines) */
    size_t ghosts = (ghost_bytes(ghost, L->pitch) + 63) / 64 * 64, each = (stage_bytes(H, nx) + 63) / 64 * 64;
    size_t per_block = ghosts + S * each;
    char *blocks_scratch = scratch(per_block * blocks);
    void *searches = scratch(sizeof(REAL) * SEARCH_ARRAYS * search_stride(nx) * L->threads);
    if (blocks_scratch == NULL || searches == NULL) {
        free(blocks_scratch);
        free(searches);
        return -1;
    }
#pragma omp parallel num_threads(L->threads)
    {
        FLUSH_DENORMALS;
        /* each block's rows are in its own scratch; the same static schedule keeps them on one thread */
#pragma omp for schedule(static)
        for (int b = 0; b < blocks; b++) {
        Rows v = block_rows(L, src, split[b], split[b + 1], ghost, blocks_scratch + b * per_block);
        copy_ghosts(&v);
        }
        /* (the loop's barrier: every block's ghost rows copied before any row is written) */
#pragma omp for schedule(static)
        for (int b = 0; b < blocks; b++) {
        char *at = blocks_scratch + b * per_block;
        Rows v = block_rows(L, src, split[b], split[b + 1], ghost, at);
        Stage stage[2];
        for (int s = 0; s < S; s++) stage[s] = stage_of(at + ghosts + s * each, H, nx);
        sweep_block(&v, S, H, stage, search_of(searches, omp_get_thread_num(), nx), force_field, rep, visc);
        }
        all_links(L, src, 1, 1); /* after the sweep's barrier: the fluid nodes' populations are in */
        RESTORE_MODE;
    }
    free(blocks_scratch);
    free(searches);
    return 0;
}

/* Whether two steps go in one sweep: where the domain has the 3 rows row_links needs and sweep_steps says so,
 * or (sweep_steps 0) where each thread has at least 4 times the rows either side of its block that a two-step
 * sweep copies and steps twice (ghost_rows): thinner blocks spend more on the halos than the second step saves
 * (BENCHMARKS.md). */
static int two_steps(const Lattice *L) {
    int rep = L->A_h > R(0) && L->h_min > 0, H = rep && L->h_min > 1 ? L->h_min : 1;
    int blocks = L->threads < L->ny ? L->threads : L->ny;
    if (L->ny < 3 || L->sweep_steps == 1) return 0;
    return L->sweep_steps == 2 || L->ny / blocks >= 4 * ghost_rows(2, H);
}

/* `steps` (1 or 2) time steps, buffer src -> 1 - src each (the Python side passes the same planes for both:
 * the step is in place, see sweep_block), two in one sweep where two_steps says so; 0, or -1 if out of
 * memory (nothing written then). */
int lb_step(const Lattice *L, int src, int force_field, int steps) {
    if (steps >= 2 && two_steps(L)) return sweep(L, src, force_field, 2);
    for (int k = 0; k < steps; k++)
        if (sweep(L, src, force_field, 1)) return -1;
    return 0;
}

/* u = (sum_i c_i f_i + F/2)/rho of the pulled populations (kernels.py: velocity_node) */
static void velocity_node(const Lattice *L, Stencil s, const REAL *contact, int force_field, int rep) {
    size_t n = (size_t)s.y * L->nx + s.x;
    int kind = L->flag[n];
    if (kind == KIND_INLET) {
        L->ux[n] = L->inlet_ux[n];
        L->uy[n] = L->inlet_uy[n];
    }
    if (kind != KIND_FLUID) return;
    REAL jx = 0, jy = 0;
    for (int i = 0; i < 9; i++) {
        RowPlanes q = planes_at(s, -cy[i]);
        size_t k = pulled(s, i);
        REAL a = q.red[k] + q.blue[k];
        jx += cx[i] * a;
        jy += cy[i] * a;
    }
    REAL gx, gy, Fx, Fy;
    colour_gradient(s, &gx, &gy);
    body_force(L, n, rep ? contact[s.x] : R(0), gx, gy, force_field, rep, &Fx, &Fy);
    REAL inv_r = R(1) / L->rho[n];
    L->ux[n] = (jx + R(0.5) * Fx) * inv_r;
    L->uy[n] = (jy + R(0.5) * Fy) * inv_r;
}

/* phi, rho and u of the populations in buffer src, for read-out (kernels.py: update_moments); 0, or -1 if
 * out of memory */
int lb_update_moments(const Lattice *L, int src, int force_field) {
    int ny = L->ny, nx = L->nx, rep = L->A_h > R(0) && L->h_min > 0;
    PhiRows g = {L->phi, ny, nx};
    Rows whole = {L, src, 0, ny, 0, NULL, NULL, 0}; /* no ghost rows: every row the lattice's */
    void *searches = scratch(sizeof(REAL) * SEARCH_ARRAYS * search_stride(nx) * L->threads);
    char *pulled_rows = scratch(pulled_row_bytes(nx) * L->threads);
    if (searches == NULL || pulled_rows == NULL) {
        free(searches);
        free(pulled_rows);
        return -1;
    }
#pragma omp parallel num_threads(L->threads)
    {
        FLUSH_DENORMALS;
#pragma omp for schedule(static)
        for (int y = 0; y < ny; y++) {
        Pulled p = pulled_row(pulled_rows, omp_get_thread_num(), nx);
        row_moments(&whole, y, L->phi + (size_t)y * nx, p);
        const int8_t *flag = L->flag + (size_t)y * nx;
        REAL *rho = L->rho + (size_t)y * nx;
        for (int x = 0; x < nx; x++)
            if (flag[x] != KIND_INLET) rho[x] = p.rho[x];
        }
#pragma omp for schedule(static)
        for (int y = 0; y < ny; y++) {
        Search search = search_of(searches, omp_get_thread_num(), nx);
        if (rep) contact_row(L, g, y, L->h_min, search);
        for (int x = 0; x < nx; x++) velocity_node(L, stencil(&whole, g, y, x), search.contact, force_field, rep);
        }
        RESTORE_MODE;
    }
    free(searches);
    free(pulled_rows);
    for (int y = 0; y < ny; y++) { /* outlets show their left neighbour's u, inlets the right one's rho */
        size_t first = (size_t)y * nx, last = first + nx - 1;
        if (L->flag[last] == KIND_OUTLET) {
            L->ux[last] = L->ux[last - 1];
            L->uy[last] = L->uy[last - 1];
        }
        if (L->flag[first] == KIND_INLET) L->rho[first] = L->rho[first + 1];
    }
    return 0;
}
