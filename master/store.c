/* store.c: the master's job state in SQLite: a small schema with numbered migrations (the
 * version is PRAGMA user_version), WAL with synchronous=FULL, and a flock on the file so that
 * two masters never share one, on a local disk only. */
#include "master/store.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <linux/magic.h>
#include <sys/file.h>
#include <sys/vfs.h>
#include <time.h>
#include <unistd.h>

#include "protocol/proto.h"
#include "common/xalloc.h"

struct store {
    sqlite3 *db;
    char *path;
    int lock_fd;              /* holds the flock; -1 for STORE_MEMORY */
    int found_version;        /* user_version when opened */
    int in_tx;                /* between store_begin and store_commit or store_rollback */
    int tx_failed;            /* a statement failed in it: it is rolled back, the rest refused */
};

/* Migration i takes a file from user_version i to i + 1. Never edit one that has shipped:
 * add the next. Columns are always named (a SELECT * copy once swapped columns elsewhere). */
static const char *const s_migrations[STORE_SCHEMA_VERSION] = {
    "CREATE TABLE meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);"
    "INSERT INTO meta (key, value) VALUES ('next_job_id', 1);"
    "CREATE TABLE jobs ("
    "  id INTEGER PRIMARY KEY,"
    "  priority INTEGER NOT NULL,"
    "  scene TEXT NOT NULL,"
    "  first_frame INTEGER NOT NULL,"
    "  last_frame INTEGER NOT NULL CHECK (last_frame >= first_frame),"
    "  output TEXT NOT NULL,"
    "  state TEXT NOT NULL CHECK (state IN ('queued','running','done','failed','cancelled')),"
    "  message TEXT NOT NULL DEFAULT '',"
    "  submitted REAL NOT NULL,"
    "  started REAL,"
    "  ended REAL);"
    "CREATE TABLE frames ("
    "  job INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,"
    "  frame INTEGER NOT NULL,"
    "  written REAL NOT NULL,"
    "  PRIMARY KEY (job, frame)) WITHOUT ROWID;"
    "CREATE TABLE events ("
    "  seq INTEGER PRIMARY KEY AUTOINCREMENT,"
    "  job INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,"
    "  t REAL NOT NULL,"
    "  kind TEXT NOT NULL,"
    "  text TEXT NOT NULL);"
    "CREATE INDEX events_by_job ON events (job, seq);",
    /* 1 -> 2: frames about to be written, so that a crash between a frame's rename and its
     * row does not render it again. */
    "CREATE TABLE pending_frames ("
    "  job INTEGER NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,"
    "  frame INTEGER NOT NULL,"
    "  path TEXT NOT NULL,"
    "  prev_ino INTEGER NOT NULL,"
    "  prev_mtime_ns INTEGER NOT NULL,"
    "  PRIMARY KEY (job, frame)) WITHOUT ROWID;",
    /* 2 -> 3: the SUBMIT's flags (--skip-existing), which a resumed job needs, and which frames
     * were skipped rather than written. ADD COLUMN rewrites no row: existing jobs get 0. */
    "ALTER TABLE frames ADD COLUMN skipped INTEGER NOT NULL DEFAULT 0 CHECK (skipped IN (0, 1));"
    "ALTER TABLE jobs ADD COLUMN flags INTEGER NOT NULL DEFAULT 0 CHECK (flags >= 0);",
    /* 3 -> 4: the SUBMIT's frame list (stf submit --frames 1-48x4); '' = every frame. */
    "ALTER TABLE jobs ADD COLUMN frames TEXT NOT NULL DEFAULT '';",
    /* 4 -> 5: job control (stf pause), dependencies (submit --after) and whether the
     * --on-job-end hook ran for the job's end; the jobs that ended before have had theirs. */
    "ALTER TABLE jobs ADD COLUMN paused INTEGER NOT NULL DEFAULT 0 CHECK (paused IN (0, 1));"
    "ALTER TABLE jobs ADD COLUMN after TEXT NOT NULL DEFAULT '';"
    "ALTER TABLE jobs ADD COLUMN hook_ran INTEGER NOT NULL DEFAULT 0 CHECK (hook_ran IN (0, 1));"
    "UPDATE jobs SET hook_ran = 1 WHERE state IN ('done', 'failed', 'cancelled');",
    /* 5 -> 6: the stf:error of the job's latest frame written, which stf status and the
     * dashboard show; NULL = none yet (and for the jobs before). */
    "ALTER TABLE jobs ADD COLUMN last_error REAL CHECK (last_error >= 0);",
    /* 6 -> 7: the time a job was paused, which its ETA leaves out and status shows: the
     * seconds of its ended pauses, and when the current one began (NULL = none). The jobs
     * before were never paused as far as anyone can tell now. */
    "ALTER TABLE jobs ADD COLUMN paused_total REAL NOT NULL DEFAULT 0 CHECK (paused_total >= 0);"
    "ALTER TABLE jobs ADD COLUMN paused_since REAL CHECK (paused_since > 0);",
};

