/* test_store.c: the master's SQLite state: what is written comes back after a reopen (jobs,
 * written frames, events, the next id after jobs are forgotten); the start and end times follow
 * the states; files of the old schema versions (tests/store/vN.sql, run from the checkout's
 * top) are migrated in place with every job and field kept, into the schema a new file gets,
 * in one transaction; a second open of a held file, a file that is not SQLite, a corrupt one
 * (cut short, or a damaged page) and a newer schema are refused and leave the file as it was; a
 * statement that fails inside a transaction rolls all of it back, and nothing after it runs. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "master/store.h"
#include "protocol/proto.h"

static char s_dir[] = "/tmp/stf-store-test.XXXXXX";
static char s_path[256];

static int s_setup(void **st)
{
    (void)st;
    if (!mkdtemp(s_dir)) return -1;
    snprintf(s_path, sizeof s_path, "%s/state.db", s_dir);
    return 0;
}

static int s_teardown(void **st)
{
    (void)st;
    char cmd[300];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", s_dir);
    return system(cmd) == 0 ? 0 : -1;
}

typedef struct {
    int n;
    store_job_t jobs[8];
    char scene[8][64], output[8][64], message[8][64], frames[8][64];
    int written[8][8];
    size_t nwritten[8];
} s_loaded;

static int s_collect(void *ctx, const store_job_t *j, const int *written, size_t nwritten)
{
    s_loaded *l = ctx;
    if (l->n == 8) return -1;
    int i = l->n++;
    l->jobs[i] = *j;
    snprintf(l->scene[i], sizeof l->scene[i], "%s", j->scene);
    snprintf(l->output[i], sizeof l->output[i], "%s", j->output);
    snprintf(l->message[i], sizeof l->message[i], "%s", j->message);
    snprintf(l->frames[i], sizeof l->frames[i], "%s", j->frames);
    l->nwritten[i] = nwritten;
    for (size_t k = 0; k < nwritten && k < 8; k++) l->written[i][k] = written[k];
    return 0;
}

/* Checks that job's events (0: every job's) are `want`, the first of kind first_kind and the
 * last with last_text; returns the first one's seq. */
static int64_t s_events_are(store_t *s, uint64_t job, size_t want, const char *first_kind,
                            const char *last_text)
{
    char err[512];
    store_event_t *ev;
    size_t n;
    assert_int_equal(store_events(s, job, 0, 10, &ev, &n, err, sizeof err), 0);
    assert_int_equal(n, want);
    assert_string_equal(ev[0].kind, first_kind);
    assert_string_equal(ev[n - 1].text, last_text);
    int64_t seq = ev[0].seq;
    store_events_free(ev, n);
    return seq;
}

