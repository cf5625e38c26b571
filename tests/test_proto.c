/* test_proto.c: round trips of every wire message, hand-computed byte layouts, and rejection of
 * truncated, oversized, inconsistent and randomly corrupted messages. */
#include <dirent.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "protocol/proto.h"
#include "common/args.h"
#include "common/pset.h"
#include "common/xalloc.h"

static char s_err[256];

static void s_make_pset(pset_t *ps, int history);
static void s_make_next(const pset_t *base, pset_t *cur, int drop);

/* The set every FRAME_DELTA sample builds on: frame -4 of the FRAME samples' job, 5 steps. */
static const proto_frame_t *s_delta_base(void)
{
    static pset_t ps;
    static proto_frame_t f = {.job = 0x0102030405060708ull, .frame = -4, .pset = &ps};
    if (ps.nsteps == 0) s_make_pset(&ps, 5);
    return &f;
}

/* Decodes with the decoder of type, re-encodes on success and checks the bytes come back
 * identical (the format is canonical). Returns the decoder's code. */
static int s_decode_any(int type, const unsigned char *d, size_t n)
{
    proto_buf_t b = {0};
    int rc;
    switch (type) {
    case PROTO_HEARTBEAT: case PROTO_BYE: case PROTO_DISCONNECT: case PROTO_WORKERS:
        rc = proto_decode_empty(d, n, type, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_empty(&b, type), 0);
        break;
    case PROTO_HELLO: {
        proto_hello_t m;
        rc = proto_decode_hello(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_hello(&b, &m), 0);
        proto_hello_free(&m);
        break;
    }
    case PROTO_READY: {
        proto_ready_t m;
        rc = proto_decode_ready(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_ready(&b, &m), 0);
        break;
    }
    case PROTO_WELCOME: {
        proto_welcome_t m;
        rc = proto_decode_welcome(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_welcome(&b, &m), 0);
        break;
    }
    case PROTO_FRAME: {
        proto_frame_t m;
        pset_t ps;
        rc = proto_decode_frame(d, n, &m, &ps, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_frame(&b, &m), 0);
        if (rc) assert_true(ps.n == 0 && ps.x == NULL);
        pset_free(&ps);
        break;
    }
    case PROTO_FRAME_DELTA: {
        proto_frame_t m;
        pset_t ps;
        rc = proto_decode_frame_delta(d, n, s_delta_base(), &m, &ps, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_frame_delta(&b, &m, s_delta_base()), 0);
        if (rc) assert_true(ps.n == 0 && ps.x == NULL);
        pset_free(&ps);
        break;
    }
    case PROTO_JOB: {
        proto_job_t m;
        rc = proto_decode_job(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_job(&b, &m), 0);
        proto_job_free(&m);
        break;
    }
    case PROTO_TILE: {
        proto_tile_t m;
        rc = proto_decode_tile(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_tile(&b, &m), 0);
        break;
    }
    case PROTO_RESULT: {
        proto_result_t m;
        rc = proto_decode_result(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_result(&b, &m), 0);
        proto_result_free(&m);
        break;
    }
    case PROTO_TILE_FAILED: {
        proto_tile_failed_t m;
        rc = proto_decode_tile_failed(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_tile_failed(&b, &m), 0);
        proto_tile_failed_free(&m);
        break;
    }
    case PROTO_SUBMIT: {
        proto_submit_t m;
        rc = proto_decode_submit(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_submit(&b, &m), 0);
        proto_submit_free(&m);
        break;
    }
    case PROTO_CONTROL: {
        proto_control_t m;
        rc = proto_decode_control(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_control(&b, &m), 0);
        break;
    }
    case PROTO_LOAD: {
        proto_load_t m;
        rc = proto_decode_load(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_load(&b, &m), 0);
        proto_load_free(&m);
        break;
    }
    case PROTO_SUBMIT_REPLY: case PROTO_CANCEL_REPLY: case PROTO_CONTROL_REPLY: case PROTO_ERROR: {
        proto_reply_t m;
        rc = proto_decode_reply(d, n, type, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_reply(&b, type, &m), 0);
        proto_reply_free(&m);
        break;
    }
    case PROTO_STATUS: case PROTO_CANCEL: {
        proto_job_req_t m;
        rc = proto_decode_job_req(d, n, type, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_job_req(&b, type, &m), 0);
        break;
    }
    case PROTO_STATUS_REPLY: {
        proto_status_reply_t m;
        rc = proto_decode_status_reply(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_status_reply(&b, &m), 0);
        proto_status_reply_free(&m);
        break;
    }
    case PROTO_WORKERS_REPLY: {
        proto_workers_reply_t m;
        rc = proto_decode_workers_reply(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_workers_reply(&b, &m), 0);
        proto_workers_reply_free(&m);
        break;
    }
    case PROTO_LOGS: {
        proto_logs_req_t m;
        rc = proto_decode_logs_req(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_logs_req(&b, &m), 0);
        break;
    }
    case PROTO_LOGS_REPLY: {
        proto_logs_reply_t m;
        rc = proto_decode_logs_reply(d, n, &m, s_err, sizeof s_err);
        if (!rc) assert_int_equal(proto_encode_logs_reply(&b, &m), 0);
        proto_logs_reply_free(&m);
        break;
    }
    default:
        fail_msg("no decoder for type %d", type);
        return 0;
    }
    assert_true(rc <= 0 && rc >= PROTO_EINVAL);
    if (rc) {
        assert_true(s_err[0] != 0);
    } else {
        assert_int_equal(b.len, n);
        assert_memory_equal(b.data, d, n);
    }
    proto_buf_free(&b);
    return rc;
}

/* ---- sample messages ---- */

/* history steps of 0, 3, 1, ... points (an empty step included), times newest first. */
static void s_make_pset(pset_t *ps, int history)
{
    pset_init(ps);
    ps->tc = 12.375;
    ps->step_dt = 1.0 / 24;
    ps->nsteps = history;
    uint32_t id = 100;
    for (int j = 0; j < history; j++) {
        ps->step_t[j] = (float)(ps->tc - j * ps->step_dt);
        int cnt = (j == 1) ? 0 : 3 + j;
        for (int k = 0; k < cnt; k++, id++)
            pset_push(ps, id, 0.5f * (float)k - (float)j, 1e-3f * (float)id, -7.25f + (float)k,
                      ps->step_t[j]);
    }
}

/* The next frame's set after base: a new step of 2 points one step_dt later, then base's steps
 * but the oldest, less point 1 of every step that has 2 or more when drop is set. */
static void s_make_next(const pset_t *base, pset_t *cur, int drop)
{
    pset_init(cur);
    cur->tc = base->tc + base->step_dt;
    cur->step_dt = base->step_dt;
    int keep = base->nsteps < 5 ? base->nsteps : 4;
    cur->nsteps = keep + 1;
    cur->step_t[0] = (float)cur->tc;
    pset_push(cur, 7, 1.5f, 2.5f, -3.5f, cur->step_t[0]);
    pset_push(cur, 8, -0.0f, 1e-30f, 4.0f, cur->step_t[0]);
    size_t i = 0;
    for (int j = 0; j < base->nsteps; j++) {
        size_t k0 = i;
        while (i < base->n && base->t[i] == base->step_t[j]) i++;
        if (j >= keep) continue;
        cur->step_t[j + 1] = base->step_t[j];
        for (size_t k = k0; k < i; k++)
            if (!(drop && i - k0 >= 2 && k == k0 + 1))
                pset_push(cur, base->id[k], base->x[k], base->y[k], base->z[k], base->step_t[j]);
    }
}

static proto_job_info_t s_jobs[2] = {
    {.id = 1, .state = PROTO_JOB_RUNNING, .frame = 7, .frames_done = 6, .frames_total = 48,
     .tiles_done = 10, .tiles_total = 64, .tiles_inflight = 12, .workers = 3, .eta = 93.5,
     .priority = 5, .message = "", .output = "/tmp/out/f%04d.exr", .first = 1, .last = 48,
     .scene = "teepee", .submitted = 1765791000.25, .started = 1765791002.5, .ended = 0,
     .error = 0.00123, .paused_s = 360.25, .nafter = 2, .after = {3, 1ull << 40}},
    {.id = 2, .state = PROTO_JOB_FAILED, .frame = 1, .frames_done = 0, .frames_total = 10,
     .tiles_done = 0, .tiles_total = 16, .tiles_inflight = 0, .workers = 0, .eta = -1,
     .priority = -2, .message = "tile 3 failed on 3 workers", .output = "/x/%d.png",
     .first = 3, .last = 12, .scene = "", .submitted = 1765791000, .started = 1765791001,
     .ended = 1765791060.125, .error = -1},
};
static proto_worker_info_t s_workers[2] = {
    {.name = "alpha:101", .pid = 101, .cores = 8, .threads = 12, .state = PROTO_WORKER_BUSY,
     .tiles_done = 1ull << 40, .tiles_inflight = 24, .last_seen = 0.25, .failures = 1},
    {.name = "beta:7", .pid = 7, .cores = 64, .threads = 1, .state = PROTO_WORKER_LOST, .tiles_done = 0,
     .tiles_inflight = 0, .last_seen = 3.5, .failures = 0},
};
static proto_event_t s_events[3] = {
    {.seq = 4, .time = 1797000000.125, .kind = "frame", .text = "12 written in 3.250 s -> /o/12.exr"},
    {.seq = 9, .time = 1797000001.5, .kind = "tile_failed", .text = "frame 13 tile 7 on alpha: out of memory"},
    {.seq = 10, .time = 1797000002, .kind = "failed", .text = ""},
};
static float s_pix[3 * 2 * 4];

