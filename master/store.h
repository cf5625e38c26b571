/* store.h: the master's durable job state in one SQLite file (WAL): jobs, which of their frames
 * are written, the next job id, and an event log per job. It records what master/sched.c
 * decided; it decides nothing. */
#ifndef STF_STORE_H
#define STF_STORE_H
#include <stddef.h>
#include <stdint.h>

#define STORE_SCHEMA_VERSION 7    /* PRAGMA user_version of a file this master writes */
#define STORE_MEMORY ":memory:"   /* the path that keeps nothing */

typedef struct store store_t;

/* One job as stored. Times are Unix seconds (0 = not yet). state is a PROTO_JOB_* value. */
typedef struct {
    uint64_t id;
    int32_t priority;
    const char *scene;        /* the scene text the job was submitted with */
    int first, last;
    const char *output;       /* output pattern, absolute */
    int state;
    const char *message;
    double submitted, started, ended;
    uint32_t flags;           /* the SUBMIT's PROTO_SUBMIT_* (--skip-existing); 0 before v3 */
    const char *frames;       /* the SUBMIT's frame list ("1-48x4"); "" = all of first..last
                               * (also before v4) */
    int paused;               /* stf pause (v5) */
    const char *after;        /* submit --after: job ids, comma-separated, "" for none (v5) */
    int hook_ran;             /* --on-job-end ran for its latest end (v5; store_job_add: 0) */
    double last_error;        /* stf:error of its latest frame written (store_job_error, v6);
                               * negative = none (store_job_add keeps none) */
    double paused_total;      /* seconds paused after it started, ended pauses (v7; else 0) */
    double paused_since;      /* Unix seconds its current pause began; 0 = none (v7) */
} store_job_t;

/* One event of a job's log. */
typedef struct {
    int64_t seq;              /* increasing over the whole file: list "after" this */
    uint64_t job;
    double t;                 /* Unix seconds */
    char *kind;               /* "submitted", "started", "resumed", "frame", "done", ... */
    char *text;
} store_event_t;

/* Opens (or creates) path, or an in-memory store for STORE_MEMORY. The file is locked for this
 * process (flock beside SQLite's own locks, released by the kernel however the process ends),
 * checked with PRAGMA integrity_check and migrated to STORE_SCHEMA_VERSION, every step in one
 * transaction (a failed migration leaves the file at its old version, as it was). A file that
 * is not SQLite, is corrupt, has a newer schema, is held by another live master or is on a
 * network or user-space file system (store_fs_refused) is refused and left untouched. Returns NULL with a one-line message naming the file. */
store_t *store_open(const char *path, char *err, size_t errlen);

/* What store_open refuses a state file on, by statfs's f_type: "NFS", "SMB/CIFS" or "FUSE" (a
 * network or user-space file system, where neither the flock nor SQLite's WAL is safe), NULL
 * for any other. Public for the tests. */
const char *store_fs_refused(long f_type);

/* The schema version the file had when store_open found it: 0 for a new file, below
 * STORE_SCHEMA_VERSION when store_open migrated it. */
int store_found_version(const store_t *st);

/* Closes the store (NULL-safe) and clears *st. */
void store_close(store_t **st);

/* Groups the writes that follow into one transaction until store_commit, so that a crash keeps
 * all of them or none. Each returns 0 or -1 with a message. The first statement that fails in
 * it rolls the whole transaction back: every store call after it fails without running
 * anything ("not run: ..."), and store_commit then fails too, so that nothing of it is kept and
 * nothing after it runs in autocommit; the caller records it all again in a new one. */
int store_begin(store_t *st, char *err, size_t errlen);
int store_commit(store_t *st, char *err, size_t errlen);
void store_rollback(store_t *st);    /* drops the writes since store_begin */

/* The next job id to hand out (1 for a new file). Returns 0 or -1 with a message. */
int store_next_id(store_t *st, uint64_t *next, char *err, size_t errlen);

/* Adds a job and records that ids up to j->id are used. Returns 0 or -1 with a message. */
int store_job_add(store_t *st, const store_job_t *j, char *err, size_t errlen);