static void test_round_trip(void **st)
{
    (void)st;
    char err[512];
    unlink(s_path);
    store_t *s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    uint64_t next;
    assert_int_equal(store_next_id(s, &next, err, sizeof err), 0);
    assert_int_equal(next, 1);
    store_job_t a = {1, 7, "[image]\nwidth = 8\n", 3, 9, "/r/a_%04d.exr", PROTO_JOB_QUEUED, "",
                     100.0, 0, 0, PROTO_SUBMIT_SKIP_EXISTING, "3-9x3", 0, "", 0, -1, 0, 0};
    store_job_t b = {2, -1, "[image]\nwidth = 9\n", 1, 1, "/r/b.exr", PROTO_JOB_QUEUED, "", 101.0,
                     0, 0, 0, "", 0, "", 0, -1, 0, 0};
    assert_int_equal(store_begin(s, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &b, err, sizeof err), 0);
    assert_int_equal(store_commit(s, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &a, err, sizeof err), -1);      /* ids are unique */
    assert_int_equal(store_job_update(s, 1, PROTO_JOB_RUNNING, "", 110.0, err, sizeof err), 1);
    assert_int_equal(store_job_update(s, 1, PROTO_JOB_RUNNING, "", 111.0, err, sizeof err), 0);
    assert_int_equal(store_job_update(s, 99, PROTO_JOB_RUNNING, "", 111.0, err, sizeof err), -1);
    assert_int_equal(store_frame_written(s, 1, 5, 0, 112.0, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 1, 3, 0, 113.0, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 1, 3, 0, 114.0, err, sizeof err), 0);  /* once */
    assert_int_equal(store_frame_written(s, 42, 3, 0, 114.0, err, sizeof err), -1); /* foreign key */
    /* The latest frame's stf:error: kept, the last one recorded wins; none is not a number. */
    assert_int_equal(store_job_error(s, 1, 0.25, err, sizeof err), 0);
    assert_int_equal(store_job_error(s, 1, 0.0031, err, sizeof err), 0);
    assert_int_equal(store_job_error(s, 1, -1, err, sizeof err), -1);
    assert_int_equal(store_job_error(s, 1, NAN, err, sizeof err), -1);
    assert_int_equal(store_job_error(s, 1, INFINITY, err, sizeof err), -1);
    /* Pause times (v7): the ended pauses' seconds and the start of the current one, kept;
     * none is NULL, read back as 0; a time that is not one is refused. A narrowed list too. */
    assert_int_equal(store_job_control(s, 1, 7, 1, 12.5, 105.25, err, sizeof err), 0);
    assert_int_equal(store_job_control(s, 2, -1, 0, 3.0, 0, err, sizeof err), 0);
    assert_int_equal(store_job_control(s, 2, -1, 0, -1, 0, err, sizeof err), -1);
    assert_int_equal(store_job_control(s, 2, -1, 0, 0, NAN, err, sizeof err), -1);
    assert_int_equal(store_job_frames(s, 1, "3-6", err, sizeof err), 0);
    assert_int_equal(store_job_frames(s, 1, "3-9x3", err, sizeof err), 0);
    assert_int_equal(store_job_update(s, 2, PROTO_JOB_FAILED, "it broke", 120.0, err, sizeof err), 1);
    assert_int_equal(store_event_add(s, 1, 110.0, "started", "", err, sizeof err), 0);
    assert_int_equal(store_event_add(s, 2, 120.0, "failed", "it broke", err, sizeof err), 0);
    assert_int_equal(store_event_add(s, 1, 121.0, "frame", "/r/a_0005.exr", err, sizeof err), 0);
    store_close(&s);
    assert_null(s);

    s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    s_loaded l;
    memset(&l, 0, sizeof l);
    assert_int_equal(store_load(s, s_collect, &l, err, sizeof err), 0);
    assert_int_equal(l.n, 2);
    assert_int_equal(l.jobs[0].id, 1);
    assert_int_equal(l.jobs[0].priority, 7);
    assert_string_equal(l.scene[0], a.scene);
    assert_string_equal(l.output[0], a.output);
    assert_int_equal(l.jobs[0].first, 3);
    assert_int_equal(l.jobs[0].last, 9);
    assert_int_equal(l.jobs[0].state, PROTO_JOB_RUNNING);
    assert_int_equal(l.jobs[0].flags, PROTO_SUBMIT_SKIP_EXISTING);
    assert_int_equal(l.jobs[1].flags, 0);
    assert_string_equal(l.frames[0], "3-9x3");      /* the frame list, or "" for all */
    assert_string_equal(l.frames[1], "");
    assert_true(l.jobs[0].started == 110.0);      /* the first running update's time */
    assert_true(l.jobs[0].ended == 0);
    assert_int_equal(l.nwritten[0], 2);
    assert_int_equal(l.written[0][0], 3);
    assert_int_equal(l.written[0][1], 5);
    assert_int_equal(l.jobs[1].state, PROTO_JOB_FAILED);
    assert_string_equal(l.message[1], "it broke");
    assert_true(l.jobs[1].ended == 120.0);
    assert_true(l.jobs[0].last_error == 0.0031);
    assert_true(l.jobs[1].last_error < 0);         /* no frame's error recorded */
    assert_true(l.jobs[0].paused == 1 && l.jobs[0].paused_total == 12.5 &&
                l.jobs[0].paused_since == 105.25);
    assert_true(l.jobs[1].paused == 0 && l.jobs[1].paused_total == 3.0 &&
                l.jobs[1].paused_since == 0);
    int64_t after = s_events_are(s, 1, 2, "started", "/r/a_0005.exr");
    store_event_t *ev;
    size_t n;
    assert_int_equal(store_events(s, 0, after, 10, &ev, &n, err, sizeof err), 0);
    assert_int_equal(n, 2);        /* every job's events after the first */
    assert_int_equal(ev[0].job, 2);
    store_events_free(ev, n);
    assert_int_equal(store_events(s, 0, 0, 1, &ev, &n, err, sizeof err), 0);
    assert_int_equal(n, 1);
    store_events_free(ev, n);

    /* Forgetting every job keeps the next id: ids are never reused. */
    assert_int_equal(store_job_forget(s, 1, err, sizeof err), 0);
    assert_int_equal(store_job_forget(s, 2, err, sizeof err), 0);
    store_close(&s);
    s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    assert_int_equal(store_next_id(s, &next, err, sizeof err), 0);
    assert_int_equal(next, 3);
    assert_int_equal(store_events(s, 0, 0, 10, &ev, &n, err, sizeof err), 0);
    assert_int_equal(n, 0);        /* events go with their job */
    store_events_free(ev, n);
    store_close(&s);
}