/* Encodes sample k of a list covering every type; returns its type, or 0 past the end. */
static int s_sample(int k, proto_buf_t *b)
{
    static pset_t ps1, ps5;
    if (ps1.nsteps == 0) {
        s_make_pset(&ps1, 1);
        s_make_pset(&ps5, 5);
        for (int i = 0; i < 24; i++) s_pix[i] = (i == 5) ? NAN : 0.1f * (float)i - 1.0f;
    }
    switch (k) {
    case 0: assert_int_equal(proto_encode_empty(b, PROTO_HEARTBEAT), 0); return PROTO_HEARTBEAT;
    case 1: assert_int_equal(proto_encode_empty(b, PROTO_BYE), 0); return PROTO_BYE;
    case 2: assert_int_equal(proto_encode_empty(b, PROTO_DISCONNECT), 0); return PROTO_DISCONNECT;
    case 3: assert_int_equal(proto_encode_empty(b, PROTO_WORKERS), 0); return PROTO_WORKERS;
    case 4: {
        proto_hello_t m = {.name = "host:42", .pid = 42, .cores = 16, .threads = 3};
        assert_int_equal(proto_encode_hello(b, &m), 0);
        return PROTO_HELLO;
    }
    case 5: {
        proto_ready_t m = {.credit = 48};
        assert_int_equal(proto_encode_ready(b, &m), 0);
        return PROTO_READY;
    }
    case 6: case 7: {
        proto_frame_t m = {.job = 0x0102030405060708ull, .frame = -3,
                           .pset = k == 7 ? &ps5 : &ps1};
        assert_int_equal(proto_encode_frame(b, &m), 0);
        return PROTO_FRAME;
    }
    case 8: {
        proto_tile_t m = {.job = 9, .frame = 2, .tile = 33, .attempt = 2,
                        .rect = {.x0 = 64, .y0 = 128, .w = 3, .h = 2}, .target = 0.0045};
        assert_int_equal(proto_encode_tile(b, &m), 0);
        return PROTO_TILE;
    }
    case 9: {
        proto_result_t m = {.job = 9, .frame = 2, .tile = 33, .attempt = 2, .channels = 4,
                          .rect = {.x0 = 64, .y0 = 128, .w = 3, .h = 2}, .seconds = 1.5,
                          .samples = 6 * 64, .err2 = {0x8000000000000001ull, 3}, .capped = 6,
                          .rounds = 5, .flags = PROTO_RESULT_FLOOR, .pixels = s_pix};
        assert_int_equal(proto_encode_result(b, &m), 0);
        return PROTO_RESULT;
    }
    case 10: {
        proto_tile_failed_t m = {.job = 9, .frame = 2, .tile = 33, .attempt = 1,
                               .message = "out of memory"};
        assert_int_equal(proto_encode_tile_failed(b, &m), 0);
        return PROTO_TILE_FAILED;
    }
    case 11: {
        proto_submit_t m = {.scene = "[image]\nwidth=64\n", .first = 1, .last = 45,
                          .output = "/tmp/o/f%04d.exr", .priority = -1,
                          .flags = PROTO_SUBMIT_SKIP_EXISTING, .frames = "1-48x4"};
        assert_int_equal(proto_encode_submit(b, &m), 0);
        return PROTO_SUBMIT;
    }
    case 12: case 13: case 14: {
        static const int types[3] = {PROTO_SUBMIT_REPLY, PROTO_CANCEL_REPLY, PROTO_ERROR};
        proto_reply_t m = {.status = k == 12 ? PROTO_ST_OK : PROTO_ST_NOTFOUND,
                         .job = k == 12 ? 77 : 0, .message = k == 12 ? "" : "no job 5"};
        assert_int_equal(proto_encode_reply(b, types[k - 12], &m), 0);
        return types[k - 12];
    }
    case 15: case 16: {
        proto_job_req_t m = {.job = 5};
        int type = k == 15 ? PROTO_STATUS : PROTO_CANCEL;
        assert_int_equal(proto_encode_job_req(b, type, &m), 0);
        return type;
    }
    case 17: {
        proto_status_reply_t m = {.count = 2, .jobs = s_jobs};
        assert_int_equal(proto_encode_status_reply(b, &m), 0);
        return PROTO_STATUS_REPLY;
    }
    case 18: {
        proto_workers_reply_t m = {.count = 2, .workers = s_workers};
        assert_int_equal(proto_encode_workers_reply(b, &m), 0);
        return PROTO_WORKERS_REPLY;
    }
    case 19: {
        proto_welcome_t m = {.heartbeat_ms = 250};
        assert_int_equal(proto_encode_welcome(b, &m), 0);
        return PROTO_WELCOME;
    }
    case 20: {
        /* With a mesh in [mesh3], so that the corruption tests reach the mesh decoder. */
        static float v[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
        static uint32_t tri[6] = {0, 1, 2, 0, 2, 3};
        static mesh_set_t ms;
        ms.m[2] = (mesh_t){4, 2, v, tri};
        proto_job_t m = {.job = 0x0a0b0c0d0e0f1011ull, .scene = "[gas]\nrate=5\n", .meshes = &ms};
        assert_int_equal(proto_encode_job(b, &m), 0);
        return PROTO_JOB;
    }
    case 21: {
        proto_logs_req_t m = {.job = 9, .after = 4};
        assert_int_equal(proto_encode_logs_req(b, &m), 0);
        return PROTO_LOGS;
    }
    case 22: {
        proto_logs_reply_t m = {.job = 9, .state = PROTO_JOB_FAILED, .count = 3, .events = s_events};
        assert_int_equal(proto_encode_logs_reply(b, &m), 0);
        return PROTO_LOGS_REPLY;
    }
    case 23: case 24: {
        pset_t next;
        s_make_next(s_delta_base()->pset, &next, k == 24);
        proto_frame_t m = {.job = s_delta_base()->job, .frame = -3, .pset = &next};
        assert_int_equal(proto_encode_frame_delta(b, &m, s_delta_base()), 0);
        pset_free(&next);
        return PROTO_FRAME_DELTA;
    }
    case 25: {
        proto_control_t m = {.job = 12, .op = PROTO_CTL_REQUEUE, .first = 3, .last = 9};
        assert_int_equal(proto_encode_control(b, &m), 0);
        return PROTO_CONTROL;
    }
    case 26: {
        proto_reply_t m = {.status = PROTO_ST_OK, .message = "state=paused"};
        assert_int_equal(proto_encode_reply(b, PROTO_CONTROL_REPLY, &m), 0);
        return PROTO_CONTROL_REPLY;
    }
    case 27: {
        proto_load_t m = {.host = "render-07", .load = {0.5, 1.25, 2}, .mem_free = 1u << 30,
                          .mem_total = (uint64_t)8 << 30};
        assert_int_equal(proto_encode_load(b, &m), 0);
        return PROTO_LOAD;
    }
    default:
        pset_free(&ps1);
        pset_free(&ps5);
        return 0;
    }
}

/* ---- round trips ---- */

static void s_frame_roundtrip(int history)
{
    pset_t ps, got;
    proto_buf_t b = {0};
    proto_frame_t out;
    s_make_pset(&ps, history);
    proto_frame_t in = {.job = 42, .frame = 17, .pset = &ps};
    assert_int_equal(proto_encode_frame(&b, &in), 0);
    /* 12 header + job 8 + frame 4 + tc 8 + step_dt 8 + nsteps 2 + 8 per step + n 4, then
     * 12 bytes per point: the FRAME carries no scene and no ids. */
    assert_int_equal(b.len, 46 + 8 * (size_t)history + 12 * ps.n);
    assert_int_equal(proto_decode_frame(b.data, b.len, &out, &got, s_err, sizeof s_err), 0);
    assert_true(out.job == 42);
    assert_int_equal(out.frame, 17);
    assert_ptr_equal(out.pset, &got);
    assert_int_equal(got.n, ps.n);
    assert_int_equal(got.nsteps, history);
    assert_true(got.tc == ps.tc && got.step_dt == ps.step_dt);
    assert_memory_equal(got.step_t, ps.step_t, sizeof(float) * (size_t)history);
    for (size_t i = 0; i < ps.n; i++) {
        assert_true(got.x[i] == ps.x[i] && got.y[i] == ps.y[i]);
        assert_true(got.z[i] == ps.z[i] && got.t[i] == ps.t[i]);
        assert_int_equal(got.id[i], 0);
    }
    pset_free(&got);
    pset_free(&ps);
    proto_buf_free(&b);
}

static void s_put32(unsigned char *p, uint32_t v)
{
    for (int i = 0; i < 4; i++) p[i] = (unsigned char)(v >> (8 * i));
}

/* HELLO's bytes: name, pid, cores, threads. Both counts are checked by encoder and decoder, and
 * version 4's HELLO (no threads: its cores were the threads) is refused, under its own version
 * by the header and under ours as truncated. */
static void test_hello(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    proto_hello_t h = {.name = "n1", .pid = 0x0a0b0c0d, .cores = 2, .threads = 0x102};
    assert_int_equal(proto_encode_hello(&b, &h), 0);
    static const unsigned char hb[30] = {
        'S', 'T', 'F', '1', PROTO_VERSION, 0, PROTO_HELLO, 0, 18, 0, 0, 0,
        2, 0, 0, 0, 'n', '1', 0x0d, 0x0c, 0x0b, 0x0a, 2, 0, 0, 0, 2, 1, 0, 0};
    assert_int_equal(b.len, 30);
    assert_memory_equal(b.data, hb, 30);
    proto_hello_t d;
    assert_int_equal(proto_decode_hello(b.data, b.len, &d, s_err, sizeof s_err), 0);
    assert_true(d.pid == h.pid && d.cores == 2 && d.threads == 0x102);
    proto_hello_free(&d);

    unsigned char m[30];
    static const uint32_t bad[] = {0, PROTO_MAX_CORES + 1};
    for (int field = 0; field < 2; field++)
        for (int i = 0; i < 2; i++) {
            proto_hello_t e = h;
            *(field ? &e.threads : &e.cores) = bad[i];
            assert_int_equal(proto_encode_hello(&b, &e), PROTO_EINVAL);
            assert_int_equal(b.len, 0);
            memcpy(m, hb, sizeof m);
            s_put32(m + (field ? 26 : 22), bad[i]);
            assert_int_equal(proto_decode_hello(m, sizeof m, &d, s_err, sizeof s_err), PROTO_EINVAL);
            assert_non_null(strstr(s_err, field ? "threads" : "cores"));
        }
    h.threads = PROTO_MAX_CORES;
    h.cores = PROTO_MAX_CORES;
    assert_int_equal(proto_encode_hello(&b, &h), 0);

    /* Version 4's HELLO of a worker with 3 threads. */
    memcpy(m, hb, 26);
    m[4] = 4;
    m[8] = 14;
    s_put32(m + 22, 3);
    assert_int_equal(proto_decode_hello(m, 26, &d, s_err, sizeof s_err), PROTO_EVERSION);
    char want[64];
    snprintf(want, sizeof want, "version 4, we speak %d", PROTO_VERSION);
    assert_non_null(strstr(s_err, want));
    m[4] = PROTO_VERSION;
    assert_int_equal(proto_decode_hello(m, 26, &d, s_err, sizeof s_err), PROTO_ETRUNC);
    assert_non_null(strstr(s_err, "threads"));
    proto_buf_free(&b);
}

static void test_frame_roundtrip(void **state)
{
    (void)state;
    s_frame_roundtrip(1);
    s_frame_roundtrip(5);
    s_frame_roundtrip(PSET_MAX_STEPS);
    s_frame_roundtrip(0);
}

/* JOB: job id and scene text, laid out by hand; a job 0 or an empty scene is refused both
 * ways. */
static void test_job(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    proto_job_t in = {.job = 0x0102030405060708ull, .scene = "[anim]\nfps=24\n"}, out;
    assert_int_equal(proto_encode_job(&b, &in), 0);
    size_t sl = strlen(in.scene);
    assert_int_equal(b.len, 12 + 8 + 4 + sl + 4);       /* no meshes: a count of 0 */
    assert_int_equal(b.data[6], PROTO_JOB);
    assert_int_equal(b.data[12], 0x08);
    assert_int_equal(b.data[19], 0x01);
    assert_int_equal(b.data[20], (unsigned char)sl);
    assert_memory_equal(b.data + 24, in.scene, sl);
    assert_int_equal(proto_decode_job(b.data, b.len, &out, s_err, sizeof s_err), 0);
    assert_true(out.job == in.job);
    assert_string_equal(out.scene, in.scene);
    proto_job_free(&out);
    assert_null(out.scene);
    proto_job_free(&out);

    unsigned char *d = xmalloc(b.len);
    memcpy(d, b.data, b.len);
    memset(d + 12, 0, 8);   /* job 0 */
    assert_int_equal(proto_decode_job(d, b.len, &out, s_err, sizeof s_err), PROTO_EINVAL);
    assert_null(out.scene);
    free(d);
    proto_job_t bad = {.job = 0, .scene = "x"};
    assert_int_equal(proto_encode_job(&b, &bad), PROTO_EINVAL);
    assert_int_equal(b.len, 0);
    bad.job = 1;
    bad.scene = "";
    assert_int_equal(proto_encode_job(&b, &bad), PROTO_EINVAL);
    bad.scene = NULL;
    assert_int_equal(proto_encode_job(&b, &bad), PROTO_EINVAL);

    /* Meshes: the bytes, a round trip, and every inconsistency refused by both sides. */
    float v[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    uint32_t tri[6] = {0, 1, 2, 0, 2, 3};
    mesh_set_t ms;
    mesh_set_init(&ms);
    ms.m[4] = (mesh_t){4, 2, v, tri};
    proto_job_t mj = {.job = 5, .scene = "x", .meshes = &ms};
    assert_int_equal(proto_encode_job(&b, &mj), 0);
    size_t at = 12 + 8 + 4 + 1;             /* the mesh count */
    assert_int_equal(b.len, at + 4 + 12 + 48 + 24);
    assert_int_equal(b.data[at], 1);
    assert_int_equal(b.data[at + 4], 4);    /* the section */
    assert_int_equal(b.data[at + 8], 4);    /* vertices */
    assert_int_equal(b.data[at + 12], 2);   /* triangles */
    assert_int_equal(proto_decode_job(b.data, b.len, &out, s_err, sizeof s_err), 0);
    assert_non_null(out.meshes);
    assert_int_equal(out.meshes->m[4].nt, 2);
    assert_int_equal(out.meshes->m[0].nt, 0);
    assert_memory_equal(out.meshes->m[4].v, v, sizeof v);
    assert_memory_equal(out.meshes->m[4].tri, tri, sizeof tri);
    proto_job_free(&out);
    d = xmalloc(b.len);
    struct { size_t off; uint32_t v; int rc; } bads[] = {
        {at + 4, 8, PROTO_EINVAL},                      /* section out of range */
        {at, 9, PROTO_EINVAL},                          /* more meshes than sections */
        {at, 2, PROTO_ETRUNC},                          /* a second mesh that is not there */
        {at + 12, 0, PROTO_ELONG},                      /* a mesh of no triangles */
        {at + 12, 0x7fffffff, PROTO_ELONG},             /* over MESH_MAX_TRIANGLES */
        {at + 8, 0x100000, PROTO_ETRUNC},               /* vertices that are not there */
        {at + 16 + 48 + 20, 4, PROTO_EINVAL},           /* an index past the vertices */
        {at + 16 + 8, 0x7fc00000u, PROTO_EINVAL},       /* a NaN vertex */
    };
    for (size_t i = 0; i < sizeof bads / sizeof bads[0]; i++) {
        memcpy(d, b.data, b.len);
        s_put32(d + bads[i].off, bads[i].v);
        assert_int_equal(proto_decode_job(d, b.len, &out, s_err, sizeof s_err), bads[i].rc);
        assert_null(out.meshes);
    }
    free(d);
    tri[5] = 4;
    assert_int_equal(proto_encode_job(&b, &mj), PROTO_EINVAL);
    proto_buf_free(&b);
}

static void test_header_bytes(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    int type = 0;
    assert_int_equal(proto_encode_empty(&b, PROTO_HEARTBEAT), 0);
    static const unsigned char hb[12] = {'S', 'T', 'F', '1', PROTO_VERSION, 0, PROTO_HEARTBEAT, 0,
                                         0, 0, 0, 0};
    assert_int_equal(b.len, 12);
    assert_memory_equal(b.data, hb, 12);
    assert_int_equal(proto_peek_type(b.data, b.len, &type, s_err, sizeof s_err), 0);
    assert_int_equal(type, PROTO_HEARTBEAT);

    proto_tile_t t = {.job = 0x1122334455667788ull, .frame = -2, .tile = 0x01020304u, .attempt = 5,
                    .rect = {.x0 = 256, .y0 = 1, .w = 64, .h = 0x102}};
    assert_int_equal(proto_encode_tile(&b, &t), 0);
    static const unsigned char tb[56] = {
        'S', 'T', 'F', '1', PROTO_VERSION, 0, PROTO_TILE, 0, 44, 0, 0, 0,
        0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11, 0xfe, 0xff, 0xff, 0xff,
        4, 3, 2, 1, 5, 0, 0, 0, 0, 1, 0, 0, 1, 0, 0, 0, 64, 0, 0, 0, 2, 1, 0, 0,
        0, 0, 0, 0, 0, 0, 0, 0};     /* the error target: 0, the scene's */
    assert_int_equal(b.len, 56);
    assert_memory_equal(b.data, tb, 56);

    /* 1.5 = 0x3FF8000000000000: seconds sit after job, frame, tile, attempt and rect. */
    proto_result_t r = {.rect = {0, 0, 1, 1}, .seconds = 1.5, .channels = 4, .pixels = (float[4]){1.0f, -2.0f, 0, 0}};
    assert_int_equal(proto_encode_result(&b, &r), 0);
    static const unsigned char sec[8] = {0, 0, 0, 0, 0, 0, 0xf8, 0x3f};
    assert_memory_equal(b.data + 48, sec, 8);
    static const unsigned char px[8] = {0, 0, 0x80, 0x3f, 0, 0, 0, 0xc0}; /* 1.0f, -2.0f */
    static const unsigned char ch[4] = {4, 0, 0, 0};        /* channels, after samples */
    assert_memory_equal(b.data + 64, ch, 4);
    assert_memory_equal(b.data + 104, px, 8);   /* after the error sum, capped, rounds, flags */
    assert_int_equal(b.len, 104 + 16);
    proto_buf_free(&b);
}

static void test_roundtrip_fields(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    int k, type;

    s_sample(4, &b);
    proto_hello_t h;
    assert_int_equal(proto_decode_hello(b.data, b.len, &h, s_err, sizeof s_err), 0);
    assert_string_equal(h.name, "host:42");
    assert_int_equal(h.pid, 42);
    assert_int_equal(h.cores, 16);
    assert_int_equal(h.threads, 3);
    proto_hello_free(&h);

    s_sample(5, &b);
    proto_ready_t rd;
    assert_int_equal(proto_decode_ready(b.data, b.len, &rd, s_err, sizeof s_err), 0);
    assert_int_equal(rd.credit, 48);
    s_sample(19, &b);
    proto_welcome_t wm;
    assert_int_equal(proto_decode_welcome(b.data, b.len, &wm, s_err, sizeof s_err), 0);
    assert_int_equal(wm.heartbeat_ms, 250);
    proto_welcome_t bad = {.heartbeat_ms = PROTO_MAX_HEARTBEAT_MS + 1};
    assert_int_equal(proto_encode_welcome(&b, &bad), PROTO_EINVAL);
    bad.heartbeat_ms = PROTO_MIN_HEARTBEAT_MS - 1;
    assert_int_equal(proto_encode_welcome(&b, &bad), PROTO_EINVAL);
    s_sample(19, &b);
    b.data[PROTO_HEADER_SIZE] = 5;              /* 5 ms, below the minimum */
    b.data[PROTO_HEADER_SIZE + 1] = 0;
    assert_int_equal(proto_decode_welcome(b.data, b.len, &wm, s_err, sizeof s_err), PROTO_EINVAL);
    assert_int_equal(wm.heartbeat_ms, 0);

    s_sample(8, &b);
    proto_tile_t t;
    assert_int_equal(proto_decode_tile(b.data, b.len, &t, s_err, sizeof s_err), 0);
    assert_true(t.job == 9 && t.frame == 2 && t.tile == 33 && t.attempt == 2);
    assert_true(t.rect.x0 == 64 && t.rect.y0 == 128 && t.rect.w == 3 && t.rect.h == 2);
    assert_true(t.target == 0.0045);

    s_sample(9, &b);
    proto_result_t r;
    assert_int_equal(proto_decode_result(b.data, b.len, &r, s_err, sizeof s_err), 0);
    assert_true(r.job == 9 && r.frame == 2 && r.tile == 33 && r.attempt == 2);
    assert_true(r.rect.w == 3 && r.rect.h == 2 && r.seconds == 1.5 && r.samples == 384);
    assert_true(r.err2.lo == 0x8000000000000001ull && r.err2.hi == 3 && r.capped == 6 && r.rounds == 5);
    assert_int_equal(r.flags, PROTO_RESULT_FLOOR);
    assert_memory_equal(r.pixels, s_pix, sizeof s_pix); /* bit-exact, NaN included */
    proto_result_free(&r);

    s_sample(10, &b);
    proto_tile_failed_t f;
    assert_int_equal(proto_decode_tile_failed(b.data, b.len, &f, s_err, sizeof s_err), 0);
    assert_true(f.job == 9 && f.frame == 2 && f.tile == 33 && f.attempt == 1);
    assert_string_equal(f.message, "out of memory");
    proto_tile_failed_free(&f);

    s_sample(11, &b);
    proto_submit_t s;
    assert_int_equal(proto_decode_submit(b.data, b.len, &s, s_err, sizeof s_err), 0);
    assert_string_equal(s.scene, "[image]\nwidth=64\n");
    assert_string_equal(s.output, "/tmp/o/f%04d.exr");
    assert_true(s.first == 1 && s.last == 45 && s.priority == -1);
    assert_string_equal(s.frames, "1-48x4");
    assert_int_equal(s.flags, PROTO_SUBMIT_SKIP_EXISTING | PROTO_SUBMIT_FRAME_LIST);
    proto_submit_free(&s);

    for (k = 12; k <= 14; k++) {
        type = s_sample(k, &b);
        proto_reply_t rp;
        assert_int_equal(proto_decode_reply(b.data, b.len, type, &rp, s_err, sizeof s_err), 0);
        assert_int_equal(rp.status, k == 12 ? PROTO_ST_OK : PROTO_ST_NOTFOUND);
        assert_true(rp.job == (k == 12 ? 77u : 0u));
        assert_string_equal(rp.message, k == 12 ? "" : "no job 5");
        proto_reply_free(&rp);
    }

    for (k = 15; k <= 16; k++) {
        type = s_sample(k, &b);
        proto_job_req_t jr;
        assert_int_equal(proto_decode_job_req(b.data, b.len, type, &jr, s_err, sizeof s_err), 0);
        assert_true(jr.job == 5);
    }

    s_sample(17, &b);
    proto_status_reply_t sr;
    assert_int_equal(proto_decode_status_reply(b.data, b.len, &sr, s_err, sizeof s_err), 0);
    assert_int_equal(sr.count, 2);
    for (int i = 0; i < 2; i++) {
        const proto_job_info_t *a = &sr.jobs[i], *e = &s_jobs[i];
        assert_true(a->id == e->id && a->state == e->state && a->frame == e->frame);
        assert_true(a->frames_done == e->frames_done && a->frames_total == e->frames_total);
        assert_true(a->tiles_done == e->tiles_done && a->tiles_total == e->tiles_total);
        assert_true(a->tiles_inflight == e->tiles_inflight && a->workers == e->workers);
        assert_true(a->eta == e->eta && a->priority == e->priority);
        assert_string_equal(a->message, e->message);
        assert_string_equal(a->output, e->output);
        assert_true(a->first == e->first && a->last == e->last);
        assert_string_equal(a->scene, e->scene);
        assert_true(a->submitted == e->submitted && a->started == e->started &&
                    a->ended == e->ended && a->error == e->error);
        assert_true(a->paused_s == e->paused_s && a->nafter == e->nafter);
        for (uint32_t k = 0; k < e->nafter; k++) assert_true(a->after[k] == e->after[k]);
    }
    proto_status_reply_free(&sr);
    /* A frame range backwards or a time that is not a time is refused by both ends. */
    proto_job_info_t badj = s_jobs[0];
    proto_status_reply_t one = {.count = 1, .jobs = &badj};
    badj.first = 5;
    badj.last = 4;
    assert_int_equal(proto_encode_status_reply(&b, &one), PROTO_EINVAL);
    badj = s_jobs[0];
    badj.ended = -1;
    assert_int_equal(proto_encode_status_reply(&b, &one), PROTO_EINVAL);
    badj.ended = NAN;
    assert_int_equal(proto_encode_status_reply(&b, &one), PROTO_EINVAL);
    badj = s_jobs[0];
    badj.error = NAN;
    assert_int_equal(proto_encode_status_reply(&b, &one), PROTO_EINVAL);
    badj = s_jobs[0];
    badj.paused_s = -1;
    assert_int_equal(proto_encode_status_reply(&b, &one), PROTO_EINVAL);
    badj = s_jobs[0];
    badj.nafter = PROTO_MAX_AFTER + 1;
    assert_int_equal(proto_encode_status_reply(&b, &one), PROTO_EINVAL);

    s_sample(18, &b);
    proto_workers_reply_t wr;
    assert_int_equal(proto_decode_workers_reply(b.data, b.len, &wr, s_err, sizeof s_err), 0);
    assert_int_equal(wr.count, 2);
    for (int i = 0; i < 2; i++) {
        const proto_worker_info_t *a = &wr.workers[i], *e = &s_workers[i];
        assert_string_equal(a->name, e->name);
        assert_true(a->pid == e->pid && a->cores == e->cores && a->threads == e->threads);
        assert_true(a->state == e->state);
        assert_true(a->tiles_done == e->tiles_done && a->tiles_inflight == e->tiles_inflight);
        assert_true(a->last_seen == e->last_seen && a->failures == e->failures);
    }
    proto_workers_reply_free(&wr);

    proto_status_reply_t empty = {0};
    assert_int_equal(proto_encode_status_reply(&b, &empty), 0);
    assert_int_equal(b.len, 16);
    assert_int_equal(proto_decode_status_reply(b.data, b.len, &sr, s_err, sizeof s_err), 0);
    assert_int_equal(sr.count, 0);
    proto_status_reply_free(&sr);
    proto_buf_free(&b);
}

/* ---- generic rejections over every sample ---- */

static void test_reject_framing(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    int type;
    for (int k = 0; (type = s_sample(k, &b)) != 0; k++) {
        size_t n = b.len;
        unsigned char *m = xmalloc(n + 1);
        memcpy(m, b.data, n);
        assert_int_equal(s_decode_any(type, m, n), 0);
        for (size_t cut = 0; cut < n; cut++)
            assert_int_equal(s_decode_any(type, m, cut), PROTO_ETRUNC);
        m[n] = 0;
        assert_int_equal(s_decode_any(type, m, n + 1), PROTO_ELONG);
        /* The same extra byte, declared in the header: left over after the last field. */
        s_put32(m + 8, (uint32_t)(n + 1 - PROTO_HEADER_SIZE));
        assert_int_equal(s_decode_any(type, m, n + 1), PROTO_ELONG);
        s_put32(m + 8, (uint32_t)(n - PROTO_HEADER_SIZE + 1));
        assert_int_equal(s_decode_any(type, m, n), PROTO_ETRUNC);
        if (n > PROTO_HEADER_SIZE) {
            s_put32(m + 8, (uint32_t)(n - PROTO_HEADER_SIZE - 1));
            assert_int_equal(s_decode_any(type, m, n), PROTO_ELONG);
        }
        s_put32(m + 8, (uint32_t)(n - PROTO_HEADER_SIZE));
        m[3] = '2';
        assert_int_equal(s_decode_any(type, m, n), PROTO_EMAGIC);
        m[3] = '1';
        m[4] = PROTO_VERSION + 1;
        assert_int_equal(s_decode_any(type, m, n), PROTO_EVERSION);
        char want[64];
        snprintf(want, sizeof want, "version %d, we speak %d", PROTO_VERSION + 1, PROTO_VERSION);
        assert_non_null(strstr(s_err, want));
        m[4] = PROTO_VERSION;
        m[6] = PROTO_TYPE_END;
        assert_int_equal(proto_peek_type(m, n, &type, s_err, sizeof s_err), PROTO_ETYPE);
        m[6] = 0;
        assert_int_equal(proto_peek_type(m, n, &type, s_err, sizeof s_err), PROTO_ETYPE);
        /* A valid message handed to the wrong decoder. */
        m[6] = (unsigned char)(type == PROTO_TILE ? PROTO_RESULT : PROTO_TILE);
        assert_int_equal(s_decode_any(type, m, n), PROTO_ETYPE);
        free(m);
    }
    assert_int_equal(proto_peek_type(b.data, (size_t)PROTO_MAX_MSG + 1, &type, s_err, sizeof s_err),
                     PROTO_ELONG);
    assert_int_equal(proto_encode_empty(&b, PROTO_TILE), PROTO_ETYPE);
    assert_int_equal(b.len, 0);
    proto_buf_free(&b);
}

/* ---- message-specific rejections ---- */

/* FRAME offsets: nsteps after the header, job, frame, tc and step_dt. */
#define FR_NSTEPS (12 + 8 + 4 + 16)
#define FR_STEP_T (FR_NSTEPS + 2)

static void test_reject_frame(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    proto_frame_t m;
    pset_t got;
    s_sample(7, &b);
    size_t n = b.len;
    unsigned char *d = xmalloc(n);

    /* Step counts no longer summing to n. */
    memcpy(d, b.data, n);
    size_t counts = FR_STEP_T + 5 * 4;
    s_put32(d + counts, 4);
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);
    assert_null(m.pset);
    assert_true(got.n == 0 && got.x == NULL);

    /* Counts and n both huge: the size check must come before any allocation. */
    s_put32(d + counts, 0xffffffffu);
    for (int j = 1; j < 5; j++) s_put32(d + counts + 4 * (size_t)j, 0);
    s_put32(d + counts + 20, 0xffffffffu);
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_ETRUNC);
    for (int j = 0; j < 5; j++) s_put32(d + counts + 4 * (size_t)j, 0xffffffffu);
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);

    /* nsteps over the limit. */
    memcpy(d, b.data, n);
    d[FR_NSTEPS] = PSET_MAX_STEPS + 1;
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);
    d[FR_NSTEPS] = 0xff;
    d[FR_NSTEPS + 1] = 0xff;
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);

    /* step_t out of order, and NaN. */
    memcpy(d, b.data, n);
    memcpy(d + FR_STEP_T + 4, d + FR_STEP_T, 4);
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);
    memcpy(d, b.data, n);
    s_put32(d + FR_STEP_T, 0x7fc00000u);
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);

    /* A non-finite position (the first x). */
    memcpy(d, b.data, n);
    size_t points = counts + 5 * 4 + 4;
    s_put32(d + points, 0x7f800000u);
    assert_int_equal(proto_decode_frame(d, n, &m, &got, s_err, sizeof s_err), PROTO_EINVAL);

    /* Encoders refuse what decoders refuse. */
    pset_t ps;
    s_make_pset(&ps, 3);
    proto_frame_t in = {.pset = NULL};
    assert_int_equal(proto_encode_frame(&b, &in), PROTO_EINVAL);
    in.pset = &ps;
    ps.nsteps = PSET_MAX_STEPS + 1;
    assert_int_equal(proto_encode_frame(&b, &in), PROTO_EINVAL);
    assert_int_equal(b.len, 0);
    ps.nsteps = 3;
    float keep_t = ps.t[0];
    ps.t[0] = 99.0f; /* a point whose time is no step's */
    assert_int_equal(proto_encode_frame(&b, &in), PROTO_EINVAL);
    ps.t[0] = keep_t;
    float keep = ps.y[1];
    ps.y[1] = NAN;
    assert_int_equal(proto_encode_frame(&b, &in), PROTO_EINVAL);
    ps.y[1] = keep;
    double keep_dt = ps.step_dt;
    ps.step_dt = INFINITY;
    assert_int_equal(proto_encode_frame(&b, &in), PROTO_EINVAL);
    ps.step_dt = keep_dt;
    assert_int_equal(proto_encode_frame(&b, &in), 0);
    pset_free(&ps);
    free(d);
    proto_buf_free(&b);
}

