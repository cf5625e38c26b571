/* test_master_input.c: a real bin/stf-master on ipc:// in a temporary folder, fed bad input over
 * a DEALER (garbage, empty, wrong version, truncated, multipart, unknown job, bad scene, worker
 * messages from a stranger, an oversized message, a worker's undecodable RESULT): each gets the right reply, and the
 * master keeps serving. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>
#include <zmq.h>
#include "master/sched.h"
#include "protocol/proto.h"

#define S_MASTER "bin/stf-master"
#define S_REPLY_MS 3000  /* every receive is bounded by this */

static char s_dir[] = "/tmp/stf-master-input.XXXXXX";
static char s_ep[256];
static char s_log[256];
static pid_t s_pid = -1;
static void *s_ctx;
/* Sockets open while checks run; the teardown closes any a failed check left open, since
 * zmq_ctx_term would otherwise wait for them forever. */
static void *s_req_sock, *s_worker_sock;
static char s_err[512];

typedef struct {
    int type;          /* proto type of the reply, or -1 if none arrived in time */
    unsigned char *data;
    size_t len;
} s_reply;

static void s_reply_free(s_reply *r)
{
    free(r->data);
    memset(r, 0, sizeof *r);
    r->type = -1;
}

/* Sends parts (nparts >= 1; a 0-length part is an empty frame) on a fresh DEALER and waits up to
 * wait_ms for one reply. A fresh socket per request keeps a late reply from being mistaken for
 * the answer to the next request. */
static s_reply s_request(const void *const *parts, const size_t *lens, int nparts, long wait_ms)
{
    s_reply r = {-1, NULL, 0};
    void *sock = s_req_sock = zmq_socket(s_ctx, ZMQ_DEALER);
    assert_non_null(sock);
    int linger = 0;
    assert_int_equal(zmq_setsockopt(sock, ZMQ_LINGER, &linger, sizeof linger), 0);
    assert_int_equal(zmq_connect(sock, s_ep), 0);
    for (int i = 0; i < nparts; i++)
        assert_int_equal(zmq_send(sock, parts[i], lens[i], i + 1 < nparts ? ZMQ_SNDMORE : 0),
                         (int)lens[i]);
    zmq_pollitem_t item = {sock, 0, ZMQ_POLLIN, 0};
    if (zmq_poll(&item, 1, wait_ms) == 1) {
        zmq_msg_t msg;
        zmq_msg_init(&msg);
        assert_true(zmq_msg_recv(&msg, sock, 0) >= 0);
        r.len = zmq_msg_size(&msg);
        r.data = malloc(r.len ? r.len : 1);
        assert_non_null(r.data);
        memcpy(r.data, zmq_msg_data(&msg), r.len);
        assert_false(zmq_msg_more(&msg)); /* the master sends one frame per message */
        zmq_msg_close(&msg);
        assert_int_equal(proto_peek_type(r.data, r.len, &r.type, s_err, sizeof s_err), 0);
    }
    s_req_sock = NULL;
    zmq_close(sock);
    return r;
}

static s_reply s_request1(const void *data, size_t len)
{
    const void *parts[1] = {data};
    size_t lens[1] = {len};
    return s_request(parts, lens, 1, S_REPLY_MS);
}

/* Asserts r is a reply of type (ERROR, SUBMIT_REPLY or CANCEL_REPLY) with status and a message
 * containing needle (any non-empty message if needle is ""). */
static void s_expect_reply(s_reply *r, int type, int status, const char *needle)
{
    assert_int_equal(r->type, type);
    proto_reply_t rep;
    assert_int_equal(proto_decode_reply(r->data, r->len, type, &rep, s_err, sizeof s_err), 0);
    assert_int_equal(rep.status, status);
    if (status != PROTO_ST_OK) assert_true(strlen(rep.message) > 0);
    if (!strstr(rep.message, needle)) fail_msg("reply message '%s' lacks '%s'", rep.message, needle);
    proto_reply_free(&rep);
    s_reply_free(r);
}