static void test_rollback(void **st)
{
    (void)st;
    char err[512];
    unlink(s_path);
    store_t *s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    store_job_t a = {4, 0, "", 1, 1, "/r/a.exr", PROTO_JOB_QUEUED, "", 1.0, 0, 0, 0, "", 0, "", 0, -1, 0, 0};
    assert_int_equal(store_begin(s, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
    store_rollback(s);
    uint64_t next;
    assert_int_equal(store_next_id(s, &next, err, sizeof err), 0);
    assert_int_equal(next, 1);
    store_close(&s);
}

/* One integer that sql reads from the file, through a connection of its own: what is on disk,
 * not what the store's connection sees. */
static long long s_file_int(const char *sql)
{
    sqlite3 *db = NULL;
    sqlite3_stmt *q = NULL;
    assert_int_equal(sqlite3_open_v2(s_path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &q, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    long long v = sqlite3_column_int64(q, 0);
    sqlite3_finalize(q);
    sqlite3_close(db);
    return v;
}

/* Issue 21, item 6: a statement that fails in the middle of a transaction, injected by a
 * trigger on the file. RAISE(ROLLBACK) ends the transaction as SQLITE_FULL or an I/O error may
 * (what follows would run in autocommit); RAISE(ABORT) fails the statement only (a COMMIT would
 * keep what came before). Either way nothing of the transaction is in the file, the statements
 * after the failure run not at all (job 2 would be there), the commit fails, and the same
 * writes in the next transaction are kept. */
static void test_failed_statement(void **st)
{
    (void)st;
    static const char *const how[] = {"ROLLBACK", "ABORT"};
    for (size_t k = 0; k < sizeof how / sizeof how[0]; k++) {
        char err[512], sql[300];
        unlink(s_path);
        store_t *s = store_open(s_path, err, sizeof err);
        assert_non_null(s);
        store_close(&s);
        sqlite3 *db = NULL;
        assert_int_equal(sqlite3_open(s_path, &db), SQLITE_OK);
        snprintf(sql, sizeof sql, "CREATE TRIGGER inject BEFORE INSERT ON events WHEN "
                 "NEW.kind = 'boom' BEGIN SELECT RAISE(%s, 'injected failure'); END", how[k]);
        assert_int_equal(sqlite3_exec(db, sql, NULL, NULL, NULL), SQLITE_OK);
        sqlite3_close(db);

        s = store_open(s_path, err, sizeof err);
        assert_non_null(s);
        store_job_t a = {1, 0, "", 1, 1, "/r/a.exr", PROTO_JOB_QUEUED, "", 1.0, 0, 0, 0, "", 0, "",
                         0, -1};
        store_job_t b = a;
        b.id = 2;
        assert_int_equal(store_begin(s, err, sizeof err), 0);
        assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
        assert_int_equal(store_event_add(s, 1, 2.0, "boom", "", err, sizeof err), -1);
        assert_non_null(strstr(err, "injected failure"));
        assert_int_equal(store_job_add(s, &b, err, sizeof err), -1);
        assert_non_null(strstr(err, "not run"));
        assert_int_equal(store_job_update(s, 1, PROTO_JOB_RUNNING, "", 3.0, err, sizeof err), -1);
        assert_int_equal(store_commit(s, err, sizeof err), -1);
        assert_int_equal(s_file_int("SELECT count(*) FROM jobs"), 0);
        assert_int_equal(s_file_int("SELECT count(*) FROM events"), 0);
        assert_int_equal(s_file_int("SELECT value FROM meta WHERE key = 'next_job_id'"), 1);

        /* The caller records it all again, and this time it is kept. */
        assert_int_equal(store_begin(s, err, sizeof err), 0);
        assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
        assert_int_equal(store_event_add(s, 1, 2.0, "submitted", "", err, sizeof err), 0);
        assert_int_equal(store_job_update(s, 1, PROTO_JOB_RUNNING, "", 3.0, err, sizeof err), 1);
        assert_int_equal(store_commit(s, err, sizeof err), 0);
        assert_int_equal(s_file_int("SELECT count(*) FROM jobs WHERE state = 'running'"), 1);
        assert_int_equal(s_file_int("SELECT count(*) FROM events"), 1);
        assert_int_equal(s_file_int("SELECT value FROM meta WHERE key = 'next_job_id'"), 2);
        /* A failure outside a transaction condemns nothing after it. */
        assert_int_equal(store_event_add(s, 1, 4.0, "boom", "", err, sizeof err), -1);
        assert_int_equal(store_event_add(s, 1, 4.0, "frame", "", err, sizeof err), 0);
        assert_int_equal(s_file_int("SELECT count(*) FROM events"), 2);
        store_close(&s);
    }
}

static void test_held_file_refused(void **st)
{
    (void)st;
    char err[512];
    store_t *s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    assert_null(store_open(s_path, err, sizeof err));
    assert_non_null(strstr(err, s_path));
    assert_non_null(strstr(err, "in use by another running stf-master"));
    store_close(&s);
    s = store_open(s_path, err, sizeof err);          /* free again once closed */
    assert_non_null(s);
    store_close(&s);
    store_t *m1 = store_open(STORE_MEMORY, err, sizeof err);
    store_t *m2 = store_open(STORE_MEMORY, err, sizeof err);
    assert_non_null(m1);
    assert_non_null(m2);
    store_close(&m1);
    store_close(&m2);
}

/* Returns the file's bytes (malloc'd) and size. */
static char *s_slurp(const char *path, long *len)
{
    FILE *f = fopen(path, "rb");
    assert_non_null(f);
    fseek(f, 0, SEEK_END);
    *len = ftell(f);
    rewind(f);
    char *b = malloc((size_t)*len + 1);
    assert_int_equal(fread(b, 1, (size_t)*len, f), (size_t)*len);
    fclose(f);
    return b;
}

static void s_refused_untouched(const char *path, const char *why)
{
    char err[512];
    long n0, n1;
    char *before = s_slurp(path, &n0);
    assert_null(store_open(path, err, sizeof err));
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, why));
    char *after = s_slurp(path, &n1);
    assert_int_equal(n0, n1);
    assert_memory_equal(before, after, (size_t)n0);
    free(before);
    free(after);
}

static void test_bad_files_refused(void **st)
{
    (void)st;
    char path[300];
    snprintf(path, sizeof path, "%s/text.db", s_dir);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs("this is a text file that a user gave as --state by mistake\n", f);
    fclose(f);
    s_refused_untouched(path, "not a state file of stf-master");

    snprintf(path, sizeof path, "%s/newer.db", s_dir);
    sqlite3 *db;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_exec(db, "CREATE TABLE x (y); PRAGMA user_version = 99", NULL, NULL,
                                  NULL), SQLITE_OK);
    sqlite3_close(db);
    s_refused_untouched(path, "schema version 99 is newer");

    snprintf(path, sizeof path, "%s/other.db", s_dir);
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_exec(db, "CREATE TABLE x (y)", NULL, NULL, NULL), SQLITE_OK);
    sqlite3_close(db);
    s_refused_untouched(path, "another program");
}