static const char *s_text(sqlite3_stmt *q, int col);

/* Stored state names, indexed by PROTO_JOB_*. */
static const char *const s_states[PROTO_JOB_END] = {"queued", "running", "done", "failed",
                                                    "cancelled"};

/* A failed statement. Inside a transaction it condemns the whole of it (s_prepare refuses
 * what follows, store_commit rolls back): after SQLITE_FULL or an I/O error SQLite may have
 * ended the transaction already, and whatever ran after would commit statement by statement. */
static int s_fail(store_t *st, const char *what, char *err, size_t errlen)
{
    snprintf(err, errlen, "%s: %s: %s", st->path, what, sqlite3_errmsg(st->db));
    if (st->in_tx) st->tx_failed = 1;
    return -1;
}

static int s_exec(store_t *st, const char *sql, const char *what, char *err, size_t errlen)
{
    char *msg = NULL;
    if (sqlite3_exec(st->db, sql, NULL, NULL, &msg) == SQLITE_OK) return 0;
    snprintf(err, errlen, "%s: %s: %s", st->path, what, msg ? msg : sqlite3_errmsg(st->db));
    sqlite3_free(msg);
    return -1;
}

static sqlite3_stmt *s_prepare(store_t *st, const char *sql, char *err, size_t errlen)
{
    sqlite3_stmt *q = NULL;
    if (st->tx_failed) {
        /* Rolled back at once, so that no statement runs in autocommit meanwhile. */
        if (!sqlite3_get_autocommit(st->db)) sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
        snprintf(err, errlen, "%s: not run: an earlier statement of its transaction failed, and "
                 "the transaction is rolled back", st->path);
        return NULL;
    }
    if (sqlite3_prepare_v2(st->db, sql, -1, &q, NULL) != SQLITE_OK) {
        s_fail(st, "prepare", err, errlen);
        return NULL;
    }
    return q;
}

/* A bind that failed (out of memory, or a value too big): the message, and q finalized. */
static int s_bind_fail(store_t *st, sqlite3_stmt *q, char *err, size_t errlen)
{
    s_fail(st, "bind", err, errlen);
    sqlite3_finalize(q);
    return -1;
}

/* Runs a statement that returns no rows, then finalizes it. */
static int s_step_done(store_t *st, sqlite3_stmt *q, const char *what, char *err, size_t errlen)
{
    int rc = sqlite3_step(q);
    int bad = rc != SQLITE_DONE;
    if (bad) s_fail(st, what, err, errlen);
    sqlite3_finalize(q);
    return bad ? -1 : 0;
}

/* A pragma's single integer. */
static int s_pragma_int(store_t *st, const char *sql, long long *v, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st, sql, err, errlen);
    if (!q) return -1;
    int rc = sqlite3_step(q);
    if (rc != SQLITE_ROW) {
        s_fail(st, "read", err, errlen);
        sqlite3_finalize(q);
        return -1;
    }
    *v = sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    return 0;
}