static void s_encode_status(proto_buf_t *b, uint64_t job)
{
    proto_job_req_t q = {job};
    assert_int_equal(proto_encode_job_req(b, PROTO_STATUS, &q), 0);
}

static void s_encode_submit(proto_buf_t *b, const char *scene, const char *output)
{
    proto_submit_t sub = {.scene = scene, .first = 1, .last = 2, .output = output};
    assert_int_equal(proto_encode_submit(b, &sub), 0);
}

/* Starts the master (dying with this process even if the teardown never runs) and waits until
 * it answers a STATUS. */
static int s_setup(void **state)
{
    (void)state;
    if (access(S_MASTER, X_OK)) {
        fprintf(stderr, "test_master_input: %s not built (run from the repository top)\n", S_MASTER);
        return -1;
    }
    if (!mkdtemp(s_dir)) return -1;
    snprintf(s_ep, sizeof s_ep, "ipc://%s/m.sock", s_dir);
    snprintf(s_log, sizeof s_log, "%s/master.log", s_dir);
    s_pid = fork();
    if (s_pid < 0) return -1;
    if (s_pid == 0) {
        prctl(PR_SET_PDEATHSIG, SIGKILL);
        int fd = open(s_log, O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (fd >= 0) {
            dup2(fd, 2);
            dup2(fd, 1);
            close(fd);
        }
        execl(S_MASTER, S_MASTER, "--bind", s_ep, "--state", ":memory:", "--out-root", s_dir,
              "--heartbeat-ms", "200",
              "--verbose", (char *)NULL);
        _exit(127);
    }
    s_ctx = zmq_ctx_new();
    if (!s_ctx) return -1;
    proto_buf_t b = {0};
    proto_job_req_t q = {0};
    if (proto_encode_job_req(&b, PROTO_STATUS, &q)) return -1;
    int up = 0;
    for (int i = 0; i < 50 && !up; i++) {
        const void *parts[1] = {b.data};
        size_t lens[1] = {b.len};
        s_reply r = s_request(parts, lens, 1, 100);
        up = r.type == PROTO_STATUS_REPLY;
        s_reply_free(&r);
    }
    proto_buf_free(&b);
    if (!up) fprintf(stderr, "test_master_input: master did not answer within 5 s\n");
    return up ? 0 : -1;
}

static int s_teardown(void **state)
{
    (void)state;
    if (s_pid > 0) {
        kill(s_pid, SIGKILL);
        waitpid(s_pid, NULL, 0);
        s_pid = -1;
    }
    if (s_req_sock) zmq_close(s_req_sock);
    if (s_worker_sock) zmq_close(s_worker_sock);
    s_req_sock = s_worker_sock = NULL;
    if (s_ctx) zmq_ctx_term(s_ctx);
    s_ctx = NULL;
    char path[300];
    snprintf(path, sizeof path, "%s/m.sock", s_dir);
    unlink(path);
    unlink(s_log);
    rmdir(s_dir);
    return 0;
}

/* The master process is still there (not crashed, not exited). */
static void s_assert_alive(void)
{
    assert_int_equal(waitpid(s_pid, NULL, WNOHANG), 0);
}

static void test_garbage(void **state)
{
    (void)state;
    unsigned char junk[200];
    srand(7);
    for (int round = 0; round < 20; round++) {
        size_t n = 1 + (size_t)rand() % sizeof junk;
        for (size_t i = 0; i < n; i++) junk[i] = (unsigned char)rand();
        s_reply r = s_request1(junk, n);
        s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "");
    }
    /* A correct magic with junk after it is still answered, not trusted. */
    memcpy(junk, "STF1\x01\x00\x63\x00\xff\xff\xff\x7f", 12);
    s_reply r = s_request1(junk, 40);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "");
    s_assert_alive();
}

static void test_empty(void **state)
{
    (void)state;
    s_reply r = s_request1("", 0);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "shorter than a header");
    s_assert_alive();
}

static void test_wrong_version(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    s_encode_status(&b, 0);
    b.data[4] = PROTO_VERSION + 1; /* version is the little-endian u16 after the magic */
    s_reply r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "version");
    proto_buf_free(&b);
    s_assert_alive();
}