static int s_settle_odd(void *ctx, uint64_t job, int frame, const char *path, uint64_t ino,
                        int64_t mtime)
{
    (void)job;
    int *calls = ctx;
    (*calls)++;
    assert_string_equal(path, frame == 1 ? "/r/a_0001.exr" : "/r/a_0002.exr");
    assert_int_equal(ino, frame == 1 ? 11 : 0);
    assert_int_equal(mtime, frame == 1 ? 22 : 0);
    return frame % 2;
}

/* A pending frame becomes written or goes, as the caller finds its file. */
static void test_pending_frames(void **st)
{
    (void)st;
    char err[512];
    unlink(s_path);
    store_t *s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    store_job_t a = {1, 0, "", 1, 3, "/r/a_%04d.exr", PROTO_JOB_RUNNING, "", 1.0, 0, 0, 0, "", 0, "", 0, -1, 0, 0};
    assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
    assert_int_equal(store_frame_pending(s, 1, 1, "/r/a_0001.exr", 11, 22, err, sizeof err), 0);
    assert_int_equal(store_frame_pending(s, 1, 2, "/r/a_0002.exr", 0, 0, err, sizeof err), 0);
    assert_int_equal(store_frame_pending(s, 1, 3, "/r/a_0003.exr", 0, 0, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 1, 3, 0, 2.0, err, sizeof err), 0);  /* no longer pending */
    store_close(&s);
    s = store_open(s_path, err, sizeof err);
    assert_non_null(s);
    int calls = 0;
    assert_int_equal(store_settle_pending(s, s_settle_odd, &calls, 3.0, err, sizeof err), 1);
    assert_int_equal(calls, 2);
    calls = 0;
    assert_int_equal(store_settle_pending(s, s_settle_odd, &calls, 3.0, err, sizeof err), 0);
    assert_int_equal(calls, 0);
    s_loaded l;
    memset(&l, 0, sizeof l);
    assert_int_equal(store_load(s, s_collect, &l, err, sizeof err), 0);
    assert_int_equal(l.nwritten[0], 2);
    assert_int_equal(l.written[0][0], 1);
    assert_int_equal(l.written[0][1], 3);
    store_close(&s);
}

