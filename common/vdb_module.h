/* vdb_module.h: the entry points that the OpenVDB module (vdb_openvdb.cpp, built as
 * bin/stf-vdb.so) exports to vdb.c, which loads it on first use. Internal to the two. */
#ifndef STF_VDB_MODULE_H
#define STF_VDB_MODULE_H
#include "common/vdb.h"

#ifdef __cplusplus
extern "C" {
#endif

/* read has the contract of vdb_read_points but for the finite check, which vdb.c makes. */
typedef struct {
    int (*read)(const char *path, pset_t *ps, char *err, size_t errlen);
} vdb_module_t;

/* The module's one exported symbol, a const vdb_module_t; the version changes with the table. */
#define VDB_MODULE_SYMBOL "vdb_module_v1"
#define VDB_MODULE_FILE "stf-vdb.so"

#ifdef __cplusplus
}
#endif
#endif
