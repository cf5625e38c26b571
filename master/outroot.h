/* outroot.h: keeps every file the master writes under one directory (stf-master --out-root),
 * so that whoever can reach its port cannot make it write elsewhere. */
#ifndef STF_OUTROOT_H
#define STF_OUTROOT_H
#include <stddef.h>

/* The real path of an existing directory, malloc'd, or NULL with a message. */
char *outroot_resolve(const char *dir, char *err, size_t errlen);

/* Checks that path (absolute, or relative to root) names a file under root (a real path from
 * outroot_resolve), creating nothing: the deepest existing ancestor of its directory is resolved
 * with realpath (so symlinked directories count where they point), and the components below it
 * must not contain "..". The file's own name may be an existing symlink: frames are renamed
 * into place, which replaces a link rather than writing through it. Returns 0, or -1 with
 * "PATH: outside the output root ROOT" or why it cannot be resolved. */
int outroot_check(const char *root, const char *path, char *err, size_t errlen);

/* outroot_check for the first and last frame of an output pattern (which passed
 * args_check_pattern); a frame number only ever adds digits, so those two stand for all, except
 * for a directory of the pattern that a frame number names and that already exists as a
 * symlink: the master checks every frame again before it writes it. Returns 0 or -1. */
int outroot_check_pattern(const char *root, const char *pattern, int first, int last, char *err,
                          size_t errlen);

#endif