/* Runs the SQL of a file (or a string, file NULL) on path with the sqlite3 API, not the store. */
static void s_sql(const char *path, const char *file, const char *sql)
{
    char *text = NULL;
    if (file) {
        FILE *f = fopen(file, "rb");
        if (!f) fail_msg("%s: cannot open (run the test from the checkout's top)", file);
        assert_int_equal(fseek(f, 0, SEEK_END), 0);
        long n = ftell(f);
        assert_true(n > 0);
        rewind(f);
        text = calloc(1, (size_t)n + 1);
        assert_int_equal(fread(text, 1, (size_t)n, f), (size_t)n);
        fclose(f);
        sql = text;
    }
    sqlite3 *db;
    char *msg = NULL;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    if (sqlite3_exec(db, sql, NULL, NULL, &msg) != SQLITE_OK) fail_msg("%s: %s", path, msg);
    sqlite3_close(db);
    free(text);
}

/* One integer (or text, into buf) that a query on path returns. */
static long long s_query(const char *path, const char *sql, char *buf, size_t len)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, sql, -1, &q, NULL), SQLITE_OK);
    assert_int_equal(sqlite3_step(q), SQLITE_ROW);
    long long v = sqlite3_column_int64(q, 0);
    if (buf) snprintf(buf, len, "%s", (const char *)sqlite3_column_text(q, 0));
    sqlite3_finalize(q);
    sqlite3_close(db);
    return v;
}

/* What an old master left: jobs in every state, written frames, events, ids used up to 8 (7
 * and 8 were forgotten), and in v2 a frame pending at the crash. */
static const char s_old_jobs[] =
    "PRAGMA journal_mode = WAL;"
    "UPDATE meta SET value = 9 WHERE key = 'next_job_id';"
    "INSERT INTO jobs (id, priority, scene, first_frame, last_frame, output, state, message,"
    " submitted, started, ended) VALUES"
    " (2, 5, '[image]\nwidth = 8\n', 1, 1, '/r/q.exr', 'queued', '', 1000.25, NULL, NULL),"
    " (3, 0, '[render]\nspp = 4\n', 10, 20, '/r/run_%04d.exr', 'running', '', 1001.5, 1002.75, NULL),"
    " (4, -3, '', 0, 4, '/r/d_%d.png', 'done', '', 900, 901, 950.5),"
    " (5, 1, 'x', 2, 3, '/r/f_%d.exr', 'failed', 'tile 3 failed on 3 workers', 800, 801, 802),"
    " (6, 0, 'y', 1, 9, '/r/c_%d.exr', 'cancelled', 'cancelled', 700, NULL, 705);"
    "INSERT INTO frames (job, frame, written) VALUES (3, 10, 1003), (3, 12, 1004), (4, 0, 910),"
    " (4, 1, 911), (4, 2, 912), (4, 3, 913), (4, 4, 914);"
    "INSERT INTO events (job, t, kind, text) VALUES (2, 1000.25, 'submitted', 'frames 1-1'),"
    " (3, 1002.75, 'started', ''), (5, 802, 'failed', 'tile 3 failed on 3 workers');";

typedef struct {
    int calls;
} s_pending_seen;

static int s_settle_seen(void *ctx, uint64_t job, int frame, const char *path, uint64_t ino,
                         int64_t mtime)
{
    s_pending_seen *p = ctx;
    p->calls++;
    assert_int_equal(job, 3);
    assert_int_equal(frame, 11);
    assert_string_equal(path, "/r/run_0011.exr");
    assert_int_equal(ino, 77);
    assert_int_equal(mtime, 123456789012345LL);
    return 1;
}

/* Builds a version-`version` file at path from the frozen schemas (tests/store/v1.sql, then each
 * later step up to vVERSION.sql, as the masters of those versions made it) with s_old_jobs in
 * it. */
static void s_old_file(const char *path, int version)
{
    char fixture[64], set[64];
    unlink(path);
    for (int v = 1; v <= version; v++) {
        snprintf(fixture, sizeof fixture, "tests/store/v%d.sql", v);
        s_sql(path, fixture, NULL);
    }
    snprintf(set, sizeof set, "PRAGMA user_version = %d", version);
    s_sql(path, NULL, set);
    s_sql(path, NULL, s_old_jobs);
    if (version >= 2)
        s_sql(path, NULL, "INSERT INTO pending_frames (job, frame, path, prev_ino, prev_mtime_ns)"
                          " VALUES (3, 11, '/r/run_0011.exr', 77, 123456789012345)");
}

