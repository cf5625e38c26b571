/* log.h: one-line diagnostics on stderr, and the exit codes every program documents. */
#ifndef STF_LOG_H
#define STF_LOG_H

/* Exit codes shared by bin/stf, bin/stf-master and bin/stf-worker (documented in --help). */
enum {
    STF_EXIT_OK = 0,
    STF_EXIT_FAIL = 1,      /* runtime failure: I/O, OpenImageIO, transport */
    STF_EXIT_USAGE = 2,     /* bad command line, scene or output (nothing was written) */
    STF_EXIT_JOB_FAILED = 3,    /* a waited-for job failed */
    STF_EXIT_JOB_CANCELLED = 4, /* a waited-for job was cancelled */
    STF_EXIT_UNREACHABLE = 5,   /* the master did not answer in time */
    STF_EXIT_NOT_FOUND = 6,     /* unknown job id */
    STF_EXIT_WAIT_TIMEOUT = 7   /* wait --timeout ran out while the job was still running */
};

/* Program name used as the prefix of every message ("stf", "stf-master", ...). */
void log_set_program(const char *name);
void log_set_verbose(int verbose);
/* Daemons prefix every line with a UTC ISO-8601 time in milliseconds. */
void log_set_timestamps(int on);

/* Each message is one line: control characters in it (a newline, an escape) print as '?'. */
void log_error(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_warn(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
void log_info(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
/* Only printed when verbose. */
void log_debug(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

#endif
