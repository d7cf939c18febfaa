/* One colour-gradient D2Q9 time step in C, vectorised along x: the CPU twin of lbm/kernels.py.
 *
 * The same model, the same fields (populations (Q, ny, nx) per colour and buffer, image order; the
 * planes plane entries apart, see native_lattice.plane_stride), the same node arithmetic as the Taichi
 * kernels: both call lbm/node_model.py's formulas (kernels.py's docstring states the model); what differs
 * is how the loops are laid out, because Taichi's CPU backend emits scalar code for a node update
 * (benchmarks/codegen.py):
 *
 * - one sweep over the rows does the whole step: each thread takes a block of rows and keeps the
 *   phase field of the rows around the one it collides in a small ring of rows, computing row
 *   y + H just before it collides row y (H = max(1, h_min): the colour gradient needs one row
 *   either side, the near-contact march h_min). Each population is pulled once: the moments of
 *   row y + H keep what the collision of that row will take (f_i = fR_i + fB_i, rho, each colour's
 *   mass) in a second ring of H + 1 rows, and phi never goes to memory; only fluid nodes
 *   are pulled;
 * - the step is in place, one buffer of populations (the Python side gives both buffer indices the
 *   same planes): a row's collision overwrites entries that nothing pulls any more, and each block
 *   of rows pulls the rows at its ends, which the neighbouring blocks write, before any thread writes
 *   (prepull_rows). Half the populations' memory, and at 850 x 250 (15 MB instead of 31) the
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
 *   populations) except at an outlet's left neighbour, whose u the outlet takes.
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
    int n_links, n_inlet_links;
    STEP_PARAMETER_MEMBERS /* REAL omega0; ... int h_min;: node_model.STEP_PARAMETERS, by native_build.preamble */
    int bulk_update; /* 1: bulk vectors take the short node update (collide_runs); 0: the full one everywhere */
} Lattice;

/* What a node computes from what it pulled, written once in lbm/node_model.py (the Taichi kernels call the
 * same formulas): inverse_norm, relaxation_rate, body_force, velocity, kinetic, equilibrium, node_factors,
 * pair_update, inlet_momentum. native_build puts their translation (lbm/node_codegen.py) in this line's place. */
#include "node_model.h"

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

/* What a node's update reads: its row y and column x, the rows and columns either side (wrapped at
 * the domain's edges) and the phase field of rows y - 1, y, y + 1. */
typedef struct {
    int y, ym, yp, x, xm, xp;
    const REAL *phi_m, *phi_c, *phi_p;
} Stencil;

INLINE Stencil stencil(const Lattice *L, PhiRows g, int y, int x) {
    Stencil s = {y, y == 0 ? L->ny - 1 : y - 1, y == L->ny - 1 ? 0 : y + 1, x, x == 0 ? L->nx - 1 : x - 1,
                 x == L->nx - 1 ? 0 : x + 1, phi_row(g, y - 1), phi_row(g, y), phi_row(g, y + 1)};
    return s;
}

/* the same for an interior node, from precomputed rows (no wrap tests in the vector loops) */
INLINE Stencil interior(Stencil row, int x) {
    row.x = x;
    row.xm = x - 1;
    row.xp = x + 1;
    return row;
}

INLINE int row_at(Stencil s, int dy) { return dy == 0 ? s.y : (dy > 0 ? s.yp : s.ym); }
INLINE int col_at(Stencil s, int dx) { return dx == 0 ? s.x : (dx > 0 ? s.xp : s.xm); }
INLINE REAL phi_at(Stencil s, int dy, int dx) {
    return (dy == 0 ? s.phi_c : (dy > 0 ? s.phi_p : s.phi_m))[col_at(s, dx)];
}

/* index of the node's own populations in a plane */
INLINE size_t population(const Lattice *L, Stencil s) { return (size_t)s.y * L->pitch + s.x; }

/* index of direction i's population pulled into the node: from (y - cy_i, x - cx_i) */
INLINE size_t pulled(const Lattice *L, Stencil s, int i) {
    return (size_t)i * L->plane + (size_t)row_at(s, -cy[i]) * L->pitch + col_at(s, -cx[i]);
}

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