/* The schema as SQLite keeps it, every object's SQL text in name order, one string. */
static char *s_schema(const char *path)
{
    sqlite3 *db;
    sqlite3_stmt *q;
    assert_int_equal(sqlite3_open(path, &db), SQLITE_OK);
    assert_int_equal(sqlite3_prepare_v2(db, "SELECT type || ' ' || name || ': ' || coalesce(sql, '')"
                                        " FROM sqlite_schema ORDER BY name", -1, &q, NULL),
                     SQLITE_OK);
    size_t len = 0;
    char *out = calloc(1, 1);
    while (sqlite3_step(q) == SQLITE_ROW) {
        const char *t = (const char *)sqlite3_column_text(q, 0);
        out = realloc(out, len + strlen(t) + 2);
        assert_non_null(out);
        memcpy(out + len, t, strlen(t));
        len += strlen(t);
        out[len++] = '\n';
        out[len] = 0;
    }
    sqlite3_finalize(q);
    sqlite3_close(db);
    return out;
}

static void s_migrate_from(int version)
{
    char err[512], path[300], fresh[300];
    snprintf(path, sizeof path, "%s/v%d.db", s_dir, version);
    s_old_file(path, version);
    store_t *s = store_open(path, err, sizeof err);
    if (!s) fail_msg("%s", err);
    assert_int_equal(store_found_version(s), version);
    s_loaded l;
    memset(&l, 0, sizeof l);
    assert_int_equal(store_load(s, s_collect, &l, err, sizeof err), 0);
    assert_int_equal(l.n, 5);
    static const struct {
        uint64_t id;
        int priority, first, last, state;
        const char *scene, *output, *message;
        double submitted, started, ended;
        size_t nwritten;
    } want[5] = {
        {2, 5, 1, 1, PROTO_JOB_QUEUED, "[image]\nwidth = 8\n", "/r/q.exr", "", 1000.25, 0, 0, 0},
        {3, 0, 10, 20, PROTO_JOB_RUNNING, "[render]\nspp = 4\n", "/r/run_%04d.exr", "", 1001.5,
         1002.75, 0, 2},
        {4, -3, 0, 4, PROTO_JOB_DONE, "", "/r/d_%d.png", "", 900, 901, 950.5, 5},
        {5, 1, 2, 3, PROTO_JOB_FAILED, "x", "/r/f_%d.exr", "tile 3 failed on 3 workers", 800, 801,
         802, 0},
        {6, 0, 1, 9, PROTO_JOB_CANCELLED, "y", "/r/c_%d.exr", "cancelled", 700, 0, 705, 0},
    };
    for (int i = 0; i < 5; i++) {
        assert_int_equal(l.jobs[i].id, want[i].id);
        assert_int_equal(l.jobs[i].priority, want[i].priority);
        assert_int_equal(l.jobs[i].first, want[i].first);
        assert_int_equal(l.jobs[i].last, want[i].last);
        assert_int_equal(l.jobs[i].state, want[i].state);
        assert_string_equal(l.scene[i], want[i].scene);
        assert_string_equal(l.output[i], want[i].output);
        assert_string_equal(l.message[i], want[i].message);
        assert_true(l.jobs[i].submitted == want[i].submitted);
        assert_true(l.jobs[i].started == want[i].started);
        assert_true(l.jobs[i].ended == want[i].ended);
        assert_int_equal(l.jobs[i].flags, 0);     /* no old job had --skip-existing kept */
        assert_string_equal(l.frames[i], "");     /* nor a frame list */
        assert_int_equal(l.nwritten[i], want[i].nwritten);
        assert_true(l.jobs[i].last_error < 0);    /* no error was kept before v6 */
        assert_true(l.jobs[i].paused_total == 0 && l.jobs[i].paused_since == 0);  /* v7 */
    }
    assert_int_equal(l.written[1][0], 10);
    assert_int_equal(l.written[1][1], 12);
    assert_int_equal(l.written[2][4], 4);
    uint64_t next;
    assert_int_equal(store_next_id(s, &next, err, sizeof err), 0);
    assert_int_equal(next, 9);
    s_events_are(s, 0, 3, "submitted", "tile 3 failed on 3 workers");
    s_pending_seen seen = {0};
    assert_int_equal(store_settle_pending(s, s_settle_seen, &seen, 2000, err, sizeof err),
                     version >= 2 ? 1 : 0);
    assert_int_equal(seen.calls, version >= 2);
    /* The new columns work on the old rows. */
    store_job_t j = {9, 0, "", 1, 2, "/r/n_%d.exr", PROTO_JOB_QUEUED, "", 3000, 0, 0,
                     PROTO_SUBMIT_SKIP_EXISTING, "", 0, "", 0, -1, 0, 0};
    assert_int_equal(store_job_add(s, &j, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 9, 1, 1, 3001, err, sizeof err), 0);
    assert_int_equal(store_job_error(s, 3, 0.5, err, sizeof err), 0);
    assert_int_equal(store_job_control(s, 3, 0, 1, 4.0, 1003.5, err, sizeof err), 0);
    assert_int_equal(store_job_frames(s, 6, "1-4", err, sizeof err), 0);
    store_close(&s);
    assert_int_equal(s_query(path, "SELECT paused_total + paused_since FROM jobs WHERE id = 3",
                             NULL, 0), 1007);
    assert_int_equal(s_query(path, "SELECT count(*) FROM jobs WHERE frames = '1-4' AND id = 6",
                             NULL, 0), 1);
    assert_int_equal(s_query(path, "PRAGMA user_version", NULL, 0), STORE_SCHEMA_VERSION);
    assert_int_equal(s_query(path, "SELECT count(*) FROM jobs", NULL, 0), 6);
    assert_int_equal(s_query(path, "SELECT flags FROM jobs WHERE id = 9", NULL, 0),
                     PROTO_SUBMIT_SKIP_EXISTING);
    assert_int_equal(s_query(path, "SELECT last_error * 2 FROM jobs WHERE id = 3", NULL, 0), 1);
    char mode[16], skipped[16];
    s_query(path, "SELECT group_concat(skipped, '') FROM (SELECT skipped FROM frames ORDER BY"
            " job, frame)", skipped, sizeof skipped);
    /* The old frames (and in v2 the settled pending one) are written, the new one skipped. */
    assert_string_equal(skipped, version >= 2 ? "000000001" : "00000001");
    s_query(path, "PRAGMA journal_mode", mode, sizeof mode);
    assert_string_equal(mode, "wal");
    /* The same schema, to the byte, as a file this master makes new. */
    snprintf(fresh, sizeof fresh, "%s/fresh.db", s_dir);
    unlink(fresh);
    s = store_open(fresh, err, sizeof err);
    assert_non_null(s);
    assert_int_equal(store_found_version(s), 0);
    store_close(&s);
    char *a = s_schema(path), *b = s_schema(fresh);
    assert_string_equal(a, b);
    free(a);
    free(b);
    /* Opened again: nothing left to migrate. */
    s = store_open(path, err, sizeof err);
    assert_non_null(s);
    assert_int_equal(store_found_version(s), STORE_SCHEMA_VERSION);
    store_close(&s);
}