/* Nothing here writes: a file that fails is left exactly as it was. */
static int s_check(store_t *st, char *err, size_t errlen)
{
    long long v;
    if (s_pragma_int(st, "PRAGMA user_version", &v, err, errlen)) {
        /* A truncated or damaged file (SQLITE_CORRUPT) is said to be corrupt, not foreign. */
        int code = sqlite3_errcode(st->db);
        snprintf(err, errlen, "%s: %s (%s)", st->path,
                 code == SQLITE_CORRUPT ? "corrupt" : "not a state file of stf-master",
                 sqlite3_errmsg(st->db));
        return -1;
    }
    if (v > STORE_SCHEMA_VERSION) {
        snprintf(err, errlen, "%s: schema version %lld is newer than this stf-master's (%d); "
                 "run a newer stf-master on it", st->path, v, STORE_SCHEMA_VERSION);
        return -1;
    }
    if (v < 0) {
        snprintf(err, errlen, "%s: schema version %lld is not one of stf-master's", st->path, v);
        return -1;
    }
    sqlite3_stmt *q = NULL;
    if (sqlite3_prepare_v2(st->db, "PRAGMA integrity_check(1)", -1, &q, NULL) != SQLITE_OK) {
        snprintf(err, errlen, "%s: corrupt (%s)", st->path, sqlite3_errmsg(st->db));
        return -1;
    }
    int rc = sqlite3_step(q);
    const unsigned char *res = rc == SQLITE_ROW ? sqlite3_column_text(q, 0) : NULL;
    if (rc != SQLITE_ROW) snprintf(err, errlen, "%s: corrupt (%s)", st->path, sqlite3_errmsg(st->db));
    else if (!res || strcmp((const char *)res, "ok") != 0) {
        snprintf(err, errlen, "%s: corrupt (integrity_check: %s)", st->path,
                 res ? (const char *)res : "no answer");
        /* SQLite's report spans lines ("*** in database main ***\nOn tree page ..."). */
        for (char *c = err; *c; c++)
            if (*c == '\n') *c = ' ';
    }
    int bad = rc != SQLITE_ROW || !res || strcmp((const char *)res, "ok") != 0;
    sqlite3_finalize(q);
    if (bad) return -1;
    /* A version-0 file must be empty: anything else is some other program's database. */
    if (v == 0) {
        long long tables;
        if (s_pragma_int(st, "SELECT count(*) FROM sqlite_schema", &tables, err, errlen)) return -1;
        if (tables) {
            snprintf(err, errlen, "%s: an SQLite database of another program (no stf-master "
                     "schema version, %lld table(s))", st->path, tables);
            return -1;
        }
    }
    return 0;
}

/* Every step from the file's version to ours in one transaction, the version read inside it:
 * a file is either upgraded whole or left as it was, and an older master can still open it. */
static int s_migrate(store_t *st, char *err, size_t errlen)
{
    long long v;
    if (s_exec(st, "BEGIN IMMEDIATE", "migrate", err, errlen)) return -1;
    int bad = s_pragma_int(st, "PRAGMA user_version", &v, err, errlen);
    st->found_version = bad ? 0 : (int)v;
    for (; !bad && v < STORE_SCHEMA_VERSION; v++) {
        char what[64];
        snprintf(what, sizeof what, "migrate from schema version %lld", v);
        bad = s_exec(st, s_migrations[v], what, err, errlen);
    }
    if (!bad && st->found_version < STORE_SCHEMA_VERSION) {
        char set[64];
        snprintf(set, sizeof set, "PRAGMA user_version = %d", STORE_SCHEMA_VERSION);
        bad = s_exec(st, set, "migrate", err, errlen);
    }
    if (!bad && s_exec(st, "COMMIT", "migrate", err, errlen) == 0) return 0;
    sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
    return -1;
}

const char *store_fs_refused(long f_type)
{
    switch ((unsigned long)f_type & 0xffffffffUL) {
    case NFS_SUPER_MAGIC: return "NFS";
    case SMB_SUPER_MAGIC: case CIFS_SUPER_MAGIC: case SMB2_SUPER_MAGIC: return "SMB/CIFS";
    case FUSE_SUPER_MAGIC: return "FUSE";
    default: return NULL;
    }
}

/* The state file must be on a local disk. On Linux NFS an flock becomes a whole-file fcntl lock
 * that conflicts with SQLite's own, and with local_lock two masters on two hosts would share one
 * WAL file, which SQLite forbids (its shared memory index is per host); SMB/CIFS and FUSE file
 * systems give no better promise. The file's own file system is asked, or its directory's when
 * it does not exist yet. */
static int s_check_fs(store_t *st, char *err, size_t errlen)
{
    struct statfs fs;
    int rc = statfs(st->path, &fs);
    if (rc && errno == ENOENT) {
        char dir[4096];
        const char *slash = strrchr(st->path, '/');
        int n = !slash ? snprintf(dir, sizeof dir, ".")
                : slash == st->path ? snprintf(dir, sizeof dir, "/")
                                    : snprintf(dir, sizeof dir, "%.*s", (int)(slash - st->path), st->path);
        rc = n < 0 || (size_t)n >= sizeof dir ? (errno = ENAMETOOLONG, -1) : statfs(dir, &fs);
    }
    if (rc) {
        snprintf(err, errlen, "%s: cannot open: %s", st->path, strerror(errno));
        return -1;
    }
    const char *kind = store_fs_refused((long)fs.f_type);
    if (kind)
        snprintf(err, errlen, "%s: on a network or user-space file system (%s); the state file "
                 "must be on a local disk (its lock and SQLite's WAL are not safe there)",
                 st->path, kind);
    return kind ? -1 : 0;
}