static void test_truncated_submit(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    s_encode_submit(&b, "[image]\nwidth = 64\n", "/tmp/x_%04d.exr");
    /* Cut inside the payload: the header's length no longer matches. */
    s_reply r = s_request1(b.data, b.len - 7);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "payload says");
    /* Consistent header, payload short of its own string lengths. */
    size_t cut = b.len - 7;
    uint32_t plen = (uint32_t)(cut - PROTO_HEADER_SIZE);
    for (int i = 0; i < 4; i++) b.data[8 + i] = (unsigned char)(plen >> (8 * i));
    r = s_request1(b.data, cut);
    s_expect_reply(&r, PROTO_SUBMIT_REPLY, PROTO_ST_BADREQ, "truncated");
    proto_buf_free(&b);
    s_assert_alive();
}

static void test_multipart(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    s_encode_status(&b, 0);
    const void *parts[2] = {b.data, b.data};
    size_t lens[2] = {b.len, b.len};
    s_reply r = s_request(parts, lens, 2, S_REPLY_MS);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "one frame");
    proto_buf_free(&b);
    s_assert_alive();
}

static void test_unknown_job(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    s_encode_status(&b, 12345);
    s_reply r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_NOTFOUND, "12345");
    proto_job_req_t q = {12345};
    assert_int_equal(proto_encode_job_req(&b, PROTO_CANCEL, &q), 0);
    r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_CANCEL_REPLY, PROTO_ST_NOTFOUND, "");
    proto_buf_free(&b);
    s_assert_alive();
}

static void test_bad_scene(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    s_encode_submit(&b, "[gas]\nk2 = -1\n", "/tmp/x_%04d.exr");
    s_reply r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_SUBMIT_REPLY, PROTO_ST_BADREQ, "k2");
    s_encode_submit(&b, "[image]\nno_such_key = 1\n", "/tmp/x_%04d.exr");
    r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_SUBMIT_REPLY, PROTO_ST_BADREQ, "no_such_key");
    s_encode_submit(&b, "[image]\nwidth = 8\n", "/tmp/no_frame_number.exr"); /* 2 frames, 1 name */
    r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_SUBMIT_REPLY, PROTO_ST_BADREQ, "frame");
    proto_buf_free(&b);
    s_assert_alive();
}

/* Messages only a worker sends, or only the master sends, from a peer that never said HELLO. */
static void test_stranger_messages(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    assert_int_equal(proto_encode_empty(&b, PROTO_HEARTBEAT), 0);
    s_reply r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_DISCONNECT); /* "say HELLO first" */
    s_reply_free(&r);
    proto_tile_t t = {1, 1, 0, 1, {0, 0, 8, 8}};
    assert_int_equal(proto_encode_tile(&b, &t), 0);
    r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "unexpected message type");
    proto_buf_free(&b);
    s_assert_alive();
}

/* A message longer than anything a master takes (ZMQ_MAXMSGSIZE from proto_max_to_master of
 * its default tile) is dropped by libzmq with its connection, unbuffered: no reply, and the
 * master serves on. */
static void test_oversized(void **state)
{
    (void)state;
    size_t n = proto_max_to_master(SCHED_DEFAULT_TILE * SCHED_DEFAULT_TILE) + 1;
    unsigned char *big = calloc(1, n);
    assert_non_null(big);
    proto_buf_t b = {0};
    s_encode_status(&b, 0);
    memcpy(big, b.data, PROTO_HEADER_SIZE);
    s_reply r = s_request1(big, n);
    assert_int_equal(r.type, -1);
    s_reply_free(&r);
    free(big);
    r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_STATUS_REPLY);
    s_reply_free(&r);
    proto_buf_free(&b);
    s_assert_alive();
}