static void test_migrate_v1(void **st)
{
    (void)st;
    s_migrate_from(1);
}

static void test_migrate_v2(void **st)
{
    (void)st;
    s_migrate_from(2);
}

/* A migration that fails half-way leaves the file at its old version with none of its steps:
 * here a version-1 file, where step 1 -> 2 and the first ALTER of 2 -> 3 (frames.skipped) run
 * before the second one meets a column someone added by hand. */
static void test_migrate_atomic(void **st)
{
    (void)st;
    char err[512], path[300];
    snprintf(path, sizeof path, "%s/half.db", s_dir);
    s_old_file(path, 1);
    s_sql(path, NULL, "ALTER TABLE jobs ADD COLUMN flags TEXT");
    assert_null(store_open(path, err, sizeof err));
    assert_non_null(strstr(err, path));
    assert_non_null(strstr(err, "migrate from schema version 2"));
    assert_null(strchr(err, '\n'));
    assert_int_equal(s_query(path, "PRAGMA user_version", NULL, 0), 1);
    assert_int_equal(s_query(path, "SELECT count(*) FROM sqlite_schema WHERE name ="
                             " 'pending_frames'", NULL, 0), 0);
    assert_int_equal(s_query(path, "SELECT count(*) FROM pragma_table_info('frames')"
                             " WHERE name = 'skipped'", NULL, 0), 0);
    assert_int_equal(s_query(path, "SELECT count(*) FROM jobs", NULL, 0), 5);
}

/* A file from a newer master, ours but for user_version: refused in one line naming the file
 * and both versions; its bytes stay, and no journal is left beside it. */