/* The flock is taken on a descriptor of the database file itself: SQLite's own locks are POSIX
 * record locks, which Linux keeps apart from flock, and the kernel drops ours when the process
 * dies, SIGKILL included. O_CREAT without O_TRUNC never changes an existing file. */
static int s_lock(store_t *st, char *err, size_t errlen)
{
    st->lock_fd = open(st->path, O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (st->lock_fd < 0) {
        snprintf(err, errlen, "%s: cannot open: %s", st->path, strerror(errno));
        return -1;
    }
    if (flock(st->lock_fd, LOCK_EX | LOCK_NB) == 0) return 0;
    if (errno == EWOULDBLOCK)
        snprintf(err, errlen, "%s: in use by another running stf-master (give each master its "
                 "own --state file)", st->path);
    else snprintf(err, errlen, "%s: cannot lock: %s", st->path, strerror(errno));
    return -1;
}

store_t *store_open(const char *path, char *err, size_t errlen)
{
    store_t *st = xcalloc(1, sizeof *st);
    st->path = xstrdup(path);
    st->lock_fd = -1;
    int memory = strcmp(path, STORE_MEMORY) == 0;
    if (!memory && (s_check_fs(st, err, errlen) || s_lock(st, err, errlen))) goto fail;
    if (sqlite3_open_v2(path, &st->db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE, NULL) !=
        SQLITE_OK) {
        if (st->db) s_fail(st, "cannot open", err, errlen);
        else snprintf(err, errlen, "%s: cannot open: out of memory", path);
        goto fail;
    }
    if (sqlite3_busy_timeout(st->db, 5000) != SQLITE_OK) {
        s_fail(st, "busy timeout", err, errlen);
        goto fail;
    }
    if (s_check(st, err, errlen)) goto fail;
    if (!memory) {
        sqlite3_stmt *q = s_prepare(st, "PRAGMA journal_mode = WAL", err, errlen);
        if (!q) goto fail;
        int rc = sqlite3_step(q);
        int wal = rc == SQLITE_ROW && strcmp(s_text(q, 0), "wal") == 0;
        if (rc != SQLITE_ROW) s_fail(st, "journal_mode", err, errlen);
        else if (!wal) snprintf(err, errlen, "%s: cannot switch to WAL journaling", path);
        sqlite3_finalize(q);
        if (!wal) goto fail;
    }
    /* FULL: every commit syncs the WAL before it returns, so what a reply reports (a submit's
     * id, a cancel) survives an OS crash or a power cut too, and an id is never handed out
     * twice. NORMAL would lose the last transactions there. The cost is one fdatasync per
     * transaction: a few per frame written, which already syncs its image twice. */
    if (s_exec(st, "PRAGMA synchronous = FULL", "synchronous", err, errlen) ||
        s_exec(st, "PRAGMA foreign_keys = ON", "foreign_keys", err, errlen) ||
        s_migrate(st, err, errlen))
        goto fail;
    return st;
fail:
    store_close(&st);
    return NULL;
}

int store_found_version(const store_t *st)
{
    return st->found_version;
}

void store_close(store_t **stp)
{
    store_t *st = *stp;
    if (!st) return;
    if (st->db) sqlite3_close(st->db);     /* statements are always finalized: never BUSY */
    if (st->lock_fd >= 0) close(st->lock_fd);
    free(st->path);
    free(st);
    *stp = NULL;
}

int store_begin(store_t *st, char *err, size_t errlen)
{
    st->tx_failed = 0;
    st->in_tx = s_exec(st, "BEGIN IMMEDIATE", "begin", err, errlen) == 0;
    return st->in_tx ? 0 : -1;
}

int store_commit(store_t *st, char *err, size_t errlen)
{
    int failed = st->tx_failed;
    st->in_tx = st->tx_failed = 0;
    if (failed) {
        if (!sqlite3_get_autocommit(st->db)) sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
        snprintf(err, errlen, "%s: commit refused: a statement of the transaction failed, and "
                 "it is rolled back", st->path);
        return -1;
    }
    if (s_exec(st, "COMMIT", "commit", err, errlen) == 0) return 0;
    sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
    return -1;
}

void store_rollback(store_t *st)
{
    st->in_tx = st->tx_failed = 0;
    if (!sqlite3_get_autocommit(st->db)) sqlite3_exec(st->db, "ROLLBACK", NULL, NULL, NULL);
}

int store_next_id(store_t *st, uint64_t *next, char *err, size_t errlen)
{
    long long v;
    if (s_pragma_int(st, "SELECT value FROM meta WHERE key = 'next_job_id'", &v, err, errlen))
        return -1;
    if (v < 1) {
        snprintf(err, errlen, "%s: next job id %lld out of range", st->path, v);
        return -1;
    }
    *next = (uint64_t)v;
    return 0;
}

int store_job_add(store_t *st, const store_job_t *j, char *err, size_t errlen)
{
    if (j->state < 0 || j->state >= PROTO_JOB_END || j->id > INT64_MAX - 1) {
        snprintf(err, errlen, "%s: job %llu: bad state or id", st->path, (unsigned long long)j->id);
        return -1;
    }
    sqlite3_stmt *q = s_prepare(st,
        "INSERT INTO jobs (id, priority, scene, first_frame, last_frame, output, state, message,"
        " submitted, started, ended, flags, frames, paused, after, hook_ran) VALUES (?1, ?2, ?3,"
        " ?4, ?5, ?6, ?7, ?8, ?9, nullif(?10, 0), nullif(?11, 0), ?12, ?13, ?14, ?15, 0)", err,
        errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)j->id) ||
        sqlite3_bind_int(q, 2, j->priority) ||
        sqlite3_bind_text(q, 3, j->scene, -1, SQLITE_STATIC) ||
        sqlite3_bind_int(q, 4, j->first) ||
        sqlite3_bind_int(q, 5, j->last) ||
        sqlite3_bind_text(q, 6, j->output, -1, SQLITE_STATIC) ||
        sqlite3_bind_text(q, 7, s_states[j->state], -1, SQLITE_STATIC) ||
        sqlite3_bind_text(q, 8, j->message ? j->message : "", -1, SQLITE_STATIC) ||
        sqlite3_bind_double(q, 9, j->submitted) ||
        sqlite3_bind_double(q, 10, j->started) ||
        sqlite3_bind_double(q, 11, j->ended) ||
        sqlite3_bind_int64(q, 12, j->flags) ||
        sqlite3_bind_text(q, 13, j->frames ? j->frames : "", -1, SQLITE_STATIC) ||
        sqlite3_bind_int(q, 14, j->paused != 0) ||
        sqlite3_bind_text(q, 15, j->after ? j->after : "", -1, SQLITE_STATIC))
        return s_bind_fail(st, q, err, errlen);
    if (s_step_done(st, q, "add job", err, errlen)) return -1;
    q = s_prepare(st, "UPDATE meta SET value = max(value, ?1) WHERE key = 'next_job_id'", err,
                  errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)j->id + 1))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "next job id", err, errlen);
}

