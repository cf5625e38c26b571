/* module.h: finds and loads the programs' modules (stf-oiio.so, stf-vdb.so): shims over
 * heavy C++ libraries, built as shared objects so that only a process that uses one pays for its
 * libraries. A module sits beside the program, in PREFIX/lib/spacetime-farm/ (make install), or
 * in the build tree's bin/ (tests, benches). */
#ifndef STF_MODULE_H
#define STF_MODULE_H
#include <stddef.h>

/* Opens file (a module's file name) and returns its exported symbol, or NULL with why it failed
 * in why. The handle stays open for the process's life: the libraries behind a module keep
 * threads and caches. Not thread-safe: callers load once (pthread_once). */
const void *module_load(const char *file, const char *symbol, char *why, size_t whylen);

/* 0 if file is readable where module_load looks for it, else -1 with "no readable FILE in DIR,
 * DIR or DIR" in err. Cheap: nothing is loaded. */
int module_check(const char *file, char *err, size_t errlen);

#endif