/* Runs last: after all of the above the master still answers, and no rejected SUBMIT made a job. */
static void test_still_serving(void **state)
{
    (void)state;
    proto_buf_t b = {0};
    s_encode_status(&b, 0);
    s_reply r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_STATUS_REPLY);
    proto_status_reply_t st;
    assert_int_equal(proto_decode_status_reply(r.data, r.len, &st, s_err, sizeof s_err), 0);
    assert_int_equal(st.count, 0);
    proto_status_reply_free(&st);
    s_reply_free(&r);

    char out[300];
    snprintf(out, sizeof out, "%s/f_%%04d.exr", s_dir);
    s_encode_submit(&b, "[image]\nwidth = 8\nheight = 8\n", out);
    r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_SUBMIT_REPLY);
    proto_reply_t rep;
    assert_int_equal(proto_decode_reply(r.data, r.len, PROTO_SUBMIT_REPLY, &rep, s_err, sizeof s_err), 0);
    assert_int_equal(rep.status, PROTO_ST_OK);
    assert_int_equal(rep.job, 1);
    proto_reply_free(&rep);
    s_reply_free(&r);

    s_encode_status(&b, 1);
    r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_STATUS_REPLY);
    assert_int_equal(proto_decode_status_reply(r.data, r.len, &st, s_err, sizeof s_err), 0);
    assert_int_equal(st.count, 1);
    assert_int_equal(st.jobs[0].id, 1);
    assert_int_equal(st.jobs[0].frames_total, 2);
    assert_true(st.jobs[0].state == PROTO_JOB_QUEUED || st.jobs[0].state == PROTO_JOB_RUNNING);
    proto_status_reply_free(&st);
    s_reply_free(&r);
    proto_buf_free(&b);
    s_assert_alive();
}

/* Receives on sock for up to wait_ms, skipping HEARTBEATs; the type of the first other message,
 * or -1. */
static int s_recv_type(void *sock, long wait_ms)
{
    for (long waited = 0; waited < wait_ms; waited += 50) {
        zmq_pollitem_t item = {sock, 0, ZMQ_POLLIN, 0};
        int n = zmq_poll(&item, 1, 50);
        assert_true(n >= 0);
        if (n == 0) continue;
        zmq_msg_t msg;
        assert_int_equal(zmq_msg_init(&msg), 0);
        assert_true(zmq_msg_recv(&msg, sock, 0) >= 0);
        int type = -1;
        assert_int_equal(proto_peek_type(zmq_msg_data(&msg), zmq_msg_size(&msg), &type, s_err,
                                         sizeof s_err), 0);
        assert_int_equal(zmq_msg_close(&msg), 0);
        if (type != PROTO_HEARTBEAT) return type;
    }
    return -1;
}

/* A worker that sends an undecodable RESULT is dropped at once, not when the task timeout
 * (300 s) ends: the master answers DISCONNECT, lists it as lost, and requeues its tile. Runs
 * after test_still_serving, whose job gives the worker a tile. */
static void test_broken_worker(void **state)
{
    (void)state;
    void *sock = s_worker_sock = zmq_socket(s_ctx, ZMQ_DEALER);
    assert_non_null(sock);
    int linger = 0;
    assert_int_equal(zmq_setsockopt(sock, ZMQ_LINGER, &linger, sizeof linger), 0);
    assert_int_equal(zmq_connect(sock, s_ep), 0);
    proto_buf_t b = {0};
    proto_hello_t h = {"broken", 4242, 1, 1, NULL};
    assert_int_equal(proto_encode_hello(&b, &h), 0);
    assert_int_equal(zmq_send(sock, b.data, b.len, 0), (int)b.len);
    proto_ready_t rd = {1};
    assert_int_equal(proto_encode_ready(&b, &rd), 0);
    assert_int_equal(zmq_send(sock, b.data, b.len, 0), (int)b.len);
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_WELCOME);
    /* The job's scene comes once, before its first FRAME. */
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_JOB);
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_FRAME);
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_TILE);
    /* A RESULT header with a consistent length but no payload. */
    assert_int_equal(proto_encode_empty(&b, PROTO_HEARTBEAT), 0);
    b.data[6] = (unsigned char)(PROTO_RESULT & 0xff);
    b.data[7] = (unsigned char)(PROTO_RESULT >> 8);
    assert_int_equal(zmq_send(sock, b.data, b.len, 0), (int)b.len);
    /* Sooner than the heartbeat liveness (0.6 s), so that it is the bad RESULT that did it. */
    assert_int_equal(s_recv_type(sock, 400), PROTO_DISCONNECT);
    s_worker_sock = NULL;
    assert_int_equal(zmq_close(sock), 0);

    assert_int_equal(proto_encode_empty(&b, PROTO_WORKERS), 0);
    s_reply r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_WORKERS_REPLY);
    proto_workers_reply_t wr;
    assert_int_equal(proto_decode_workers_reply(r.data, r.len, &wr, s_err, sizeof s_err), 0);
    assert_int_equal(wr.count, 1);
    assert_string_equal(wr.workers[0].name, "broken");
    assert_int_equal(wr.workers[0].state, PROTO_WORKER_LOST);
    assert_int_equal(wr.workers[0].failures, 1);
    proto_workers_reply_free(&wr);
    s_reply_free(&r);
    proto_buf_free(&b);
    s_assert_alive();
}