int store_job_update(store_t *st, uint64_t id, int state, const char *message, double now,
                     char *err, size_t errlen)
{
    if (state < 0 || state >= PROTO_JOB_END) {
        snprintf(err, errlen, "%s: job %llu: bad state %d", st->path, (unsigned long long)id, state);
        return -1;
    }
    int ended = state == PROTO_JOB_DONE || state == PROTO_JOB_FAILED ||
                state == PROTO_JOB_CANCELLED;
    sqlite3_stmt *q = s_prepare(st,
        "UPDATE jobs SET state = ?2, message = ?3,"
        " started = CASE WHEN ?2 = 'running' THEN coalesce(started, ?4) ELSE started END,"
        " ended = CASE WHEN ?5 THEN coalesce(ended, ?4) ELSE NULL END,"
        " hook_ran = CASE WHEN ?5 THEN hook_ran ELSE 0 END"
        " WHERE id = ?1 AND (state != ?2 OR message != ?3)", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id) ||
        sqlite3_bind_text(q, 2, s_states[state], -1, SQLITE_STATIC) ||
        sqlite3_bind_text(q, 3, message ? message : "", -1, SQLITE_STATIC) ||
        sqlite3_bind_double(q, 4, now) ||
        sqlite3_bind_int(q, 5, ended))
        return s_bind_fail(st, q, err, errlen);
    if (s_step_done(st, q, "update job", err, errlen)) return -1;
    if (sqlite3_changes(st->db) > 0) return 1;
    q = s_prepare(st, "SELECT count(*) FROM jobs WHERE id = ?1", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id)) return s_bind_fail(st, q, err, errlen);
    int rc = sqlite3_step(q);
    long long n = rc == SQLITE_ROW ? sqlite3_column_int64(q, 0) : 0;
    if (rc != SQLITE_ROW) s_fail(st, "update job", err, errlen);
    sqlite3_finalize(q);
    if (rc != SQLITE_ROW) return -1;
    if (n == 0) {
        snprintf(err, errlen, "%s: no job %llu to update", st->path, (unsigned long long)id);
        return -1;
    }
    return 0;
}

