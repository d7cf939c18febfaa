/* The memory floor of a D2Q9 two-colour step: the pull of its 18 population planes, copied and nothing else.
 *
 * dst plane k, node (y, x) = src plane k, node (y - cy_i, x - cx_i), i = k mod 9, for the interior nodes,
 * one row at a time over the threads, every plane of a node in one vector loop: the step's access pattern
 * (18 planes read at their neighbours, 18 written) with no arithmetic, on the same plane stride as the
 * native lattice. benchmarks/memory_floor.py times it on the step's shape: no step can beat it.
 */
#include <stddef.h>

/* CX and CY: #defined by lbm/native_build.py's preamble, from lbm/lattice.py, as for the step */
static const int cx[9] = {CX};
static const int cy[9] = {CY};

void pull_copy(const float *src, float *dst, int ny, int nx, int plane, int threads) {
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int y = 1; y < ny - 1; y++) {
        const float *from[18];
        float *to[18];
        for (int k = 0; k < 18; k++) {
            int i = k % 9;
            from[k] = src + (size_t)k * plane + (size_t)(y - cy[i]) * nx - cx[i];
            to[k] = dst + (size_t)k * plane + (size_t)y * nx;
        }
#pragma omp simd
        for (int x = 1; x < nx - 1; x++) {
#pragma GCC unroll 18
            for (int k = 0; k < 18; k++) to[k][x] = from[k][x];
        }
    }
}