INLINE void pull_node(const Lattice *L, int src, Stencil s, Pulled p, REAL *red, REAL *blue) {
    REAL r = 0, b = 0;
    MASS mR = 0, mB = 0;
#pragma GCC unroll 9
    for (int i = 0; i < 9; i++) {
        size_t k = pulled(L, s, i);
        REAL fr = L->fR[src][k], fb = L->fB[src][k];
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
static void edge_moments(const Lattice *L, int src, Stencil s, REAL *phi, Pulled p) {
    size_t n = (size_t)s.y * L->nx + s.x, N = (size_t)L->plane;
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
        size_t m = population(L, s);
        for (int i = 0; i < 9; i++) {
            r += L->fR[src][i * N + m];
            b += L->fB[src][i * N + m];
        }
        p.rho[s.x] = r + b;
    } else {
        pull_node(L, src, s, p, &r, &b);
    }
    phi[s.x] = (r - b) / (r + b);
}

/* phi of domain row y into the row array phi (nx) and its pulled populations into p */
static void row_moments(const Lattice *L, int src, int y, REAL *phi, Pulled p) {
    const Lattice l = *L; /* a local copy: no store in the loops can change its pointers */
    PhiRows none = {phi, 1, l.nx};
    Stencil row = stencil(&l, none, y, 0);
    int edge = y == 0 || y == l.ny - 1;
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
                pull_node(&l, src, interior(row, x), p, &r, &b);
                phi[x] = (r - b) / (r + b);
            }
        }
        if (l.flag[(size_t)y * l.nx + l.nx - 1] == KIND_OUTLET) /* its left neighbour is not in the runs */
            edge_moments(&l, src, stencil(&l, none, y, l.nx - 2), phi, p);
    }
    for (int x = 0; x < l.nx; x += edge ? 1 : l.nx - 1) edge_moments(&l, src, stencil(&l, none, y, x), phi, p);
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
    int nx = L->nx, ny = L->ny, m = 0;
    const REAL *restrict phi = phi_row(g, y);
    const int8_t *restrict flag = L->flag + (size_t)y * nx;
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
    Stencil row = stencil(L, g, y, 0);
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

/* ---------------------------------------------------------------------------------- collision */
/* BGK + Guo + perturbation + recolouring of the pulled populations pu, write both colours to dst
 * (kernels.py: fluid_node). bulk: a node with no colour gradient and no force (collide_runs), whose update
 * leaves out the terms that vanish there. */
INLINE void fluid_node(const Lattice *L, Pulled pu, int dst, Stencil s, const REAL *contact, int force_field,
                       int repulsion, int viscosity_ratio, int store_u, int bulk) {
    size_t N = (size_t)L->plane, n = (size_t)s.y * L->nx + s.x, m = population(L, s);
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
        body_force(L, force_field ? L->force_x[n] : R(0), force_field ? L->force_y[n] : R(0),
                   repulsion ? contact[s.x] : R(0), gx, gy, force_field, repulsion, &Fx, &Fy);
    }
    REAL jx = f[1] - f[3] + f[5] - f[6] - f[7] + f[8];
    REAL jy = f[2] - f[4] + f[5] + f[6] - f[7] - f[8];
    REAL inv_r = R(1) / r, ux, uy;
    velocity(jx, jy, Fx, Fy, inv_r, &ux, &uy);
    if (store_u) { /* for an outlet to its right only: the read-out recomputes u (lb_update_moments) */
        L->ux[n] = ux;
        L->uy[n] = uy;
    }
    REAL omega = relaxation_rate(L, p, viscosity_ratio);
    REAL cR = FROM_MASS(rest_R) * inv_r;
    REAL usq, guo, uF3, g, half_A, seg;
    node_factors(L, r, p, ux, uy, Fx, Fy, g2, inv_g, omega, viscosity_ratio, &usq, &guo, &uF3, &g, &half_A, &seg);
    /* one pass over the direction pairs (i, opposite(i)), which share the even parts of each term; the rest
     * populations are not collided: each colour's is the remainder of its mass (below) */
