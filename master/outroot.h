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
/* The root (a real path from outroot_resolve) opened as a directory, once, or -1 with a
 * message. Frames are written beneath this descriptor, so that renaming or linking the root's
 * path later changes nothing. */
int outroot_open(const char *root, char *err, size_t errlen);

/* Opens the directory of path beneath rootfd (root's descriptor, root its real path), making the
 * missing directories with mkdirat: path is mapped below root as outroot_check maps it, then
 * walked from rootfd one component at a time with O_NOFOLLOW, so that a symlink swapped in
 * anywhere after the check is refused rather than followed. *name points at the file's name in
 * path. Returns the directory's descriptor (the caller closes it), or -1 with a message. */
int outroot_open_parent(int rootfd, const char *root, const char *path, const char **name,
                        char *err, size_t errlen);

/* Whether the master can write path (as cli_check_writable says it, "PATH: cannot write: why"),
 * found beneath rootfd without following a symlink, so that the probe files it makes cannot
 * land outside the root either. Creates nothing that stays. Returns 0 or -1. */
int outroot_check_writable(int rootfd, const char *root, const char *path, char *err,
                           size_t errlen);

int outroot_check_pattern(const char *root, const char *pattern, int first, int last, char *err,
                          size_t errlen);

#endif