static void test_reject_rects(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    proto_tile_t t;
    static const proto_rect_t bad[] = {
        {-1, 0, 8, 8}, {0, -5, 8, 8}, {0, 0, 0, 8}, {0, 0, 8, -1}, {0, 0, INT32_MIN, 8},
        {PROTO_MAX_DIM - 7, 0, 8, 8}, {0, 0, PROTO_MAX_DIM + 1, 1}, {INT32_MAX, 0, INT32_MAX, 1},
        {0, 0, PROTO_MAX_DIM, PROTO_MAX_DIM}, {0, 0, 8192, 4096},
    };
    s_sample(8, &b);
    unsigned char d[56];
    assert_int_equal(b.len, 56);
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        memcpy(d, b.data, 56);
        s_put32(d + 32, (uint32_t)bad[i].x0);
        s_put32(d + 36, (uint32_t)bad[i].y0);
        s_put32(d + 40, (uint32_t)bad[i].w);
        s_put32(d + 44, (uint32_t)bad[i].h);
        assert_int_equal(proto_decode_tile(d, 56, &t, s_err, sizeof s_err), PROTO_EINVAL);
        proto_tile_t in = {.rect = bad[i]};
        assert_int_equal(proto_encode_tile(&b, &in), PROTO_EINVAL);
        s_sample(8, &b);
    }
    /* A negative, NaN or infinite error target: refused both ways. */
    static const double bad_target[] = {-0.001, NAN, INFINITY};
    for (size_t i = 0; i < sizeof bad_target / sizeof bad_target[0]; i++) {
        memcpy(d, b.data, 56);
        memcpy(d + 48, &bad_target[i], 8);      /* little-endian, as the wire */
        assert_int_equal(proto_decode_tile(d, 56, &t, s_err, sizeof s_err), PROTO_EINVAL);
        assert_non_null(strstr(s_err, "error target"));
        proto_tile_t in = {.rect = {0, 0, 8, 8}, .target = bad_target[i]};
        assert_int_equal(proto_encode_tile(&b, &in), PROTO_EINVAL);
        s_sample(8, &b);
    }
    /* The largest legal tiles. */
    proto_tile_t in = {.rect = {PROTO_MAX_DIM - 1, 0, 1, PROTO_MAX_DIM}};
    assert_int_equal(proto_encode_tile(&b, &in), 0);
    in.rect = (proto_rect_t){0, 0, 4096, 4096};
    assert_int_equal(proto_encode_tile(&b, &in), 0);
    assert_int_equal(proto_decode_tile(b.data, b.len, &t, s_err, sizeof s_err), 0);
    proto_buf_free(&b);
}

