/* vdb.c: vdb.h's reader, forwarded to the OpenVDB module (bin/stf-vdb.so), loaded on first use:
 * OpenVDB with TBB, Blosc and Boost's pieces would cost every process its start-up, and only
 * the one that reads a .vdb cache needs them. */
#include "common/vdb.h"
#include "common/module.h"
#include "common/vdb_module.h"

#include <math.h>
#include <pthread.h>
#include <stdio.h>

static pthread_once_t s_once = PTHREAD_ONCE_INIT;
static const vdb_module_t *s_mod;
static char s_why[512];             /* why loading failed, when s_mod is NULL */

static void s_load(void)
{
    s_mod = module_load(VDB_MODULE_FILE, VDB_MODULE_SYMBOL, s_why, sizeof s_why);
}

int vdb_read_points(const char *path, pset_t *ps, char *err, size_t errlen)
{
    pthread_once(&s_once, s_load);
    pset_clear(ps);
    ps->nsteps = 0;
    if (!s_mod) {
        snprintf(err, errlen, "%s: cannot load the OpenVDB module: %s", path, s_why);
        return -1;
    }
    if (s_mod->read(path, ps, err, errlen)) {
        pset_clear(ps);
        ps->nsteps = 0;
        return -1;
    }
    for (size_t i = 0; i < ps->n; i++) {
        if (isfinite(ps->x[i]) && isfinite(ps->y[i]) && isfinite(ps->z[i])) continue;
        snprintf(err, errlen, "%s: point %zu (id %u): the position (%g, %g, %g) is not finite",
                 path, i, ps->id[i], ps->x[i], ps->y[i], ps->z[i]);
        pset_clear(ps);
        ps->nsteps = 0;
        return -1;
    }
    return 0;
}
