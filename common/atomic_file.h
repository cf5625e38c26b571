/* atomic_file.h: a file appears under its real name complete or not at all: it is written
 * under a temporary name in the same directory, fsync'd, then renamed over the real name. */
#ifndef STF_ATOMIC_FILE_H
#define STF_ATOMIC_FILE_H
#include <stddef.h>

/* The temporary name for path: ".NAME.partial.EXT" beside it (the extension is kept, since
 * OpenImageIO picks the format from it). Returns 0, or -1 with a message if it does not fit. */
int atomic_file_tmp_name(const char *path, char *out, size_t outlen, char *err, size_t errlen);

/* fsyncs tmp, renames it to path and fsyncs their directory. On failure tmp is removed.
 * Returns 0 or -1 with a one-line message. */
int atomic_file_commit(const char *tmp, const char *path, char *err, size_t errlen);

#endif