static void test_reject_result(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    proto_result_t r;
    s_sample(9, &b);
    size_t n = b.len;
    unsigned char *d = xmalloc(n);
    /* One RGBA pixel short, with the header kept consistent. */
    memcpy(d, b.data, n);
    s_put32(d + 100, 20);
    s_put32(d + 8, (uint32_t)(n - 16 - PROTO_HEADER_SIZE));
    assert_int_equal(proto_decode_result(d, n - 16, &r, s_err, sizeof s_err), PROTO_EINVAL);
    assert_null(r.pixels);
    /* A count that would overflow 4 * count in 32 bits. */
    memcpy(d, b.data, n);
    s_put32(d + 100, 0x40000001u);
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_EINVAL);
    /* A legal 4096x4096 rect whose 256 MiB of pixels are not there: no allocation. */
    memcpy(d, b.data, n);
    s_put32(d + 40, 4096);
    s_put32(d + 44, 4096);
    s_put32(d + 100, 4096u * 4096u * 4u);
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_ETRUNC);
    /* The same tile with 5 channels is more than a RESULT may carry; 3 are too few. */
    s_put32(d + 64, 5);
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_ELONG);
    s_put32(d + 64, 3);
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_EINVAL);
    s_put32(d + 64, 4);
    /* Negative and NaN seconds. */
    memcpy(d, b.data, n);
    d[55] = 0xbf;
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_EINVAL);
    d[55] = 0x7f;
    d[54] = 0xf8;
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_EINVAL);
    /* Flags it does not know. */
    memcpy(d, b.data, n);
    s_put32(d + 96, 2);
    assert_int_equal(proto_decode_result(d, n, &r, s_err, sizeof s_err), PROTO_EINVAL);
    assert_non_null(strstr(s_err, "flags"));
    proto_result_t in = {.rect = {0, 0, 2, 2}, .channels = 4, .pixels = NULL};
    assert_int_equal(proto_encode_result(&b, &in), PROTO_EINVAL);
    free(d);
    proto_buf_free(&b);
}