int store_job_control(store_t *st, uint64_t id, int32_t priority, int paused,
                      double paused_total, double paused_since, char *err, size_t errlen)
{
    if (!isfinite(paused_total) || paused_total < 0 || !isfinite(paused_since) ||
        paused_since < 0) {
        snprintf(err, errlen, "%s: job %llu: bad pause times %g, %g", st->path,
                 (unsigned long long)id, paused_total, paused_since);
        return -1;
    }
    sqlite3_stmt *q = s_prepare(st, "UPDATE jobs SET priority = ?2, paused = ?3, paused_total = ?4,"
                                " paused_since = ?5 WHERE id = ?1", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id) || sqlite3_bind_int(q, 2, priority) ||
        sqlite3_bind_int(q, 3, paused != 0) || sqlite3_bind_double(q, 4, paused_total) ||
        (paused_since > 0 ? sqlite3_bind_double(q, 5, paused_since) : sqlite3_bind_null(q, 5)))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "job control", err, errlen);
}

int store_job_frames(store_t *st, uint64_t id, const char *frames, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st, "UPDATE jobs SET frames = ?2 WHERE id = ?1", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id) ||
        sqlite3_bind_text(q, 2, frames ? frames : "", -1, SQLITE_TRANSIENT))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "frame list", err, errlen);
}

int store_job_hook_ran(store_t *st, uint64_t id, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st, "UPDATE jobs SET hook_ran = 1 WHERE id = ?1", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id)) return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "hook ran", err, errlen);
}

int store_job_error(store_t *st, uint64_t id, double error, char *err, size_t errlen)
{
    if (!(error >= 0) || !isfinite(error)) {
        snprintf(err, errlen, "%s: job %llu: bad frame error %g", st->path,
                 (unsigned long long)id, error);
        return -1;
    }
    sqlite3_stmt *q = s_prepare(st, "UPDATE jobs SET last_error = ?2 WHERE id = ?1", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id) || sqlite3_bind_double(q, 2, error))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "frame error", err, errlen);
}

int store_frames_forget(store_t *st, uint64_t job, int first, int last, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st, "DELETE FROM frames WHERE job = ?1 AND frame BETWEEN ?2 AND ?3",
                                err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)job) || sqlite3_bind_int(q, 2, first) ||
        sqlite3_bind_int(q, 3, last))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "forget frames", err, errlen);
}

int store_job_forget(store_t *st, uint64_t id, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st, "DELETE FROM jobs WHERE id = ?1", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)id))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "forget job", err, errlen);
}

int store_frame_written(store_t *st, uint64_t job, int frame, int skipped, double now, char *err,
                        size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st,
        "INSERT OR IGNORE INTO frames (job, frame, written, skipped) VALUES (?1, ?2, ?3, ?4)", err,
        errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)job) ||
        sqlite3_bind_int(q, 2, frame) ||
        sqlite3_bind_double(q, 3, now) ||
        sqlite3_bind_int(q, 4, skipped != 0))
        return s_bind_fail(st, q, err, errlen);
    if (s_step_done(st, q, "frame written", err, errlen)) return -1;
    q = s_prepare(st, "DELETE FROM pending_frames WHERE job = ?1 AND frame = ?2", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)job) ||
        sqlite3_bind_int(q, 2, frame))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "frame written", err, errlen);
}

