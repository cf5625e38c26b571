/* bench_vdb.c: reading a particle cache frame: OpenVDB points (through common/vdb.c and its
 * module) against the same points as binary PLY (common/pset_io.c), by the reader gas.source =
 * files uses. Prints the first VDB read (which loads bin/stf-vdb.so) and the best of REPS
 * interleaved reads of each, in process CPU time and wall time, and their ratio. No pass/fail.
 *
 * usage: bench_vdb FILE.vdb [REPS]    (writes FILE.vdb.ply beside it, the same points) */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "common/pset.h"
#include "common/pset_io.h"

static double s_now(clockid_t c)
{
    struct timespec ts;
    clock_gettime(c, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Reads path into ps; returns 0 and the CPU and wall seconds it took, or -1 with a message. */
static int s_time_read(const char *path, pset_t *ps, double *cpu, double *wall)
{
    char err[1024];
    double c0 = s_now(CLOCK_PROCESS_CPUTIME_ID), w0 = s_now(CLOCK_MONOTONIC);
    if (pset_io_read(path, 1, ps, err, sizeof err)) {
        fprintf(stderr, "bench_vdb: %s\n", err);
        return -1;
    }
    *cpu = s_now(CLOCK_PROCESS_CPUTIME_ID) - c0;
    *wall = s_now(CLOCK_MONOTONIC) - w0;
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: bench_vdb FILE.vdb [REPS]\n");
        return 2;
    }
    int reps = argc == 3 ? atoi(argv[2]) : 5;
    if (reps < 1) reps = 1;
    char ply[4096], err[1024];
    if ((size_t)snprintf(ply, sizeof ply, "%s.ply", argv[1]) >= sizeof ply) return 2;
    pset_t ps;
    pset_init(&ps);
    double c, w, first_c, first_w, best[2][2] = {{1e30, 1e30}, {1e30, 1e30}};
    if (s_time_read(argv[1], &ps, &first_c, &first_w)) return 1;
    size_t n = ps.n;
    if (pset_io_write(&ps, ply, err, sizeof err)) {
        fprintf(stderr, "bench_vdb: %s\n", err);
        return 1;
    }
    for (int r = 0; r < reps; r++) {
        for (int k = 0; k < 2; k++) {
            if (s_time_read(k ? ply : argv[1], &ps, &c, &w)) return 1;
            if (ps.n != n) {
                fprintf(stderr, "bench_vdb: %s holds %zu points, not %zu\n", k ? ply : argv[1], ps.n, n);
                return 1;
            }
            if (c < best[k][0]) best[k][0] = c;
            if (w < best[k][1]) best[k][1] = w;
        }
    }
    printf("  %zu points; best of %d interleaved reads, CPU ms (wall ms)\n", n, reps);
    printf("  %-34s %9.1f (%.1f)\n", "VDB points, first read (+ module)", 1e3 * first_c, 1e3 * first_w);
    printf("  %-34s %9.1f (%.1f)\n", "VDB points", 1e3 * best[0][0], 1e3 * best[0][1]);
    printf("  %-34s %9.1f (%.1f)\n", "binary PLY, the same points", 1e3 * best[1][0], 1e3 * best[1][1]);
    printf("  %-34s %9.2f (%.2f)   (target <= 2)\n", "VDB / PLY", best[0][0] / best[1][0],
           best[0][1] / best[1][1]);
    pset_free(&ps);
    return 0;
}