/* Asks the master for job's log (after = 0) and decodes it into *lr. */
static void s_get_logs(uint64_t job, proto_logs_reply_t *lr)
{
    proto_buf_t b = {0};
    proto_logs_req_t q = {job, 0};
    assert_int_equal(proto_encode_logs_req(&b, &q), 0);
    s_reply r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_LOGS_REPLY);
    assert_int_equal(proto_decode_logs_reply(r.data, r.len, lr, s_err, sizeof s_err), 0);
    s_reply_free(&r);
    proto_buf_free(&b);
}

/* The job log holds what happened to job 1: submitted, started, the broken worker lost, a tile
 * failure reported by another worker (with its name and error), that worker lost when it goes
 * silent, and the cancel. Unknown and malformed LOGS requests get errors. */
static void test_job_log(void **state)
{
    (void)state;
    void *sock = s_worker_sock = zmq_socket(s_ctx, ZMQ_DEALER);
    assert_non_null(sock);
    int linger = 0;
    assert_int_equal(zmq_setsockopt(sock, ZMQ_LINGER, &linger, sizeof linger), 0);
    assert_int_equal(zmq_connect(sock, s_ep), 0);
    proto_buf_t b = {0};
    proto_hello_t h = {"flaky", 4343, 1, 1, NULL};
    assert_int_equal(proto_encode_hello(&b, &h), 0);
    assert_int_equal(zmq_send(sock, b.data, b.len, 0), (int)b.len);
    proto_ready_t rd = {1};
    assert_int_equal(proto_encode_ready(&b, &rd), 0);
    assert_int_equal(zmq_send(sock, b.data, b.len, 0), (int)b.len);
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_WELCOME);
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_JOB);
    assert_int_equal(s_recv_type(sock, S_REPLY_MS), PROTO_FRAME);
    /* The tile itself, to answer it. */
    zmq_msg_t msg;
    proto_tile_t t;
    for (;;) {
        zmq_pollitem_t item = {sock, 0, ZMQ_POLLIN, 0};
        assert_int_equal(zmq_poll(&item, 1, S_REPLY_MS), 1);
        assert_int_equal(zmq_msg_init(&msg), 0);
        assert_true(zmq_msg_recv(&msg, sock, 0) >= 0);
        int rc = proto_decode_tile(zmq_msg_data(&msg), zmq_msg_size(&msg), &t, s_err, sizeof s_err);
        assert_int_equal(zmq_msg_close(&msg), 0);
        if (rc == 0) break;
    }
    proto_tile_failed_t tf = {.job = t.job, .frame = t.frame, .tile = t.tile, .attempt = t.attempt,
                              .message = "out of memory"};
    assert_int_equal(proto_encode_tile_failed(&b, &tf), 0);
    assert_int_equal(zmq_send(sock, b.data, b.len, 0), (int)b.len);
    /* Then silence: the master gives up on it after 3 heartbeats of 200 ms. */
    s_worker_sock = NULL;
    assert_int_equal(zmq_close(sock), 0);
    proto_logs_reply_t lr;
    int lost = 0;
    for (int i = 0; i < 40 && !lost; i++) {
        usleep(100000);
        s_get_logs(1, &lr);
        lost = lr.count >= 5;
        if (!lost) proto_logs_reply_free(&lr);
    }
    assert_true(lost);
    static const char *const want[5] = {"submitted", "started", "worker_lost", "tile_failed",
                                        "worker_lost"};
    assert_int_equal(lr.state, PROTO_JOB_RUNNING);
    for (int i = 0; i < 5; i++) {
        assert_string_equal(lr.events[i].kind, want[i]);
        if (i) assert_true(lr.events[i].seq > lr.events[i - 1].seq);
        assert_true(lr.events[i].time > 1.7e9);   /* wall-clock seconds, after 2023 */
    }
    assert_non_null(strstr(lr.events[0].text, "frames 1-2 -> "));
    assert_non_null(strstr(lr.events[2].text, "broken: worker broken sent a bad RESULT"));
    char want_tf[128];
    snprintf(want_tf, sizeof want_tf, "frame %d tile %u on flaky: out of memory", (int)t.frame, t.tile);
    assert_string_equal(lr.events[3].text, want_tf);
    if (strncmp(lr.events[4].text, "flaky: ", 7) ||
        (!strstr(lr.events[4].text, "silent for") && !strstr(lr.events[4].text, "send to worker failed")))
        fail_msg("worker_lost text: %s", lr.events[4].text);
    /* Asking from after the third event gives the last two. */
    proto_logs_reply_t tail;
    proto_buf_t qb = {0};
    proto_logs_req_t tq = {1, lr.events[2].seq};
    assert_int_equal(proto_encode_logs_req(&qb, &tq), 0);
    s_reply tr = s_request1(qb.data, qb.len);
    assert_int_equal(tr.type, PROTO_LOGS_REPLY);
    assert_int_equal(proto_decode_logs_reply(tr.data, tr.len, &tail, s_err, sizeof s_err), 0);
    assert_int_equal(tail.count, lr.count - 3);
    assert_true(tail.events[0].seq == lr.events[3].seq);
    proto_logs_reply_free(&tail);
    s_reply_free(&tr);
    proto_buf_free(&qb);
    proto_logs_reply_free(&lr);

    proto_job_req_t c = {1};
    assert_int_equal(proto_encode_job_req(&b, PROTO_CANCEL, &c), 0);
    s_reply r = s_request1(b.data, b.len);
    assert_int_equal(r.type, PROTO_CANCEL_REPLY);
    s_reply_free(&r);
    s_get_logs(1, &lr);
    assert_int_equal(lr.state, PROTO_JOB_CANCELLED);
    assert_string_equal(lr.events[lr.count - 1].kind, "cancelled");
    proto_logs_reply_free(&lr);

    proto_logs_req_t q = {99, 0};
    assert_int_equal(proto_encode_logs_req(&b, &q), 0);
    r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_NOTFOUND, "unknown job 99");
    q.job = 1;
    assert_int_equal(proto_encode_logs_req(&b, &q), 0);
    memset(b.data + 12, 0, 8);      /* job 0 */
    r = s_request1(b.data, b.len);
    s_expect_reply(&r, PROTO_ERROR, PROTO_ST_BADREQ, "job 0");
    proto_buf_free(&b);
    s_assert_alive();
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_garbage),
        cmocka_unit_test(test_empty),
        cmocka_unit_test(test_wrong_version),
        cmocka_unit_test(test_truncated_submit),
        cmocka_unit_test(test_multipart),
        cmocka_unit_test(test_unknown_job),
        cmocka_unit_test(test_bad_scene),
        cmocka_unit_test(test_stranger_messages),
        cmocka_unit_test(test_oversized),
        cmocka_unit_test(test_still_serving),
        cmocka_unit_test(test_broken_worker),
        cmocka_unit_test(test_job_log),
    };
    return cmocka_run_group_tests(tests, s_setup, s_teardown);
}