/* proto_max_to_master is exactly a full tile's RESULT, and no SUBMIT is longer than it. */
static void test_max_to_master(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    /* The widest pixels a tile of that edge may carry. */
    const int edges[] = {1, 32, 64};
    for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++) {
        int e = edges[i];
        uint32_t ch = (size_t)e * e * PASSES_MAX_CHANNELS <= PROTO_MAX_TILE_FLOATS
                          ? PASSES_MAX_CHANNELS : (uint32_t)(PROTO_MAX_TILE_FLOATS / ((size_t)e * e));
        float *px = xcalloc((size_t)e * e * ch, sizeof(float));
        proto_result_t r = {.job = 1, .frame = 1, .rect = {0, 0, e, e}, .channels = ch, .pixels = px};
        assert_int_equal(proto_encode_result(&b, &r), 0);
        size_t bound = proto_max_to_master((uint32_t)(e * e));
        assert_true(b.len <= bound);
        /* Past the longest SUBMIT (the bound of a 1-pixel tile), the RESULT term rules. */
        if (b.len > proto_max_to_master(1)) assert_int_equal(b.len, bound);
        free(px);
    }
    /* A full-size tile: the RESULT's floats are capped, whatever the channels. */
    assert_int_equal(proto_max_to_master(PROTO_MAX_TILE_PIXELS),
                     PROTO_HEADER_SIZE + 92 + PROTO_MAX_TILE_FLOATS * sizeof(float));
    char *big = xmalloc(PROTO_MAX_STR + 1);
    memset(big, 'a', PROTO_MAX_STR);
    big[PROTO_MAX_STR] = 0;
    big[0] = '/';
    /* The longest frame list: "1,1,...,1, 2" (frames 1-2). */
    char *list = xmalloc(ARGS_MAX_FRAME_LIST + 1);
    size_t k = 0;
    while (k + 5 <= ARGS_MAX_FRAME_LIST) k += (size_t)snprintf(list + k, 3, "1,");
    while (k < ARGS_MAX_FRAME_LIST - 1) list[k++] = ' ';
    list[k++] = '2';
    list[k] = '\0';
    assert_int_equal(strlen(list), ARGS_MAX_FRAME_LIST);
    uint64_t after[PROTO_MAX_AFTER];
    for (int i = 0; i < PROTO_MAX_AFTER; i++) after[i] = (uint64_t)i + 1;
    proto_submit_t sub = {.scene = big, .first = 1, .last = 2, .output = big,
                          .flags = PROTO_SUBMIT_ALL, .frames = list, .nafter = PROTO_MAX_AFTER,
                          .after = after};
    assert_int_equal(proto_encode_submit(&b, &sub), 0);
    free(list);
    assert_int_equal(b.len, proto_max_to_master(1));
    free(big);
    proto_buf_free(&b);
}