#pragma GCC unroll 4
    for (int k = 0; k < 4; k++) {
        int i = pair_i[k], o = pair_o[k];
        REAL fri, fbi, fro, fbo;
        pair_update(L, cx[i], cy[i], w[i], bw[i], inv_norm[i], f[i], f[o], r, ux, uy, omega, Fx, Fy, gx, gy, inv_g,
                    cR, usq, guo, uF3, g, half_A, seg, bulk, &fri, &fbi, &fro, &fbo);
        L->fR[dst][i * N + m] = fri;
        L->fB[dst][i * N + m] = fbi;
        L->fR[dst][o * N + m] = fro;
        L->fB[dst][o * N + m] = fbo;
        rest_R -= TO_MASS(fri) + TO_MASS(fro);
        rest_B -= TO_MASS(fbi) + TO_MASS(fbo);
    }
    /* each colour's rest population is what its moving ones leave of the colour's mass */
    L->fR[dst][m] = FROM_MASS(rest_R);
    L->fB[dst][m] = FROM_MASS(rest_B);
}

/* pressure outlet: equilibrium at outlet_rho with the velocity and colour of the left neighbour */
static void outlet_node(const Lattice *L, int dst, Stencil s) {
    size_t N = (size_t)L->plane, n = (size_t)s.y * L->nx + s.x, m = population(L, s);
    REAL r = L->outlet_rho, ux = L->ux[n - 1], uy = L->uy[n - 1], cR = R(0.5) * (R(1) + s.phi_c[s.x - 1]);
    L->ux[n] = ux;
    L->uy[n] = uy;
    REAL usq = kinetic(ux, uy);
    for (int i = 0; i < 9; i++) {
        REAL feq = equilibrium(w[i], r, cx[i] * ux + cy[i] * uy, usq);
        L->fR[dst][i * N + m] = cR * feq;
        L->fB[dst][i * N + m] = feq - cR * feq;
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
#define LINE_BYTES 64
#define LINE (LINE_BYTES / (int)sizeof(REAL))
#define CHUNK 64

typedef struct {
    const char *red, *blue; /* the first line of the row's span in plane 0 of each colour */
    size_t plane_bytes;     /* from one plane to the next (whole lines) */
    int lines, j;           /* lines of the span; the next to fetch: line j of every plane */
} Prefetch;

/* the next n lines of every plane: each colour's 9 planes walked from one pointer by the plane stride (with
 * a pointer for each of the 18, the collision's loop reloaded them from the stack; the same speed within the
 * noise, 0.99-1.04, and two pointers instead of 18) */
INLINE void prefetch_lines(Prefetch *p, int n) {
#if defined(__SSE__)
    for (; n > 0 && p->j < p->lines; n--, p->j++) {
        const char *r = p->red + (size_t)p->j * LINE_BYTES, *b = p->blue + (size_t)p->j * LINE_BYTES;
#pragma GCC unroll 9
        for (int k = 0; k < 9; k++, r += p->plane_bytes, b += p->plane_bytes) {
            _mm_prefetch(r, _MM_HINT_T1);
            _mm_prefetch(b, _MM_HINT_T1);
        }
    }
#else
    (void)p;
    (void)n;
#endif
}

/* the lines row y's moments pull from row r of buffer src: its runs' span, one column either side (none for
 * an edge row, which edge_moments pulls) */
static Prefetch prefetch_of(const Lattice *L, int src, int y, int r) {
    Prefetch p = {0, 0, 0, 0, 0};
    int k0 = L->run_start[y], k1 = L->run_start[y + 1];
    if (y == 0 || y == L->ny - 1 || k0 == k1) return p;
    int x0 = L->runs[2 * k0] - 1, x1 = L->runs[2 * k1 - 1] + 1;
    size_t at = (size_t)r * L->pitch + x0;
    p.red = (const char *)((uintptr_t)(L->fR[src] + at) & ~(uintptr_t)(LINE_BYTES - 1));
    p.blue = (const char *)((uintptr_t)(L->fB[src] + at) & ~(uintptr_t)(LINE_BYTES - 1));
    p.plane_bytes = sizeof(REAL) * (size_t)L->plane; /* whole lines (native_lattice.plane_stride) */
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
INLINE void collide_span(const Lattice *l, Pulled pu, int dst, Stencil row, const REAL *contact, int a, int b,
                         int force_field, int repulsion, int viscosity_ratio, int bulk, Prefetch *pf) {
    for (int c = a, e; c < b; c = e) {
        e = chunk_end(c, b);
#pragma omp simd
        for (int x = c; x < e; x++)
            fluid_node(l, pu, dst, interior(row, x), contact, force_field, repulsion, viscosity_ratio, 0, bulk);
        prefetch_lines(pf, CHUNK / LINE); /* the lines a chunk of the row spans: the moments keep pace */
    }
}

/* Row y's fluid runs, with the three switches as compile-time constants. Where no force acts, a run goes in
 * 16-node vectors from its first node, and each stretch of like vectors is one vector loop: a bulk vector
 * (no colour gradient at any node: |grad phi|^2 <= GRADIENT_FLOOR, so inv_g = 0 and no repulsion) takes the
 * node update without the terms that vanish there (Guo's, the perturbation, the recolouring but each
 * colour's share), 0.58 of the full update's instructions. The populations are the full update's, to the
 * rounding of sums done in another order (tests/test_lbm_native.py). Most of a channel's vectors are bulk
 * (BENCHMARKS.md). The flags go in the search's scratch, free once the contact is out. */
INLINE void collide_runs(const Lattice *L, Pulled pu, int dst, Stencil row, Search w, int force_field, int repulsion,
                         int viscosity_ratio, Prefetch *pf) {
    const Lattice l = *L; /* a local copy: no store in the loops can change its pointers */
    int32_t *gradient = w.state; /* 1 where |grad phi|^2 > GRADIENT_FLOOR, nx + 16 entries */
    int bulk_allowed = l.bulk_update && !force_field && l.bfx == R(0) && l.bfy == R(0), bulk_nodes = 0;
    for (int k = l.run_start[row.y]; k < l.run_start[row.y + 1]; k++) {
        int x0 = l.runs[2 * k], x1 = l.runs[2 * k + 1];
        int32_t *at = gradient - x0;
        if (!bulk_allowed) { /* a force acts (or bulk_update is off): every vector takes the full update */
            collide_span(&l, pu, dst, row, w.contact, x0, x1, force_field, repulsion, viscosity_ratio, 0, pf);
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
                collide_span(&l, pu, dst, row, w.contact, a, b, 0, 0, viscosity_ratio, 1, pf);
            } else {
                collide_span(&l, pu, dst, row, w.contact, a, b, force_field, repulsion, viscosity_ratio, 0, pf);
            }
        }
    }
    l.bulk_nodes[row.y] = bulk_nodes;
}

static void collide_row(const Lattice *L, PhiRows g, Pulled pu, int dst, int y, Search w, int ff, int rep,
                        int visc, Prefetch *pf) {
    const REAL *contact = w.contact;
    Stencil row = stencil(L, g, y, 0);
    switch (ff * 4 + rep * 2 + visc) {
        case 0: collide_runs(L, pu, dst, row, w, 0, 0, 0, pf); break;
        case 1: collide_runs(L, pu, dst, row, w, 0, 0, 1, pf); break;
        case 2: collide_runs(L, pu, dst, row, w, 0, 1, 0, pf); break;
        case 3: collide_runs(L, pu, dst, row, w, 0, 1, 1, pf); break;
        case 4: collide_runs(L, pu, dst, row, w, 1, 0, 0, pf); break;
        case 5: collide_runs(L, pu, dst, row, w, 1, 0, 1, pf); break;
        case 6: collide_runs(L, pu, dst, row, w, 1, 1, 0, pf); break;
        default: collide_runs(L, pu, dst, row, w, 1, 1, 1, pf); break;
    }
    int edge = y == 0 || y == L->ny - 1, nx = L->nx;
    const int8_t *flag = L->flag + (size_t)y * nx;
    for (int x = 0; x < nx; x += edge ? 1 : nx - 1) /* the nodes of the edge rows and columns */
        if (flag[x] == KIND_FLUID) fluid_node(L, pu, dst, stencil(L, g, y, x), contact, ff, rep, visc, 1, 0);
    if (flag[nx - 1] == KIND_OUTLET) { /* it reads the u of its left neighbour, which the runs leave out */
        if (!edge && flag[nx - 2] == KIND_FLUID)
            fluid_node(L, pu, dst, stencil(L, g, y, nx - 2), contact, ff, rep, visc, 1, 0);
        outlet_node(L, dst, stencil(L, g, y, nx - 1));
    }
}

/* A block of rows [y0, y1) is stepped in place (dst may be src): once the collision of row y writes the
 * row, nothing pulls from it any more, since the rows y - 1 .. y + 1 were pulled before (the moments
 * run H >= 1 rows ahead). Except at the block's ends, where the neighbouring blocks' threads pull
 * and write: so before any thread writes (lb_step's barrier), each thread pulls the rows whose pulls
 * reach outside its block, rows y0 - H .. y0 + H - 1 into its rings (the prologue) and rows
 * y1 - 1 .. y1 + H - 1 (the epilogue, those of them after the prologue) into a store of H + 1 rows
 * of phi and pulled populations, which the sweep copies into the rings when it reaches them. */
typedef struct {
    REAL *ring;       /* phi of rows y - H .. y + H: 2 H + 1 rows */
    void *pulled;     /* pulled populations of rows y .. y + H: H + 1 rows */
    REAL *end_phi;    /* the epilogue: H + 1 rows of phi */
    void *end_pulled; /* and of pulled populations */
} Rows;

/* block b's rows in the scratch blocks rings (phi) and pulled_rows (populations) */
INLINE size_t rows_bytes(int H, int nx) { return sizeof(REAL) * (size_t)(3 * H + 2) * nx; }
INLINE size_t pulled_rows_bytes(int H, int nx) { return 2 * (size_t)(H + 1) * pulled_row_bytes(nx); }
INLINE Rows rows_of(char *rings, char *pulled_rows, int b, int H, int nx) {
    REAL *ring = (REAL *)(rings + b * rows_bytes(H, nx));
    char *pulled = pulled_rows + b * pulled_rows_bytes(H, nx);
    Rows r = {ring, pulled, ring + (size_t)(2 * H + 1) * nx, pulled + (H + 1) * pulled_row_bytes(nx)};
    return r;
}

INLINE int epilogue_first(int y0, int y1, int H) { return y0 + H > y1 - 1 ? y0 + H : y1 - 1; }

static void prepull_rows(const Lattice *L, int src, int y0, int y1, int H, Rows r) {
    PhiRows g = {r.ring, 2 * H + 1, L->nx};
    for (int yy = y0 - H; yy < y0 + H; yy++)
        row_moments(L, src, modulo(yy, L->ny), phi_row(g, yy), pulled_row(r.pulled, modulo(yy, H + 1), L->nx));
    for (int yy = epilogue_first(y0, y1, H), k = 0; yy < y1 + H; yy++, k++)
        row_moments(L, src, modulo(yy, L->ny), r.end_phi + (size_t)k * L->nx, pulled_row(r.end_pulled, k, L->nx));
}

/* Collide rows [y0, y1) into dst, after prepull_rows: the ring holds phi of rows y - H .. y + H, the
 * pulled rows y .. y + H. */
static void sweep_rows(const Lattice *L, int src, int dst, int y0, int y1, int ff, int rep, int visc, int H,
                       Rows r, Search search) {
    PhiRows g = {r.ring, 2 * H + 1, L->nx};
    int nx = L->nx, end = epilogue_first(y0, y1, H);
    double clock = omp_get_wtime();
    for (int y = y0; y < y1; y++) {
        int yy = y + H;
        Pulled next = pulled_row(r.pulled, yy % (H + 1), nx);
        if (yy < end) {
            row_moments(L, src, modulo(yy, L->ny), phi_row(g, yy), next);
        } else {
            int k = yy - end;
            memcpy(phi_row(g, yy), r.end_phi + (size_t)k * nx, sizeof(REAL) * nx);
            memcpy(next.f - RING_SHIFT, pulled_row(r.end_pulled, k, nx).f - RING_SHIFT, pulled_row_bytes(nx));
        }
        if (rep) contact_row(L, g, y, H, search);
        /* the next row's moments pull row y + H + 2 first (unless they come from the epilogue) */
        Prefetch pf = {0, 0, 0, 0, 0};
        if (yy + 1 < end) pf = prefetch_of(L, src, modulo(yy + 1, L->ny), modulo(yy + 2, L->ny));
        collide_row(L, g, pulled_row(r.pulled, y % (H + 1), nx), dst, y, search, ff, rep, visc, &pf);
        prefetch_lines(&pf, pf.lines); /* what the collision left */
        double now = omp_get_wtime();
        L->row_cost[y] += 0.25 * (now - clock - L->row_cost[y]);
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
/* The links' work shared by the threads of the enclosing parallel region (orphaned omp for; each link
 * writes its own entry), so that a step forks its threads once. */
static void bounce_back_links(const Lattice *L, int buf) {
    size_t N = (size_t)L->plane;
    const int32_t *t = L->links;
#pragma omp for schedule(static)
    for (int k = 0; k < L->n_links; k++) {
        const int32_t *l = t + 6 * k;
        size_t s = l[2] * N + (size_t)l[0] * L->pitch + l[1], f = l[5] * N + (size_t)l[3] * L->pitch + l[4];
        L->fR[buf][s] = L->fR[buf][f];
        L->fB[buf][s] = L->fB[buf][f];
    }
}

static void inlet_links(const Lattice *L, int buf) {
    size_t N = (size_t)L->plane;
#pragma omp for schedule(static)
    for (int k = 0; k < L->n_inlet_links; k++) {
        const int32_t *l = L->inlet_links + 8 * k;
        size_t node = (size_t)l[0] * L->nx + l[1];
        size_t s = l[2] * N + (size_t)l[0] * L->pitch + l[1], f = l[5] * N + (size_t)l[3] * L->pitch + l[4];
        REAL cu = l[6] * L->inlet_ux[node] + l[7] * L->inlet_uy[node];
        REAL mR, mB;
        inlet_momentum(L->inlet_share[k], cu, L->inlet_phi[node], &mR, &mB);
        L->fR[buf][s] = L->fR[buf][f] + mR;
        L->fB[buf][s] = L->fB[buf][f] + mB;
    }
}

void lb_bounce_back(const Lattice *L, int buf) {
#pragma omp parallel num_threads(L->threads)
    bounce_back_links(L, buf);
}

void lb_inlet_bounce_back(const Lattice *L, int buf) {
#pragma omp parallel num_threads(L->threads)
    {
        FLUSH_DENORMALS;
        inlet_links(L, buf);
        RESTORE_MODE;
    }
}

/* -------------------------------------------------------------------------------- entry points */
/* sizeof(Lattice): the Python side checks its ctypes mirror against it, and every member's offset
 * (lb_member_offset, appended by native_build from the mirror's list) */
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

/* One time step, buffer src -> 1 - src (the Python side passes the same planes for both: the step is
 * in place, see prepull_rows); 0, or -1 if out of memory (nothing written then). */
int lb_step(const Lattice *L, int src, int force_field) {
    int dst = 1 - src, rep = L->A_h > R(0) && L->h_min > 0, visc = L->b_nu != R(0);
    int H = rep && L->h_min > 1 ? L->h_min : 1, ny = L->ny, nx = L->nx;
    int blocks = L->threads < ny ? L->threads : ny; /* of rows, one a thread; each adds 2 H rows of moments */
    int split[blocks + 1];
    balance_rows(L, blocks, split);
    char *rings = scratch(rows_bytes(H, nx) * blocks);
    char *pulled_rows = scratch(pulled_rows_bytes(H, nx) * blocks);
    void *searches = scratch(sizeof(REAL) * SEARCH_ARRAYS * search_stride(nx) * L->threads);
    if (rings == NULL || pulled_rows == NULL || searches == NULL) {
        free(rings);
        free(pulled_rows);
        free(searches);
        return -1;
    }
#pragma omp parallel num_threads(L->threads)
    {
        FLUSH_DENORMALS;
        /* each block's rows are in its own scratch; the same static schedule keeps them on one thread */
#pragma omp for schedule(static)
        for (int b = 0; b < blocks; b++) {
        prepull_rows(L, src, split[b], split[b + 1], H, rows_of(rings, pulled_rows, b, H, nx));
        }
        /* (the loop's barrier: every block's edge rows pulled before any row is written) */
#pragma omp for schedule(static)
        for (int b = 0; b < blocks; b++) {
        sweep_rows(L, src, dst, split[b], split[b + 1], force_field, rep, visc, H,
                   rows_of(rings, pulled_rows, b, H, nx),
                   search_of(searches, omp_get_thread_num(), nx));
        }
        bounce_back_links(L, dst); /* after the sweep's barrier: the fluid nodes' populations are in */
        inlet_links(L, dst);       /* after the links' barrier, as before (lb_bounce_back, then this) */
        RESTORE_MODE;
    }
    free(rings);
    free(pulled_rows);
    free(searches);
    return 0;
}

/* u = (sum_i c_i f_i + F/2)/rho of the pulled populations (kernels.py: velocity_node) */
static void velocity_node(const Lattice *L, int src, Stencil s, const REAL *contact, int force_field, int rep) {
    size_t n = (size_t)s.y * L->nx + s.x;
    int kind = L->flag[n];
    if (kind == KIND_INLET) {
        L->ux[n] = L->inlet_ux[n];
        L->uy[n] = L->inlet_uy[n];
    }
    if (kind != KIND_FLUID) return;
    REAL jx = 0, jy = 0;
    for (int i = 0; i < 9; i++) {
        size_t k = pulled(L, s, i);
        REAL a = L->fR[src][k] + L->fB[src][k];
        jx += cx[i] * a;
        jy += cy[i] * a;
    }
    REAL gx, gy, Fx, Fy;
    colour_gradient(s, &gx, &gy);
    body_force(L, force_field ? L->force_x[n] : R(0), force_field ? L->force_y[n] : R(0), rep ? contact[s.x] : R(0),
               gx, gy, force_field, rep, &Fx, &Fy);
    velocity(jx, jy, Fx, Fy, R(1) / L->rho[n], &L->ux[n], &L->uy[n]);
}

/* phi, rho and u of the populations in buffer src, for read-out (kernels.py: update_moments); 0, or -1 if
 * out of memory */
int lb_update_moments(const Lattice *L, int src, int force_field) {
    int ny = L->ny, nx = L->nx, rep = L->A_h > R(0) && L->h_min > 0;
    PhiRows g = {L->phi, ny, nx};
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
        row_moments(L, src, y, L->phi + (size_t)y * nx, p);
        const int8_t *flag = L->flag + (size_t)y * nx;
        REAL *rho = L->rho + (size_t)y * nx;
        for (int x = 0; x < nx; x++)
            if (flag[x] != KIND_INLET) rho[x] = p.rho[x];
        }
#pragma omp for schedule(static)
        for (int y = 0; y < ny; y++) {
        Search search = search_of(searches, omp_get_thread_num(), nx);
        if (rep) contact_row(L, g, y, L->h_min, search);
        for (int x = 0; x < nx; x++) velocity_node(L, src, stencil(L, g, y, x), search.contact, force_field, rep);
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