int store_frame_pending(store_t *st, uint64_t job, int frame, const char *path, uint64_t prev_ino,
                        int64_t prev_mtime_ns, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st,
        "INSERT OR REPLACE INTO pending_frames (job, frame, path, prev_ino, prev_mtime_ns)"
        " VALUES (?1, ?2, ?3, ?4, ?5)", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)job) ||
        sqlite3_bind_int(q, 2, frame) ||
        sqlite3_bind_text(q, 3, path, -1, SQLITE_STATIC) ||
        sqlite3_bind_int64(q, 4, (sqlite3_int64)prev_ino) ||
        sqlite3_bind_int64(q, 5, prev_mtime_ns))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "frame pending", err, errlen);
}

int store_settle_pending(store_t *st, store_pending_fn_t fn, void *ctx, double now, char *err,
                         size_t errlen)
{
    typedef struct {
        uint64_t job;
        int frame, written;
    } s_row;
    s_row *rows = NULL;
    size_t n = 0, cap = 0;
    sqlite3_stmt *q = s_prepare(st,
        "SELECT job, frame, path, prev_ino, prev_mtime_ns FROM pending_frames", err, errlen);
    if (!q) return -1;
    int rc;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        if (n == cap) {
            cap = cap ? 2 * cap : 8;
            rows = xrealloc(rows, cap * sizeof *rows);
        }
        s_row *r = &rows[n++];
        r->job = (uint64_t)sqlite3_column_int64(q, 0);
        r->frame = sqlite3_column_int(q, 1);
        r->written = fn(ctx, r->job, r->frame, s_text(q, 2),
                        (uint64_t)sqlite3_column_int64(q, 3), sqlite3_column_int64(q, 4));
    }
    int bad = rc != SQLITE_DONE;
    if (bad) s_fail(st, "pending frames", err, errlen);
    sqlite3_finalize(q);
    int found = 0;
    for (size_t i = 0; !bad && i < n; i++) {
        if (rows[i].written) {
            bad = store_frame_written(st, rows[i].job, rows[i].frame, 0, now, err, errlen) != 0;
            found++;
            continue;
        }
        sqlite3_stmt *d = s_prepare(st, "DELETE FROM pending_frames WHERE job = ?1 AND frame = ?2",
                                    err, errlen);
        if (!d) {
            bad = 1;
            break;
        }
        if (sqlite3_bind_int64(d, 1, (sqlite3_int64)rows[i].job) ||
            sqlite3_bind_int(d, 2, rows[i].frame)) {
            bad = s_bind_fail(st, d, err, errlen) != 0;
            break;
        }
        bad = s_step_done(st, d, "pending frames", err, errlen) != 0;
    }
    free(rows);
    return bad ? -1 : found;
}

static int s_state_of(const char *name)
{
    for (int i = 0; i < PROTO_JOB_END; i++)
        if (name && strcmp(name, s_states[i]) == 0) return i;
    return -1;
}

static const char *s_text(sqlite3_stmt *q, int col)
{
    const unsigned char *t = sqlite3_column_text(q, col);
    return t ? (const char *)t : "";
}

/* The written frames of one job into *v (grown as needed). */
static int s_load_frames(store_t *st, sqlite3_stmt *fq, uint64_t id, int **v, size_t *cap,
                         size_t *n, char *err, size_t errlen)
{
    *n = 0;
    sqlite3_reset(fq);
    if (sqlite3_bind_int64(fq, 1, (sqlite3_int64)id)) return s_fail(st, "bind", err, errlen);
    int rc;
    while ((rc = sqlite3_step(fq)) == SQLITE_ROW) {
        if (*n == *cap) {
            *cap = *cap ? 2 * *cap : 64;
            *v = xrealloc(*v, *cap * sizeof **v);
        }
        (*v)[(*n)++] = sqlite3_column_int(fq, 0);
    }
    return rc == SQLITE_DONE ? 0 : s_fail(st, "load frames", err, errlen);
}

