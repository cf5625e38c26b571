/* staletmp.h: removes what a crashed frame writer leaves behind. image_write (common/image.h)
 * writes a frame NAME as NAME.tmp.PID.N in its directory and renames it into place; a process
 * killed in between leaves that file forever. A master that resumes jobs and `stf render` remove
 * the ones of their frames whose writer is gone, and nothing else. */
#ifndef STF_STALETMP_H
#define STF_STALETMP_H
#include <stddef.h>

/* If entry is exactly a temporary of the frame writer, NAME ".tmp." PID "." N with NAME not
 * empty and PID and N decimal as printf's %ld and %u write them (no sign, no leading zero, PID
 * in 1..INT_MAX, N below 2^32), returns PID and the length of NAME in *namelen; otherwise 0. */
long staletmp_parse(const char *entry, size_t *namelen);

/* Removes, for the frames first..last of pattern (which passed args_check_pattern), each regular
 * file in a frame's directory that staletmp_parse reads as that frame's own temporary (its NAME
 * is the frame's file name) and whose PID is no live process on this machine, or is this one:
 * call it before this process writes any frame, when a temporary with its pid can only be an
 * earlier process's (a restarted container's master has the same pid every time). With root (a
 * real path from outroot_resolve, or NULL) only files outroot_check accepts are touched. Each
 * removal is logged. A directory that does not exist has nothing to remove. Returns the number
 * removed, or -1 with a one-line message about the first failure (the other files are still
 * tried). */
long staletmp_clean(const char *pattern, int first, int last, const char *root, char *err,
                    size_t errlen);

#endif
