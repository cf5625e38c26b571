/* fuzz_proto.c: libFuzzer entry point that feeds arbitrary bytes to the header reader and to
 * every decoder of protocol/proto.c, and checks that whatever a decoder accepts re-encodes to
 * exactly the same bytes. FRAME_DELTA is decoded on a fixed held set named as the message's
 * base, so that the input reaches the checks against it. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "protocol/proto.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* The held set: steps of 3, 0, 2 and 1 points at times 3, 2, 1 and 0.5, with a repeated point
 * in the first (so a canonical delta has to keep the first of them). */
static void s_held(pset_t *ps)
{
    static const float pts[6][3] = {{1, 2, 3}, {1, 2, 3}, {-4, 0.5f, 8}, {0, 0, 0}, {7, 7, -7}, {2, 2, 2}};
    static const float t[6] = {3, 3, 3, 1, 1, 0.5f};
    pset_init(ps);
    ps->tc = 3;
    ps->step_dt = 1;
    ps->nsteps = 4;
    ps->step_t[0] = 3;
    ps->step_t[1] = 2;
    ps->step_t[2] = 1;
    ps->step_t[3] = 0.5f;
    for (int i = 0; i < 6; i++) pset_push(ps, 0, pts[i][0], pts[i][1], pts[i][2], t[i]);
}

/* A decoded message that does not re-encode bit for bit means two peers disagree. */
static void s_same(proto_buf_t *b, int rc, const uint8_t *data, size_t size)
{
    if (rc != 0 || b->len != size || memcmp(b->data, data, size) != 0) abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[256];
    proto_buf_t b = {0};
    int type;

    /* The header reader every decoder starts with: what it accepts is one whole message. */
    if (proto_peek_type(data, size, &type, err, sizeof err) == 0 &&
        (type < 1 || type >= PROTO_TYPE_END || size < PROTO_HEADER_SIZE || size > PROTO_MAX_MSG))
        abort();

    for (type = 1; type < PROTO_TYPE_END; type++)
        if (proto_decode_empty(data, size, type, err, sizeof err) == 0)
            s_same(&b, proto_encode_empty(&b, type), data, size);

    proto_hello_t hello;
    if (proto_decode_hello(data, size, &hello, err, sizeof err) == 0)
        s_same(&b, proto_encode_hello(&b, &hello), data, size);
    proto_hello_free(&hello);

    proto_ready_t ready;
    if (proto_decode_ready(data, size, &ready, err, sizeof err) == 0)
        s_same(&b, proto_encode_ready(&b, &ready), data, size);

    proto_welcome_t welcome;
    if (proto_decode_welcome(data, size, &welcome, err, sizeof err) == 0)
        s_same(&b, proto_encode_welcome(&b, &welcome), data, size);

    proto_job_t job;
    if (proto_decode_job(data, size, &job, err, sizeof err) == 0)
        s_same(&b, proto_encode_job(&b, &job), data, size);
    proto_job_free(&job);

    proto_frame_t frame;
    pset_t ps;
    if (proto_decode_frame(data, size, &frame, &ps, err, sizeof err) == 0)
        s_same(&b, proto_encode_frame(&b, &frame), data, size);
    pset_free(&ps);

    uint64_t djob;
    int32_t dframe, dbase;
    if (proto_peek_frame_delta(data, size, &djob, &dframe, &dbase, err, sizeof err) == 0) {
        pset_t held;
        s_held(&held);
        proto_frame_t base = {djob, dbase, &held};
        if (proto_decode_frame_delta(data, size, &base, &frame, &ps, err, sizeof err) == 0)
            s_same(&b, proto_encode_frame_delta(&b, &frame, &base), data, size);
        pset_free(&ps);
        pset_free(&held);
    }

    proto_tile_t tile;
    if (proto_decode_tile(data, size, &tile, err, sizeof err) == 0)
        s_same(&b, proto_encode_tile(&b, &tile), data, size);

    proto_result_t result;
    if (proto_decode_result(data, size, &result, err, sizeof err) == 0)
        s_same(&b, proto_encode_result(&b, &result), data, size);
    proto_result_free(&result);

    proto_tile_failed_t failed;
    if (proto_decode_tile_failed(data, size, &failed, err, sizeof err) == 0)
        s_same(&b, proto_encode_tile_failed(&b, &failed), data, size);
    proto_tile_failed_free(&failed);

    proto_submit_t submit;
    if (proto_decode_submit(data, size, &submit, err, sizeof err) == 0)
        s_same(&b, proto_encode_submit(&b, &submit), data, size);
    proto_submit_free(&submit);

    static const int replies[3] = {PROTO_SUBMIT_REPLY, PROTO_CANCEL_REPLY, PROTO_ERROR};
    for (int i = 0; i < 3; i++) {
        proto_reply_t reply;
        if (proto_decode_reply(data, size, replies[i], &reply, err, sizeof err) == 0)
            s_same(&b, proto_encode_reply(&b, replies[i], &reply), data, size);
        proto_reply_free(&reply);
    }

    static const int reqs[2] = {PROTO_STATUS, PROTO_CANCEL};
    for (int i = 0; i < 2; i++) {
        proto_job_req_t req;
        if (proto_decode_job_req(data, size, reqs[i], &req, err, sizeof err) == 0)
            s_same(&b, proto_encode_job_req(&b, reqs[i], &req), data, size);
    }

    proto_status_reply_t status;
    if (proto_decode_status_reply(data, size, &status, err, sizeof err) == 0)
        s_same(&b, proto_encode_status_reply(&b, &status), data, size);
    proto_status_reply_free(&status);

    proto_workers_reply_t workers;
    if (proto_decode_workers_reply(data, size, &workers, err, sizeof err) == 0)
        s_same(&b, proto_encode_workers_reply(&b, &workers), data, size);
    proto_workers_reply_free(&workers);

    proto_logs_req_t logs_req;
    if (proto_decode_logs_req(data, size, &logs_req, err, sizeof err) == 0)
        s_same(&b, proto_encode_logs_req(&b, &logs_req), data, size);
    proto_logs_reply_t logs;
    if (proto_decode_logs_reply(data, size, &logs, err, sizeof err) == 0)
        s_same(&b, proto_encode_logs_reply(&b, &logs), data, size);
    proto_logs_reply_free(&logs);

    proto_buf_free(&b);
    return 0;
}