static void test_reject_strings_and_lists(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    proto_hello_t h;
    s_sample(4, &b);
    size_t n = b.len;
    unsigned char *d = xmalloc(n);
    /* name length: past the end, over the limit, and with a NUL inside. */
    memcpy(d, b.data, n);
    s_put32(d + 12, 1000);
    assert_int_equal(proto_decode_hello(d, n, &h, s_err, sizeof s_err), PROTO_ETRUNC);
    s_put32(d + 12, PROTO_MAX_STR + 1);
    assert_int_equal(proto_decode_hello(d, n, &h, s_err, sizeof s_err), PROTO_ELONG);
    s_put32(d + 12, 0xffffffffu);
    assert_int_equal(proto_decode_hello(d, n, &h, s_err, sizeof s_err), PROTO_ELONG);
    memcpy(d, b.data, n);
    d[18] = 0;
    assert_int_equal(proto_decode_hello(d, n, &h, s_err, sizeof s_err), PROTO_EINVAL);
    assert_null(h.name);
    free(d);

    /* List counts that would overflow count * sizeof(record). */
    proto_status_reply_t sr;
    proto_workers_reply_t wr;
    s_sample(17, &b);
    s_put32(b.data + 12, 0xffffffffu);
    assert_int_equal(proto_decode_status_reply(b.data, b.len, &sr, s_err, sizeof s_err), PROTO_ETRUNC);
    s_put32(b.data + 12, 3);
    assert_int_equal(proto_decode_status_reply(b.data, b.len, &sr, s_err, sizeof s_err), PROTO_ETRUNC);
    s_put32(b.data + 12, 2);
    b.data[12 + 4 + 8] = PROTO_JOB_END; /* first job's state */
    assert_int_equal(proto_decode_status_reply(b.data, b.len, &sr, s_err, sizeof s_err), PROTO_EINVAL);
    assert_null(sr.jobs);
    s_sample(18, &b);
    s_put32(b.data + 12, 0x80000000u);
    assert_int_equal(proto_decode_workers_reply(b.data, b.len, &wr, s_err, sizeof s_err), PROTO_ETRUNC);

    /* LOGS_REPLY: counts past the bytes or the limit, seq going back, bad kinds and times. */
    proto_logs_reply_t lr;
    s_sample(22, &b);
    s_put32(b.data + 12 + 12, 0xffffffffu);          /* count, after job and state */
    assert_int_equal(proto_decode_logs_reply(b.data, b.len, &lr, s_err, sizeof s_err), PROTO_ELONG);
    s_put32(b.data + 12 + 12, 4);
    assert_int_equal(proto_decode_logs_reply(b.data, b.len, &lr, s_err, sizeof s_err), PROTO_ETRUNC);
    s_put32(b.data + 12 + 12, 3);
    b.data[12 + 16] = 11;                            /* the first seq after the second */
    assert_int_equal(proto_decode_logs_reply(b.data, b.len, &lr, s_err, sizeof s_err), PROTO_EINVAL);
    assert_null(lr.events);
    proto_event_t bad_ev[3];
    memcpy(bad_ev, s_events, sizeof bad_ev);
    proto_logs_reply_t bad = {.job = 9, .state = PROTO_JOB_FAILED, .count = 3, .events = bad_ev};
    bad_ev[1].seq = 4;
    assert_int_equal(proto_encode_logs_reply(&b, &bad), PROTO_EINVAL);
    bad_ev[1].seq = 9;
    bad_ev[2].kind = "";
    assert_int_equal(proto_encode_logs_reply(&b, &bad), PROTO_EINVAL);
    bad_ev[2].kind = "a-kind-name-longer-than-32-chars-x";
    assert_int_equal(proto_encode_logs_reply(&b, &bad), PROTO_EINVAL);
    bad_ev[2].kind = "done";
    bad_ev[0].time = -1;
    assert_int_equal(proto_encode_logs_reply(&b, &bad), PROTO_EINVAL);
    bad_ev[0].time = NAN;
    assert_int_equal(proto_encode_logs_reply(&b, &bad), PROTO_EINVAL);
    bad_ev[0].time = 1;
    assert_int_equal(proto_encode_logs_reply(&b, &bad), 0);
    bad.state = PROTO_JOB_END;
    assert_int_equal(proto_encode_logs_reply(&b, &bad), PROTO_EINVAL);
    proto_logs_req_t lq = {.job = 0};
    assert_int_equal(proto_encode_logs_req(&b, &lq), PROTO_EINVAL);

    /* Bad enums and values in the small messages. */
    proto_reply_t rp;
    s_sample(14, &b);
    s_put32(b.data + 12, 0);
    assert_int_equal(proto_decode_reply(b.data, b.len, PROTO_ERROR, &rp, s_err, sizeof s_err), PROTO_EINVAL);
    s_put32(b.data + 12, PROTO_ST_END);
    assert_int_equal(proto_decode_reply(b.data, b.len, PROTO_ERROR, &rp, s_err, sizeof s_err), PROTO_EINVAL);
    proto_submit_t unknown = {.scene = "[a]\n", .first = 1, .last = 2, .output = "/o.exr",
                              .flags = PROTO_SUBMIT_ALL + 1};
    assert_int_equal(proto_encode_submit(&b, &unknown), PROTO_EINVAL);
    proto_submit_t s = {.scene = "[a]\n", .first = 1, .last = 2, .output = "rel/out.exr"};
    assert_int_equal(proto_encode_submit(&b, &s), PROTO_EINVAL);
    s.output = "/abs/out.exr";
    s.first = 3;
    assert_int_equal(proto_encode_submit(&b, &s), PROTO_EINVAL);
    /* A frame list must parse and span first..last exactly. */
    s.first = 1;
    s.last = 45;
    static const char *const bad_lists[] = {"1-48x0", "2-48x4", "1-49", "1,5,x", "0,45"};
    for (size_t i = 0; i < sizeof bad_lists / sizeof bad_lists[0]; i++) {
        s.frames = bad_lists[i];
        assert_int_equal(proto_encode_submit(&b, &s), PROTO_EINVAL);
    }
    s.frames = "1-48x4";
    assert_int_equal(proto_encode_submit(&b, &s), 0);
    proto_submit_t back;
    assert_int_equal(proto_decode_submit(b.data, b.len, &back, s_err, sizeof s_err), 0);
    assert_string_equal(back.frames, "1-48x4");
    assert_true(back.flags & PROTO_SUBMIT_FRAME_LIST);
    proto_submit_free(&back);
    s.frames = "";
    assert_int_equal(proto_encode_submit(&b, &s), 0);
    assert_int_equal(proto_decode_submit(b.data, b.len, &back, s_err, sizeof s_err), 0);
    assert_string_equal(back.frames, "");
    assert_false(back.flags & PROTO_SUBMIT_FRAME_LIST);
    proto_submit_free(&back);
    /* The flag set by hand with no list after it: the message ends early. */
    s_put32(b.data + b.len - 4, PROTO_SUBMIT_FRAME_LIST);
    assert_int_not_equal(proto_decode_submit(b.data, b.len, &back, s_err, sizeof s_err), 0);
    proto_hello_t hh = {.name = "", .pid = 1, .cores = 1, .threads = 1};
    assert_int_equal(proto_encode_hello(&b, &hh), PROTO_EINVAL);
    proto_ready_t rd = {.credit = PROTO_MAX_CREDIT + 1};
    assert_int_equal(proto_encode_ready(&b, &rd), PROTO_EINVAL);
    proto_job_req_t jr = {0};
    assert_int_equal(proto_encode_job_req(&b, PROTO_CANCEL, &jr), PROTO_EINVAL);
    assert_int_equal(proto_encode_job_req(&b, PROTO_STATUS, &jr), 0);
    proto_buf_free(&b);
}