static void test_newer_refused(void **st)
{
    (void)st;
    char err[512], path[300], side[320];
    snprintf(path, sizeof path, "%s/future.db", s_dir);
    s_old_file(path, 2);
    store_t *s = store_open(path, err, sizeof err);
    assert_non_null(s);
    store_close(&s);
    char set[64];
    snprintf(set, sizeof set, "PRAGMA user_version = %d", STORE_SCHEMA_VERSION + 1);
    s_sql(path, NULL, set);
    char why[96];
    snprintf(why, sizeof why, "schema version %d is newer than this stf-master's (%d)",
             STORE_SCHEMA_VERSION + 1, STORE_SCHEMA_VERSION);
    s_refused_untouched(path, why);
    assert_null(store_open(path, err, sizeof err));
    assert_null(strchr(err, '\n'));
    snprintf(side, sizeof side, "%s-wal", path);
    assert_int_equal(access(side, F_OK), -1);
    assert_int_equal(s_query(path, "PRAGMA user_version", NULL, 0), STORE_SCHEMA_VERSION + 1);
    assert_int_equal(s_query(path, "SELECT count(*) FROM jobs", NULL, 0), 5);
}

/* A state file a crash or a disk damaged: cut short after its first page (what SQLite reads
 * first says so), or with a page in its middle overwritten (only PRAGMA integrity_check finds
 * it). Both are refused as corrupt in one line naming the file, and left as they were. A new
 * file is in WAL mode. */
static void test_corrupt_refused(void **st)
{
    (void)st;
    char err[512], good[300], path[300];
    snprintf(good, sizeof good, "%s/good.db", s_dir);
    unlink(good);
    store_t *s = store_open(good, err, sizeof err);
    assert_non_null(s);
    char scene[3000];
    memset(scene, 'x', sizeof scene - 1);
    scene[sizeof scene - 1] = 0;
    for (uint64_t id = 1; id <= 40; id++) {
        store_job_t j = {id, 0, scene, 1, 9, "/r/a_%04d.exr", PROTO_JOB_QUEUED, "", 100.0, 0, 0, 0, "", 0, "", 0, -1, 0, 0};
        assert_int_equal(store_job_add(s, &j, err, sizeof err), 0);
    }
    store_close(&s);
    char mode[16];
    s_query(good, "PRAGMA journal_mode", mode, sizeof mode);
    assert_string_equal(mode, "wal");
    s_sql(good, NULL, "PRAGMA wal_checkpoint(TRUNCATE)");
    long pagesize = s_query(good, "PRAGMA page_size", NULL, 0);
    long pages = s_query(good, "PRAGMA page_count", NULL, 0);
    assert_true(pages >= 8);
    long n;
    char *bytes = s_slurp(good, &n);
    assert_int_equal(n, pagesize * pages);

    snprintf(path, sizeof path, "%s/cut.db", s_dir);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(bytes, 1, (size_t)(pagesize + pagesize / 2), f),
                     (size_t)(pagesize + pagesize / 2));
    fclose(f);
    s_refused_untouched(path, ": corrupt (");

    snprintf(path, sizeof path, "%s/damaged.db", s_dir);
    memset(bytes + pagesize * (pages / 2) + 100, 'g', (size_t)pagesize / 2);
    f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(bytes, 1, (size_t)n, f), (size_t)n);
    fclose(f);
    s_refused_untouched(path, ": corrupt (integrity_check: ");
    assert_null(store_open(path, err, sizeof err));
    assert_null(strchr(err, '\n'));
    free(bytes);
}

/* Network and user-space file systems are refused by statfs's magic number, local ones are not;
 * f_type may come sign-extended from a 32-bit field. */
static void test_fs_refused(void **st)
{
    (void)st;
    assert_string_equal(store_fs_refused(0x6969), "NFS");
    assert_string_equal(store_fs_refused(0x517B), "SMB/CIFS");
    assert_string_equal(store_fs_refused(0xFF534D42L), "SMB/CIFS");
    assert_string_equal(store_fs_refused((long)(int32_t)0xFF534D42u), "SMB/CIFS");
    assert_string_equal(store_fs_refused(0xFE534D42L), "SMB/CIFS");
    assert_string_equal(store_fs_refused(0x65735546), "FUSE");
    const long local[] = {0xEF53 /* ext2/3/4 */, 0x01021994 /* tmpfs */, 0x9123683E /* btrfs */,
                          0x58465342 /* xfs */, 0x794c7630 /* overlayfs */};
    for (size_t i = 0; i < sizeof local / sizeof local[0]; i++) assert_null(store_fs_refused(local[i]));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_rollback),
        cmocka_unit_test(test_failed_statement),
        cmocka_unit_test(test_pending_frames),
        cmocka_unit_test(test_held_file_refused),
        cmocka_unit_test(test_bad_files_refused),
        cmocka_unit_test(test_migrate_v1),
        cmocka_unit_test(test_migrate_v2),
        cmocka_unit_test(test_migrate_atomic),
        cmocka_unit_test(test_newer_refused),
        cmocka_unit_test(test_corrupt_refused),
        cmocka_unit_test(test_fs_refused),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