int store_load(store_t *st, store_job_fn_t fn, void *ctx, char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st,
        "SELECT id, priority, scene, first_frame, last_frame, output, state, message,"
        " submitted, coalesce(started, 0), coalesce(ended, 0), flags, frames, paused, after,"
        " hook_ran, coalesce(last_error, -1), paused_total, coalesce(paused_since, 0) FROM jobs"
        " ORDER BY id", err, errlen);
    if (!q) return -1;
    sqlite3_stmt *fq = s_prepare(st, "SELECT frame FROM frames WHERE job = ?1 ORDER BY frame",
                                 err, errlen);
    if (!fq) {
        sqlite3_finalize(q);
        return -1;
    }
    int *frames = NULL;
    size_t cap = 0, n = 0;
    int rc, out = 0;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        store_job_t j;
        j.id = (uint64_t)sqlite3_column_int64(q, 0);
        j.priority = sqlite3_column_int(q, 1);
        j.scene = s_text(q, 2);
        j.first = sqlite3_column_int(q, 3);
        j.last = sqlite3_column_int(q, 4);
        j.output = s_text(q, 5);
        j.state = s_state_of(s_text(q, 6));
        j.message = s_text(q, 7);
        j.submitted = sqlite3_column_double(q, 8);
        j.started = sqlite3_column_double(q, 9);
        j.ended = sqlite3_column_double(q, 10);
        sqlite3_int64 flags = sqlite3_column_int64(q, 11);
        j.flags = (uint32_t)flags;
        j.frames = s_text(q, 12);
        j.paused = sqlite3_column_int(q, 13);
        j.after = s_text(q, 14);
        j.hook_ran = sqlite3_column_int(q, 15);
        j.last_error = sqlite3_column_double(q, 16);
        j.paused_total = sqlite3_column_double(q, 17);
        j.paused_since = sqlite3_column_double(q, 18);
        if (j.state < 0 || flags < 0 || flags > UINT32_MAX) {  /* CHECK constraints: corrupt */
            snprintf(err, errlen, "%s: job %llu has an unknown state or flags", st->path,
                     (unsigned long long)j.id);
            out = -1;
            break;
        }
        if (s_load_frames(st, fq, j.id, &frames, &cap, &n, err, errlen)) {
            out = -1;
            break;
        }
        if ((out = fn(ctx, &j, frames, n))) break;
    }
    if (out == 0 && rc != SQLITE_DONE) out = s_fail(st, "load jobs", err, errlen);
    free(frames);
    sqlite3_finalize(fq);
    sqlite3_finalize(q);
    return out;
}

int store_event_add(store_t *st, uint64_t job, double t, const char *kind, const char *text,
                    char *err, size_t errlen)
{
    sqlite3_stmt *q = s_prepare(st, "INSERT INTO events (job, t, kind, text) VALUES (?1, ?2, ?3, ?4)",
                                err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)job) ||
        sqlite3_bind_double(q, 2, t) ||
        sqlite3_bind_text(q, 3, kind, -1, SQLITE_STATIC) ||
        sqlite3_bind_text(q, 4, text ? text : "", -1, SQLITE_STATIC))
        return s_bind_fail(st, q, err, errlen);
    return s_step_done(st, q, "add event", err, errlen);
}

int store_events(store_t *st, uint64_t job, int64_t after, size_t max, store_event_t **out,
                 size_t *n, char *err, size_t errlen)
{
    *out = NULL;
    *n = 0;
    sqlite3_stmt *q = s_prepare(st,
        "SELECT seq, job, t, kind, text FROM events WHERE (?1 = 0 OR job = ?1) AND seq > ?2"
        " ORDER BY seq LIMIT ?3", err, errlen);
    if (!q) return -1;
    if (sqlite3_bind_int64(q, 1, (sqlite3_int64)job) ||
        sqlite3_bind_int64(q, 2, after) ||
        sqlite3_bind_int64(q, 3, max > INT64_MAX ? INT64_MAX : (sqlite3_int64)max))
        return s_bind_fail(st, q, err, errlen);
    size_t cap = 0;
    int rc;
    while ((rc = sqlite3_step(q)) == SQLITE_ROW) {
        if (*n == cap) {
            cap = cap ? 2 * cap : 16;
            *out = xrealloc(*out, cap * sizeof **out);
        }
        store_event_t *e = &(*out)[(*n)++];
        e->seq = sqlite3_column_int64(q, 0);
        e->job = (uint64_t)sqlite3_column_int64(q, 1);
        e->t = sqlite3_column_double(q, 2);
        e->kind = xstrdup(s_text(q, 3));
        e->text = xstrdup(s_text(q, 4));
    }
    if (rc != SQLITE_DONE) {
        s_fail(st, "list events", err, errlen);
        store_events_free(*out, *n);
        *out = NULL;
        *n = 0;
        sqlite3_finalize(q);
        return -1;
    }
    sqlite3_finalize(q);
    return 0;
}

void store_events_free(store_event_t *ev, size_t n)
{
    for (size_t i = 0; i < n; i++) {
        free(ev[i].kind);
        free(ev[i].text);
    }
    free(ev);
}

double store_wall_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