/* ---- FRAME_DELTA ---- */

/* Decodes FRAME bytes of the same set as the delta's and compares the two sets bit for bit. */
static void s_same_as_frame(const pset_t *got, const pset_t *full_set, uint64_t job, int32_t frame)
{
    proto_buf_t b = {0};
    proto_frame_t in = {.job = job, .frame = frame, .pset = full_set}, out;
    pset_t want;
    assert_int_equal(proto_encode_frame(&b, &in), 0);
    assert_int_equal(proto_decode_frame(b.data, b.len, &out, &want, s_err, sizeof s_err), 0);
    assert_int_equal(got->n, want.n);
    assert_int_equal(got->nsteps, want.nsteps);
    assert_memory_equal(&got->tc, &want.tc, sizeof want.tc);
    assert_memory_equal(&got->step_dt, &want.step_dt, sizeof want.step_dt);
    assert_memory_equal(got->step_t, want.step_t, sizeof(float) * (size_t)want.nsteps);
    if (want.n) {
        assert_memory_equal(got->x, want.x, sizeof(float) * want.n);
        assert_memory_equal(got->y, want.y, sizeof(float) * want.n);
        assert_memory_equal(got->z, want.z, sizeof(float) * want.n);
        assert_memory_equal(got->t, want.t, sizeof(float) * want.n);
        assert_memory_equal(got->id, want.id, sizeof(uint32_t) * want.n);
    }
    pset_free(&want);
    proto_buf_free(&b);
}

/* A frame told as a delta decodes to exactly what its FRAME decodes to; the bytes are the new
 * step, the counts and the indices of the points that left, laid out by hand. */
static void test_frame_delta(void **state)
{
    (void)state;
    const proto_frame_t *base = s_delta_base();
    proto_buf_t b = {0};
    for (int drop = 0; drop < 2; drop++) {
        pset_t next, got;
        s_make_next(base->pset, &next, drop);
        proto_frame_t m = {.job = base->job, .frame = -3, .pset = &next}, out;
        assert_int_equal(proto_encode_frame_delta(&b, &m, base), 0);
        /* base steps hold 3, 0, 5, 6, 7 points; the delta keeps the first 4 steps. Header, job
         * 8, frame 4, base 4, tc 8, step_dt 8, nsteps 2, new 2, one step_t and count 8, four
         * left counts 16, n 4, 2 new points 24, and the left indices: point 1 of the steps of
         * 3, 5 and 6 points when drop is set. */
        assert_int_equal(b.len, 12 + 36 + 8 + 16 + 4 + 24 + (drop ? 12 : 0));
        size_t at_left = 12 + 36 + 8;
        static const uint32_t nleft[2][4] = {{0, 0, 0, 0}, {1, 0, 1, 1}};
        for (int k = 0; k < 4; k++) {
            const unsigned char *p = b.data + at_left + 4 * (size_t)k;
            assert_int_equal(p[0] | p[1] << 8 | p[2] << 16 | (uint32_t)p[3] << 24, nleft[drop][k]);
        }
        if (drop)
            for (int k = 0; k < 3; k++) assert_int_equal(b.data[at_left + 16 + 4 * (size_t)k], 1);
        uint64_t job;
        int32_t frame, bf;
        assert_int_equal(proto_peek_frame_delta(b.data, b.len, &job, &frame, &bf, s_err, sizeof s_err), 0);
        assert_true(job == base->job && frame == -3 && bf == -4);
        assert_int_equal(proto_decode_frame_delta(b.data, b.len, base, &out, &got, s_err,
                                                  sizeof s_err), 0);
        assert_true(out.job == base->job && out.frame == -3 && out.pset == &got);
        s_same_as_frame(&got, &next, base->job, -3);
        pset_free(&got);

        /* Another base frame, another job, or no base: refused, and nothing is left to free. */
        proto_frame_t other = *base;
        other.frame = -5;
        assert_int_equal(proto_decode_frame_delta(b.data, b.len, &other, &out, &got, s_err,
                                                  sizeof s_err), PROTO_EINVAL);
        assert_non_null(strstr(s_err, "set held is frame -5"));
        assert_true(got.n == 0 && got.x == NULL && out.pset == NULL);
        other = *base;
        other.job++;
        assert_int_equal(proto_decode_frame_delta(b.data, b.len, &other, &out, &got, s_err,
                                                  sizeof s_err), PROTO_EINVAL);
        assert_int_equal(proto_decode_frame_delta(b.data, b.len, NULL, &out, &got, s_err,
                                                  sizeof s_err), PROTO_EINVAL);
        pset_free(&next);
    }

    /* A chain of deltas, each on the last one decoded, stays the sets the frames hold. */
    pset_t cur, held;
    pset_init(&held);
    s_make_pset(&cur, 1);
    proto_frame_t hf = {.job = 3, .frame = 1, .pset = &cur}, out;
    assert_int_equal(proto_encode_frame(&b, &hf), 0);
    assert_int_equal(proto_decode_frame(b.data, b.len, &hf, &held, s_err, sizeof s_err), 0);
    pset_free(&cur);
    for (int f = 2; f < 9; f++) {
        pset_t next, got;
        s_make_next(&held, &next, f % 3 == 0);
        proto_frame_t m = {.job = 3, .frame = f, .pset = &next};
        proto_frame_t hb = {.job = 3, .frame = f - 1, .pset = &held};
        assert_int_equal(proto_encode_frame_delta(&b, &m, &hb), 0);
        assert_int_equal(proto_decode_frame_delta(b.data, b.len, &hb, &out, &got, s_err,
                                                  sizeof s_err), 0);
        s_same_as_frame(&got, &next, 3, f);
        assert_int_equal(got.nsteps, f < 5 ? f : 5);
        pset_free(&next);
        pset_free(&held);
        held = got;
    }
    pset_free(&held);
    proto_buf_free(&b);
}

/* What no delta on the base can say is refused by the encoder (the caller sends a FRAME), and
 * what breaks a rule is refused by the decoder: indices out of range or order, more points left
 * than a step has, a point left where the same one is kept, a new step that is the base's. */
