/* test_store.c: the master's SQLite state: what is written comes back after a reopen (jobs,
 * written frames, events, the next id after jobs are forgotten); the start and end times follow
 * the states; a second open of a held file, a file that is not SQLite and a newer schema are
 * refused and leave the file as it was. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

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
    store_job_t jobs[4];
    char scene[4][64], output[4][64], message[4][64];
    int written[4][8];
    size_t nwritten[4];
} s_loaded;

static int s_collect(void *ctx, const store_job_t *j, const int *written, size_t nwritten)
{
    s_loaded *l = ctx;
    if (l->n == 4) return -1;
    int i = l->n++;
    l->jobs[i] = *j;
    snprintf(l->scene[i], sizeof l->scene[i], "%s", j->scene);
    snprintf(l->output[i], sizeof l->output[i], "%s", j->output);
    snprintf(l->message[i], sizeof l->message[i], "%s", j->message);
    l->nwritten[i] = nwritten;
    for (size_t k = 0; k < nwritten && k < 8; k++) l->written[i][k] = written[k];
    return 0;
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
                     100.0, 0, 0};
    store_job_t b = {2, -1, "[image]\nwidth = 9\n", 1, 1, "/r/b.exr", PROTO_JOB_QUEUED, "", 101.0,
                     0, 0};
    assert_int_equal(store_begin(s, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &b, err, sizeof err), 0);
    assert_int_equal(store_commit(s, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &a, err, sizeof err), -1);      /* ids are unique */
    assert_int_equal(store_job_update(s, 1, PROTO_JOB_RUNNING, "", 110.0, err, sizeof err), 1);
    assert_int_equal(store_job_update(s, 1, PROTO_JOB_RUNNING, "", 111.0, err, sizeof err), 0);
    assert_int_equal(store_job_update(s, 99, PROTO_JOB_RUNNING, "", 111.0, err, sizeof err), -1);
    assert_int_equal(store_frame_written(s, 1, 5, 112.0, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 1, 3, 113.0, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 1, 3, 114.0, err, sizeof err), 0);  /* once */
    assert_int_equal(store_frame_written(s, 42, 3, 114.0, err, sizeof err), -1); /* foreign key */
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
    assert_true(l.jobs[0].started == 110.0);      /* the first running update's time */
    assert_true(l.jobs[0].ended == 0);
    assert_int_equal(l.nwritten[0], 2);
    assert_int_equal(l.written[0][0], 3);
    assert_int_equal(l.written[0][1], 5);
    assert_int_equal(l.jobs[1].state, PROTO_JOB_FAILED);
    assert_string_equal(l.message[1], "it broke");
    assert_true(l.jobs[1].ended == 120.0);
    store_event_t *ev;
    size_t n;
    assert_int_equal(store_events(s, 1, 0, 10, &ev, &n, err, sizeof err), 0);
    assert_int_equal(n, 2);
    assert_string_equal(ev[0].kind, "started");
    assert_string_equal(ev[1].text, "/r/a_0005.exr");
    int64_t after = ev[0].seq;
    store_events_free(ev, n);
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
    store_job_t a = {4, 0, "", 1, 1, "/r/a.exr", PROTO_JOB_QUEUED, "", 1.0, 0, 0};
    assert_int_equal(store_begin(s, err, sizeof err), 0);
    assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
    store_rollback(s);
    uint64_t next;
    assert_int_equal(store_next_id(s, &next, err, sizeof err), 0);
    assert_int_equal(next, 1);
    store_close(&s);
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
    assert_int_equal(sqlite3_exec(db, "CREATE TABLE x (y); PRAGMA user_version = 7", NULL, NULL,
                                  NULL), SQLITE_OK);
    sqlite3_close(db);
    s_refused_untouched(path, "schema version 7 is newer");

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
    store_job_t a = {1, 0, "", 1, 3, "/r/a_%04d.exr", PROTO_JOB_RUNNING, "", 1.0, 0, 0};
    assert_int_equal(store_job_add(s, &a, err, sizeof err), 0);
    assert_int_equal(store_frame_pending(s, 1, 1, "/r/a_0001.exr", 11, 22, err, sizeof err), 0);
    assert_int_equal(store_frame_pending(s, 1, 2, "/r/a_0002.exr", 0, 0, err, sizeof err), 0);
    assert_int_equal(store_frame_pending(s, 1, 3, "/r/a_0003.exr", 0, 0, err, sizeof err), 0);
    assert_int_equal(store_frame_written(s, 1, 3, 2.0, err, sizeof err), 0);  /* no longer pending */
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

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_round_trip),
        cmocka_unit_test(test_rollback),
        cmocka_unit_test(test_pending_frames),
        cmocka_unit_test(test_held_file_refused),
        cmocka_unit_test(test_bad_files_refused),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