/* Records a job's state and message at time now; the start time is kept from the first call
 * that says running, the end time is set when the state is an ended one. Returns 1 if the state
 * or message changed, 0 if not, -1 with a message on failure (or an unknown id). */
int store_job_update(store_t *st, uint64_t id, int state, const char *message, double now,
                     char *err, size_t errlen);

/* Records a job's priority, its pause flag, the seconds of its ended pauses (finite, >= 0) and
 * when its current pause began (Unix seconds; 0 = none). Returns 0 or -1 with a message. */
int store_job_control(store_t *st, uint64_t id, int32_t priority, int paused,
                      double paused_total, double paused_since, char *err, size_t errlen);

/* Records a job's frame list ("" = every frame of its range), as a requeue of an ended job
 * narrows it. Returns 0 or -1 with a message. */
int store_job_frames(store_t *st, uint64_t id, const char *frames, char *err, size_t errlen);

/* Records that the --on-job-end hook ran for the job's latest end (store_job_update clears it
 * when the job is queued or running again). Returns 0 or -1 with a message. */
int store_job_hook_ran(store_t *st, uint64_t id, char *err, size_t errlen);

/* Records error (finite, >= 0) as the stf:error of the job's latest frame written, which a
 * restarted master shows again. Returns 0 or -1 with a message (also for a bad error). */
int store_job_error(store_t *st, uint64_t id, double error, char *err, size_t errlen);

/* Forgets that frames first..last of a job were written (stf requeue). Returns 0 or -1. */
int store_frames_forget(store_t *st, uint64_t job, int first, int last, char *err, size_t errlen);

/* Forgets a job, its frames and its events (the id is still never reused). Returns 0 or -1. */
int store_job_forget(store_t *st, uint64_t id, char *err, size_t errlen);

/* Records that a frame of a job is written (and no longer pending); skipped = 1 when its file
 * was already this job's (--skip-existing) rather than written now. Returns 0 or -1. */
int store_frame_written(store_t *st, uint64_t job, int frame, int skipped, double now, char *err,
                        size_t errlen);

/* Records, before a frame's file is written, its path and what was at that path then (inode and
 * mtime in ns of the file, 0 and 0 for none). A crash between the file's rename and
 * store_frame_written leaves the row: at the next start a file at path that is no longer the
 * same one (the rename made a new inode) is the frame, written. Returns 0 or -1. */
int store_frame_pending(store_t *st, uint64_t job, int frame, const char *path, uint64_t prev_ino,
                        int64_t prev_mtime_ns, char *err, size_t errlen);

/* Calls fn for every pending frame; fn returns 1 if the frame turns out written, 0 if not, and
 * the row becomes a written frame or goes. Returns the number found written, or -1. */
typedef int (*store_pending_fn_t)(void *ctx, uint64_t job, int frame, const char *path,
                                uint64_t prev_ino, int64_t prev_mtime_ns);
int store_settle_pending(store_t *st, store_pending_fn_t fn, void *ctx, double now, char *err,
                         size_t errlen);

/* Calls fn for every job in id order, with the frames already written or skipped (ascending,
 * borrowed for the call). A non-zero return from fn stops the walk and is returned. Returns 0
 * or -1. */
typedef int (*store_job_fn_t)(void *ctx, const store_job_t *j, const int *written, size_t nwritten);
int store_load(store_t *st, store_job_fn_t fn, void *ctx, char *err, size_t errlen);

/* Appends an event to a job's log. Returns 0 or -1 with a message. */
int store_event_add(store_t *st, uint64_t job, double t, const char *kind, const char *text,
                    char *err, size_t errlen);

/* The events of job (0 = every job) with seq > after, oldest first, at most max of them, into a
 * malloc'd array (*out, *n; free it with store_events_free). Returns 0 or -1 with a message. */
int store_events(store_t *st, uint64_t job, int64_t after, size_t max, store_event_t **out,
                 size_t *n, char *err, size_t errlen);
void store_events_free(store_event_t *ev, size_t n);

/* Unix time in seconds, for the times stored. */
double store_wall_now(void);

#endif