static void test_reject_frame_delta(void **state)
{
    (void)state;
    const proto_frame_t *base = s_delta_base();
    proto_buf_t b = {0};
    pset_t next, got;
    proto_frame_t out;
    s_make_next(base->pset, &next, 0);
    proto_frame_t m = {.job = base->job, .frame = -3, .pset = &next};

    /* An old step's point that the base does not hold. */
    float keep = next.x[3];
    next.x[3] = 1234.5f;
    assert_int_equal(proto_encode_frame_delta(&b, &m, base), PROTO_EINVAL);
    assert_int_equal(b.len, 0);
    next.x[3] = keep;
    /* The same frame, another job, no base, a broken set. */
    proto_frame_t same = m;
    same.frame = base->frame;
    assert_int_equal(proto_encode_frame_delta(&b, &same, base), PROTO_EINVAL);
    same = m;
    same.job++;
    assert_int_equal(proto_encode_frame_delta(&b, &same, base), PROTO_EINVAL);
    assert_int_equal(proto_encode_frame_delta(&b, &m, NULL), PROTO_EINVAL);
    keep = next.y[0];
    next.y[0] = NAN;
    assert_int_equal(proto_encode_frame_delta(&b, &m, base), PROTO_EINVAL);
    next.y[0] = keep;
    /* More old steps than the base holds: a sixth step older than its oldest. */
    pset_t six;
    s_make_pset(&six, 6);
    six.tc = base->pset->tc;
    proto_frame_t m6 = {.job = base->job, .frame = -3, .pset = &six};
    assert_int_equal(proto_encode_frame_delta(&b, &m6, base), PROTO_EINVAL);
    pset_free(&six);

    /* The decoder: the sample with drop (point 1 of old steps 0, 2 and 3 left). */
    pset_free(&next);
    s_make_next(base->pset, &next, 1);
    assert_int_equal(proto_encode_frame_delta(&b, &m, base), 0);
    size_t n = b.len, at_nleft = 12 + 36 + 8, at_idx = at_nleft + 16;
    unsigned char *d = xmalloc(n);
#define S_DEC() proto_decode_frame_delta(d, n, base, &out, &got, s_err, sizeof s_err)
    memcpy(d, b.data, n);
    s_put32(d + at_idx, 3);             /* old step 0 has 3 points: index 3 is past it */
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    assert_non_null(strstr(s_err, "past the step"));
    memcpy(d, b.data, n);
    s_put32(d + at_idx, 0);             /* point 0 left, point 1 kept: another set... */
    /* ... unless points 0 and 1 are equal; here they differ, so this one decodes. */
    assert_int_equal(S_DEC(), 0);
    pset_free(&got);
    memcpy(d, b.data, n);
    s_put32(d + at_nleft, 4);           /* 4 points left a step of 3 */
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    memcpy(d, b.data, n);
    s_put32(d + at_nleft, 0xffffffffu);
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    memcpy(d, b.data, n);
    s_put32(d + at_nleft + 8, 2);       /* the indices 1, 1 sent for old steps 2 and 3, */
    s_put32(d + at_nleft + 12, 0);      /* now both old step 2's: not ascending */
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    assert_non_null(strstr(s_err, "not after the one before"));
    memcpy(d, b.data, n);
    s_put32(d + 12 + 36, 0x41460000u);  /* the new step's time := base's newest, 12.375f */
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    assert_non_null(strstr(s_err, "not canonical"));
    memcpy(d, b.data, n);
    d[12 + 34] = 6;                     /* 6 new steps of 5 */
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    memcpy(d, b.data, n);
    d[12 + 32] = PSET_MAX_STEPS + 1;
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    memcpy(d, b.data, n);
    d[12 + 32] = 7;                     /* 7 steps, 6 of them old: the base has 5 */
    assert_int_equal(S_DEC(), PROTO_EINVAL);
    assert_non_null(strstr(s_err, "old steps"));
    free(d);

    /* Equal points: the first is the one kept, so a delta that drops it is not canonical. */
    pset_t dup, dn;
    pset_init(&dup);
    dup.tc = 2.0;
    dup.step_dt = 1.0;
    dup.nsteps = 1;
    dup.step_t[0] = 2.0f;
    pset_push(&dup, 1, 1, 1, 1, 2.0f);
    pset_push(&dup, 2, 1, 1, 1, 2.0f);
    pset_push(&dup, 3, 5, 5, 5, 2.0f);
    s_make_next(&dup, &dn, 1);         /* drops point 1 of the 3: left index 1 */
    proto_frame_t db = {.job = 5, .frame = 1, .pset = &dup}, dm = {.job = 5, .frame = 2, .pset = &dn};
    assert_int_equal(proto_encode_frame_delta(&b, &dm, &db), 0);
    size_t di = b.len - 4 - 24 - 4;
    assert_int_equal(b.data[di], 1);
    assert_int_equal(proto_decode_frame_delta(b.data, b.len, &db, &out, &got, s_err, sizeof s_err), 0);
    s_same_as_frame(&got, &dn, 5, 2);
    pset_free(&got);
    b.data[di] = 0;                     /* the same set, told the other way */
    assert_int_equal(proto_decode_frame_delta(b.data, b.len, &db, &out, &got, s_err, sizeof s_err),
                     PROTO_EINVAL);
    assert_non_null(strstr(s_err, "not canonical"));
    pset_free(&dup);
    pset_free(&dn);
#undef S_DEC
    pset_free(&next);
    proto_buf_free(&b);
}

/* Random byte flips and overwrites: never a crash (run under ASan), a leak or a non-canonical
 * accept; every decoded message re-encodes to the same bytes. */
static void test_random_corruption(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    uint64_t rng = 0x9e3779b97f4a7c15ull;
    int type, accepted = 0, total = 0;
    for (int k = 0; (type = s_sample(k, &b)) != 0; k++) {
        size_t n = b.len;
        unsigned char *d = xmalloc(n);
        for (int it = 0; it < 2000; it++, total++) {
            memcpy(d, b.data, n);
            rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
            int flips = 1 + (int)(rng % 4);
            for (int f = 0; f < flips; f++) {
                rng ^= rng << 13, rng ^= rng >> 7, rng ^= rng << 17;
                size_t at = (size_t)(rng >> 8) % n;
                /* Mostly past the header, so the payload checks get exercised. */
                if (it % 8 && n > PROTO_HEADER_SIZE) at = PROTO_HEADER_SIZE + at % (n - PROTO_HEADER_SIZE);
                d[at] = (rng & 1) ? (unsigned char)(d[at] ^ (1u << ((rng >> 1) % 8)))
                                  : (unsigned char)(rng >> 40);
            }
            if (s_decode_any(type, d, n) == 0) accepted++;
        }
        free(d);
    }
    /* Flips inside floats and ids are legal messages; flips in lengths and enums are not. */
    assert_true(accepted > 0 && accepted < total);
    proto_buf_free(&b);
}

/* The fuzzer's named seeds (tests/corpus/proto/NAME, not libFuzzer's SHA-1 names) are each a
 * valid message of this version, so that a run starts past every decoder's checks: a new
 * version or layout that leaves one behind fails here, not silently in the fuzzer. The two
 * kept for the version check and the old layout must fail; FRAME_DELTA seeds need the
 * fuzzer's own held set, so only their header and base are read here. */
static void test_corpus_seeds(void **state)
{
    (void)state;
    const char *dir = "tests/corpus/proto";
    DIR *dh = opendir(dir);
    assert_non_null(dh);
    int named = 0, stale = 0;
    for (struct dirent *e; (e = readdir(dh));) {
        const char *nm = e->d_name;
        if (nm[0] == '.' || strspn(nm, "0123456789abcdef") == 40) continue;
        char path[512];
        snprintf(path, sizeof path, "%s/%s", dir, nm);
        FILE *f = fopen(path, "rb");
        assert_non_null(f);
        static unsigned char buf[1 << 20];
        size_t n = fread(buf, 1, sizeof buf, f);
        assert_int_equal(ferror(f), 0);
        fclose(f);
        int bad = !strcmp(nm, "hello_truncated") || !strcmp(nm, "hello_v4");
        int type, rc = proto_peek_type(buf, n, &type, s_err, sizeof s_err);
        if (!strncmp(nm, "frame_delta", 11)) {
            uint64_t job;
            int32_t frame, base;
            rc = rc ? rc : proto_peek_frame_delta(buf, n, &job, &frame, &base, s_err, sizeof s_err);
        } else if (!rc) {
            rc = s_decode_any(type, buf, n);
        }
        if (bad != (rc != 0)) {
            print_error("seed %s: %s\n", path, rc ? s_err : "decodes, but should not");
            stale++;
        }
        named++;
    }
    closedir(dh);
    assert_int_equal(stale, 0);
    assert_true(named >= 20);
}

/* test_proto write-seeds DIR: the sample messages (s_sample), the first of each type, as the
 * fuzzer's named seeds DIR/TYPE (lower case), to refresh tests/corpus/proto after a version or
 * layout change (docs/testing.md). FRAME_DELTA is left out: the fuzzer decodes it on its own
 * held set (fuzz_proto.c), and its seeds are made for that. */
static int s_write_seeds(const char *dir)
{
    int done[PROTO_TYPE_END] = {0};
    proto_buf_t b = {0};
    for (int k = 0, type; (type = s_sample(k, &b)); k++) {
        if (type == PROTO_FRAME_DELTA || done[type]) continue;
        done[type] = 1;
        char path[512], name[64];
        snprintf(name, sizeof name, "%s", proto_type_name(type));
        for (char *c = name; *c; c++) *c = (char)(*c >= 'A' && *c <= 'Z' ? *c - 'A' + 'a' : *c);
        snprintf(path, sizeof path, "%s/%s", dir, name);
        FILE *f = fopen(path, "wb");
        if (!f || fwrite(b.data, 1, b.len, f) != b.len || fclose(f)) {
            fprintf(stderr, "test_proto: cannot write %s\n", path);
            return 1;
        }
        printf("%s: %zu bytes\n", path, b.len);
    }
    proto_buf_free(&b);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc == 3 && !strcmp(argv[1], "write-seeds")) return s_write_seeds(argv[2]);
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_header_bytes),
        cmocka_unit_test(test_hello),
        cmocka_unit_test(test_frame_roundtrip),
        cmocka_unit_test(test_job),
        cmocka_unit_test(test_roundtrip_fields),
        cmocka_unit_test(test_reject_framing),
        cmocka_unit_test(test_reject_frame),
        cmocka_unit_test(test_frame_delta),
        cmocka_unit_test(test_reject_frame_delta),
        cmocka_unit_test(test_reject_rects),
        cmocka_unit_test(test_reject_result),
        cmocka_unit_test(test_max_to_master),
        cmocka_unit_test(test_reject_strings_and_lists),
        cmocka_unit_test(test_random_corruption),
        cmocka_unit_test(test_corpus_seeds),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
