/* stf_master_main.c: bin/stf-master, the farm's daemon: one ROUTER socket for workers and
 * clients, a zmq_poll loop around the scheduler, and the producer thread for the dynamics. */
#include <assert.h>
#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "master/anim.h"
#include "common/args.h"
#include "common/auth.h"
#include "common/clock.h"
#include "common/endpoint.h"
#include "master/cli.h"
#include "master/hook.h"
#include "master/http.h"
#include "master/json.h"
#include "common/image.h"
#include "common/log.h"
#include "master/output.h"
#include "master/meshload.h"
#include "master/outroot.h"
#include "master/pathmap.h"
#include "master/producer.h"
#include "protocol/proto.h"
#include "master/sched.h"
#include "master/staletmp.h"
#include "master/store.h"
#include "master/writer.h"
#include "common/transport.h"
#include "common/xalloc.h"

/* A frame whose write fails (a full disk, an NFS hiccup, a folder made read-only for a moment)
 * is written again after 1, 2 and 4 s before its job fails: S_WRITE_TRIES attempts in all.
 * The frame stays in flight meanwhile, its pixels kept, and the loop goes on serving. */
#define S_WRITE_TRIES 4
#define S_WRITE_RETRY_S 1.0

static const char s_usage[] =
    "usage: stf-master [--bind EP] [--tile N] [--heartbeat-ms MS] [--task-timeout S]\n"
    "                  [--keep-jobs N] [--on-job-end CMD] [--path-map FROM=TO]...\n"
    "                  [--state FILE] [--out-root DIR] [--curve-key FILE --curve-allow FILE]\n"
    "                  [--http ADDR:PORT [--http-token FILE]] [--verbose]\n"
    "\n"
    "Runs the render farm's master: a job queue whose frames are cut into tiles for\n"
    "bin/stf-worker processes, stitched, and written through OpenImageIO. Jobs come from\n"
    "bin/stf submit. Up to " ARGS_STR(SCHED_MAX_RUNNING) " jobs render side by side, each with its own dynamics thread and\n"
    "up to " ARGS_STR(SCHED_MAX_FRAMES_IN_FLIGHT) " frames in flight. Every next tile comes from the running job of highest priority\n"
    "(then the lowest id) that has one pending, so a job of higher priority pre-empts the\n"
    "others at tile granularity (tiles in flight finish). A job better than the worst of " ARGS_STR(SCHED_MAX_RUNNING) "\n"
    "running ones takes its place: that one goes back to queued and resumes at its first\n"
    "unwritten frame.\n"
    "\n"
    "options:\n"
    "  --bind EP           ZeroMQ endpoint to bind (default " TRANSPORT_DEFAULT_ENDPOINT ")\n"
    "  --tile N            tile edge in pixels, 1.." ARGS_STR(PROTO_MAX_TILE_EDGE) " (default: "
    ARGS_STR(SCHED_DEFAULT_TILE) ", halved down to " ARGS_STR(SCHED_AUTO_MIN_TILE) " while a frame\n"
    "                      has fewer than 2 tiles for each connected worker)\n"
    "  --heartbeat-ms MS   heartbeat interval, " ARGS_STR(PROTO_MIN_HEARTBEAT_MS) ".."
    ARGS_STR(PROTO_MAX_HEARTBEAT_MS) " (default " ARGS_STR(PROTO_HEARTBEAT_MS) "); a worker silent for "
    ARGS_STR(PROTO_HEARTBEAT_LIVENESS) " intervals\n"
    "                      is presumed dead and its tiles are requeued; workers are told\n"
    "                      this interval when they join, and use it\n"
    "  --task-timeout S    seconds before an unanswered tile counts as failed (default "
    ARGS_STR(SCHED_DEFAULT_TASK_TIMEOUT) ")\n"
    "  --keep-jobs N       ended jobs that status and wait still know, 1.."
    ARGS_STR(SCHED_MAX_KEEP_FINISHED) " (default " ARGS_STR(SCHED_KEEP_FINISHED) ");\n"
    "                      older ones are forgotten as others end (then: unknown job, exit 6)\n"
    "  --on-job-end CMD    run CMD through /bin/sh each time a job ends, with STF_JOB (its id),\n"
    "                      STF_STATE (done, failed or cancelled), STF_EXIT (stf wait's code:\n"
    "                      0, 3 or 4) and STF_MESSAGE set; never waited for (a failure is\n"
    "                      logged); once per end, also for a job that ended while no master ran\n"
    "  --path-map FROM=TO  rewrite the prefix FROM of submitted paths (output, gas.particles)\n"
    "                      into TO, the master's view of the same files, before any check\n"
    "                      (--out-root's included); repeatable, the longest FROM wins\n"
    "  --curve-key FILE    CURVE: encrypt every connection with this key pair (stf keygen FILE);\n"
    "                      workers and clients then need --curve-server FILE.pub\n"
    "  --curve-allow FILE  with --curve-key: accept only the clients and workers whose public\n"
    "                      keys this file lists (\"public = KEY\" lines under [curve]: the .pub\n"
    "                      files of stf keygen, concatenated); others are refused (told\n"
    "                      why) and logged as a worker or a client, with their .pub key\n"
    "  --state FILE        the job state (SQLite): jobs, written frames, job ids, events; a\n"
    "                      master started again on it resumes the queue and the running job\n"
    "                      at its first unwritten frame (default stf-master.db in the working\n"
    "                      directory; :memory: keeps nothing). One master per file.\n"
    "  --out-root DIR      write frames only under DIR (default: the working directory); a job\n"
    "                      whose output resolves elsewhere is refused\n"
    "  --http ADDR:PORT    serve the dashboard (/) and the JSON API (/api/jobs, /api/jobs/ID,\n"
    "                      /api/jobs/ID/log, /api/jobs/ID/latest.png, /api/workers; POST\n"
    "                      /api/jobs/ID/cancel, /pause, /resume, /priority?value=N and\n"
    "                      /requeue[?frames=A-B]) on this address (off by default; PORT 0 = any\n"
    "                      free port, logged); a non-loopback ADDR needs --http-token. Without\n"
    "                      a token only Host 127.0.0.1, localhost, [::1] or ADDR (with PORT) is\n"
    "                      answered; a POST needs the header \"X-STF-Request: 1\"; no request\n"
    "                      may have a body\n"
    "  --http-token FILE   every HTTP request must carry \"Authorization: Bearer TOKEN\", TOKEN\n"
    "                      the first line of FILE (16..256 printable characters, mode 0600)\n"
    "  --verbose, -v       debug messages\n"
    "  --help              this text\n"
    "A frame whose write fails (a full disk, a folder made read-only) is written again after\n"
    "1, 2 and 4 s, the master serving meanwhile; its job fails after " ARGS_STR(S_WRITE_TRIES) " attempts.\n"
    "SIGINT/SIGTERM stop the master cleanly; so does SIGKILL, as far as the state goes.\n"
    "Exit codes: 0 stopped by a signal, 1 runtime failure (e.g. cannot bind, a state file that\n"
    "is not ours, corrupt, newer or in use), 2 usage (also a bad key or allow file, a\n"
    "non-loopback --http without --http-token, a bad token file).\n";

static volatile sig_atomic_t s_stop;

static void s_on_signal(int sig)
{
    (void)sig;
    s_stop = 1;
}

/* The dynamics of one running job: its producer thread, and a frame it could not make, which
 * fails the job once the frames before it are written. */
typedef struct {
    producer_t *prod;
    uint64_t job;            /* the job it works for (0 = none) */
    uint32_t starts;         /* that job's run (sched_job_t.starts) */
    uint64_t fail_job;       /* the producer could not make a frame of this job */
    char fail_msg[1200];
} s_feed_t;

typedef struct {
    void *sock;
    sched_t *sched;
    s_feed_t feeds[SCHED_MAX_RUNNING];
    double hb_interval;      /* seconds */
    uint64_t to_workers, from_workers; /* message bytes since the last frame was written */
    unsigned sets_full, sets_delta;    /* FRAMEs and FRAME_DELTAs sent since then */
    auth_zap_t *zap;           /* CURVE's ZAP handler, or NULL */
    store_t *store;
    char *out_root;            /* real path */
    int out_root_fd;           /* the root, opened once: frames are written beneath it */
    double t_up;               /* when the master started (clock_now) */
    int had_result;            /* a tile came back since the start */
    http_t *http;              /* the dashboard, or NULL */
    hook_t *hook;              /* --on-job-end, or NULL */
    pathmap_t pmap;            /* --path-map */
    void *mon;                 /* the ROUTER's monitor: failed handshakes are logged */
    double to_unix;            /* UNIX seconds minus clock_now(), taken at start */
    struct { char key[AUTH_KEY_LEN + 1]; int worker; double logged; } refused[16];
    struct { int event; unsigned value; double logged; } failed[8];  /* handshakes, by kind */
    uint64_t *unsaved;         /* jobs changed but not yet recorded (see s_take_changes) */
    size_t nunsaved, capunsaved;
    /* The jobs whose --on-job-end started since the state file last committed, with the end
     * it was for (t_end): a failed persist is retried, recording their ends again, and must not
     * start their hooks again. */
    struct s_hooked { uint64_t job; double t_end; } *hooked;
    size_t nhooked, caphooked;
    int persist_failing;       /* the last persist failed */
    double persist_logged;     /* when a failing persist was last logged (clock_now) */
    struct s_retry { uint64_t job; int frame, tries; double at; } *retry; /* writes to retry */
    size_t nretry, cap_retry;
    writer_t *writer;          /* writes stitched frames while the loop goes on serving */
    proto_buf_t out;
    char err[1024];
} s_master;

/* A state file that keeps failing is logged once in this many seconds. */
#define S_PERSIST_LOG_S 10.0

/* Refusals and failed handshakes are logged once a minute per key: a refused worker that keeps
 * trying must not flood the log. */
#define S_REFUSED_LOG_S 60.0

/* Sends to a peer; a peer that cannot take it is dropped from the worker table. undelivered,
 * when not NULL, is the assignment this send is part of: on a failure it goes back to the queue
 * unblamed (the worker never had it) before the worker's other tiles are requeued. Returns 0,
 * or -1 when the send failed. */
static int s_send_part(s_master *m, const transport_peer_t *peer, const void *data, size_t len,
                       const sched_assign_t *undelivered)
{
    char err[256];
    int rc = transport_router_send(m->sock, peer, data, len, err, sizeof err);
    sched_worker_t *w = sched_worker_find(m->sched, peer->data, peer->len);
    if (rc == 0) {
        if (w) {
            w->last_sent = clock_now();
            m->to_workers += len;
        }
        return 0;
    }
    if (w) {
        log_warn("worker %s: send failed (%s); presumed lost", w->name, err);
        if (undelivered) sched_undelivered(m->sched, undelivered);
        int n = sched_worker_lost(m->sched, w, 1, "send to worker failed", clock_now());
        if (n) log_info("%d tile(s) requeued", n);
    } else {
        log_debug("reply dropped: %s", err);
    }
    return -1;
}

static int s_send(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    return s_send_part(m, peer, data, len, NULL);
}

static void s_send_buf(s_master *m, const transport_peer_t *peer)
{
    if (m->out.len) s_send(m, peer, m->out.data, m->out.len);
}

static void s_reply(s_master *m, const transport_peer_t *peer, int type, int status, uint64_t job,
                    const char *message)
{
    proto_reply_t r = {status, job, message, NULL};
    if (proto_encode_reply(&m->out, type, &r) == 0) s_send_buf(m, peer);
}

static void s_send_empty(s_master *m, const transport_peer_t *peer, int type)
{
    if (proto_encode_empty(&m->out, type) == 0) s_send_buf(m, peer);
}

/* Takes the ids of the jobs the scheduler changed into m->unsaved, where they stay until a
 * transaction that records them commits. */
static void s_take_changes(s_master *m)
{
    uint64_t id;
    while (sched_next_change(m->sched, &id)) {
        size_t i = 0;
        while (i < m->nunsaved && m->unsaved[i] != id) i++;
        if (i < m->nunsaved) continue;
        if (m->nunsaved == m->capunsaved) {
            m->capunsaved = m->capunsaved ? 2 * m->capunsaved : 16;
            m->unsaved = xrealloc(m->unsaved, m->capunsaved * sizeof *m->unsaved);
        }
        m->unsaved[m->nunsaved++] = id;
    }
}

/* A job ended: the writer tries again to remove what its failed writes left, the --on-job-end
 * hook starts for it, and the store notes that it ran (also when
 * there is no hook, so that a hook given later does not run for jobs that ended before). A job
 * whose end was recorded but whose hook did not start (the master died in between) gets it at
 * the next start (s_restore_job). A transaction that fails is retried with the same jobs: a
 * hook already started for this end (m->hooked) is only noted again. Inside the caller's
 * transaction. Returns 0 or -1. */
static int s_job_ended(s_master *m, const sched_job_t *j, char *err, size_t errlen)
{
    writer_sweep(m->writer);    /* the temporaries its failed writes had to leave */
    if (m->hook) {
        size_t i = 0;
        while (i < m->nhooked && !(m->hooked[i].job == j->id && m->hooked[i].t_end == j->t_end)) i++;
        if (i == m->nhooked) {  /* not started yet for this end */
            if (hook_run(m->hook, j->id, (int)j->state, j->message)) return 0;
            if (m->nhooked == m->caphooked) {
                m->caphooked = m->caphooked ? 2 * m->caphooked : 8;
                m->hooked = xrealloc(m->hooked, m->caphooked * sizeof *m->hooked);
            }
            m->hooked[m->nhooked++] = (struct s_hooked){j->id, j->t_end};
        }
    }
    return store_job_hook_ran(m->store, j->id, err, errlen);
}

/* Records the unsaved jobs (state, message, priority and pause, or that a job was forgotten),
 * with an event for each new state, and starts the --on-job-end hook for each that ended. Inside the caller's transaction, which must roll back when this fails: after
 * SQLITE_FULL or an I/O error SQLite may already have ended the transaction, and whatever ran
 * after that would commit statement by statement. Returns 0, or -1 at the first failure. */
static int s_record_changes(s_master *m, char *err, size_t errlen)
{
    double now = store_wall_now();
    s_take_changes(m);
    for (size_t i = 0; i < m->nunsaved; i++) {
        uint64_t id = m->unsaved[i];
        sched_job_t *j = sched_job_get(m->sched, id);
        if (!j) {
            if (store_job_forget(m->store, id, err, errlen)) return -1;
            continue;
        }
        int rc = store_job_update(m->store, id, (int)j->state, j->message, now, err, errlen);
        if (rc < 0) return -1;
        static const char *const kinds[PROTO_JOB_END] = {"queued", "started", "done", "failed",
                                                         "cancelled"};
        if (rc > 0 && store_event_add(m->store, id, now, kinds[j->state], j->message, err, errlen))
            return -1;
        double since = j->t_paused > 0 && j->t_start > 0 ? j->t_paused + m->to_unix : 0;
        if (store_job_control(m->store, id, j->priority, j->paused, j->paused_s, since, err,
                              errlen))
            return -1;
        if (rc > 0 && j->state >= SCHED_JOB_DONE && s_job_ended(m, j, err, errlen)) return -1;
    }
    return 0;
}

/* Commits the transaction that recorded the unsaved jobs, or rolls it back: after a failure
 * the jobs stay unsaved, so that the next persist records them again. A failing store is logged
 * (once every S_PERSIST_LOG_S while it keeps failing) and the master goes on: the farm still
 * works, only a restart would lose what is not recorded. Returns 0 or -1. */
static int s_persist_end(s_master *m, int bad, char *err, size_t errlen)
{
    if (!bad && store_commit(m->store, err, errlen) == 0) {
        m->nunsaved = 0;
        m->nhooked = 0;         /* their hooks' marks are in the file now */
        if (m->persist_failing) log_info("the state file records again");
        m->persist_failing = 0;
        return 0;
    }
    if (bad) store_rollback(m->store);
    double now = clock_now();
    if (!m->persist_failing || now - m->persist_logged >= S_PERSIST_LOG_S) {
        log_error("%s (%zu job(s) not recorded yet; retried)", err, m->nunsaved);
        m->persist_logged = now;
    }
    m->persist_failing = 1;
    return -1;
}

/* Makes what the scheduler changed durable, in one transaction, together with whatever an
 * earlier failed one left unsaved. Returns 0 (also when there was nothing to record) or -1. */
static int s_persist(s_master *m)
{
    char err[512];
    if (!sched_has_changes(m->sched) && !m->nunsaved) return 0;
    s_take_changes(m);
    if (store_begin(m->store, err, sizeof err)) return s_persist_end(m, 1, err, sizeof err);
    return s_persist_end(m, s_record_changes(m, err, sizeof err), err, sizeof err);
}

/* Adds a job about to be submitted to the store, with its "submitted" event. Returns 0 or -1
 * (logged). */
static int s_store_add(s_master *m, uint64_t id, const proto_submit_t *sub, const char *scene,
                       const char *output)
{
    char err[512], after[PROTO_MAX_AFTER * 24 + 1] = "";
    for (uint32_t i = 0, o = 0; i < sub->nafter; i++)
        o += (uint32_t)snprintf(after + o, sizeof after - o, "%s%llu", i ? "," : "",
                                (unsigned long long)sub->after[i]);
    double now = store_wall_now();
    store_job_t sj = {.id = id, .priority = sub->priority, .scene = scene, .first = sub->first,
                      .last = sub->last, .output = output, .state = PROTO_JOB_QUEUED,
                      .message = "", .submitted = now, .flags = sub->flags, .frames = sub->frames,
                      .after = after};
    char text[1200], range[320];
    if (sub->frames && sub->frames[0]) snprintf(range, sizeof range, "%.300s", sub->frames);
    else snprintf(range, sizeof range, "%d-%d", sub->first, sub->last);
    snprintf(text, sizeof text, "frames %s -> %.500s%s%s%s", range, output,
             sub->flags & PROTO_SUBMIT_SKIP_EXISTING ? " (skip existing)" : "",
             after[0] ? ", after " : "", after);
    if (store_begin(m->store, err, sizeof err)) goto fail;
    if (store_job_add(m->store, &sj, err, sizeof err) ||
        store_event_add(m->store, id, now, "submitted", text, err, sizeof err)) {
        store_rollback(m->store);
        goto fail;
    }
    if (store_commit(m->store, err, sizeof err)) goto fail;
    return 0;
fail:
    log_error("job %llu not queued: %s", (unsigned long long)id, err);
    return -1;
}

/* One path-valued scene key through --path-map (scene_map_paths's callback). */
static int s_map_scene_path(void *ctx, const char *key, char *value, size_t size)
{
    void **c = ctx;
    const s_master *m = c[0];
    int *changed = c[1];
    char *err = c[2];
    char out[4096];
    int r = pathmap_apply(&m->pmap, value, out, sizeof out);
    if (r < 0 || (r > 0 && strlen(out) >= size)) {
        snprintf(err, 1024, "%s %.900s: too long once --path-map rewrites it", key, value);
        return -1;
    }
    if (r > 0) {
        snprintf(value, size, "%s", out);
        *changed = 1;
    }
    return 0;
}

/* Loads the submitted scene into sc and rewrites the output and the scene's paths by
 * --path-map (out: the output as the master sees it). *mapped_ini is the scene's text to keep
 * (malloc'd) when a path in it changed, else NULL. err holds 1024 bytes. Returns 0 or -1. */
static int s_map_submit(s_master *m, const proto_submit_t *sub, scene_t *sc, char *out,
                        size_t outlen, char **mapped_ini, char *err, size_t errlen)
{
    *mapped_ini = NULL;
    if (scene_load_string(sc, sub->scene, "scene", err, errlen)) return -1;
    if (pathmap_apply(&m->pmap, sub->output, out, outlen) < 0) {
        snprintf(err, errlen, "output %.900s: too long once --path-map rewrites it", sub->output);
        return -1;
    }
    int changed = 0;
    void *ctx[3] = {m, &changed, err};
    if (m->pmap.n && scene_map_paths(sc, s_map_scene_path, ctx)) return -1;
    if (changed) *mapped_ini = scene_to_ini(sc);
    return 0;
}

/* submit --after: every id must be a job this master knows. */
static int s_check_after(s_master *m, const proto_submit_t *sub, char *err, size_t errlen)
{
    for (uint32_t i = 0; i < sub->nafter; i++)
        if (!sched_job_get(m->sched, sub->after[i])) {
            snprintf(err, errlen, "--after: unknown job %llu", (unsigned long long)sub->after[i]);
            return -1;
        }
    return 0;
}

/* Two unended jobs writing one file would overwrite each other's frames in whatever order the
 * tiles land, and each would report its own stf:error for a file the other wrote. A job about to
 * become live, job self (0 for a submit) writing the frames of in to out as the master sees it,
 * must meet no frame of a queued or running job's on the same pattern. One that ended is no
 * obstacle (a re-render, --skip-existing), nor one it runs after (after[0..nafter)) or that runs
 * after it: they never overlap. Submit and requeue both ask this. Returns 0, or -1 with
 * "output PATTERN: frame N is also written by job J (STATE)" in err. */
static int s_check_output_clash(s_master *m, uint64_t self, const char *out,
                                const args_frame_set_t *in, const uint64_t *after, size_t nafter,
                                char *err, size_t errlen)
{
    sched_job_t **jobs;
    size_t n = sched_jobs(m->sched, &jobs);
    for (size_t i = 0; i < n; i++) {
        const sched_job_t *j = jobs[i];
        if (!j || j->id == self ||
            (j->state != SCHED_JOB_QUEUED && j->state != SCHED_JOB_RUNNING) || !j->output ||
            strcmp(j->output, out))
            continue;
        int ordered = 0;
        for (size_t a = 0; a < nafter; a++) ordered |= after[a] == j->id;
        for (size_t a = 0; self && a < j->nafter; a++) ordered |= j->after[a] == self;
        if (ordered) continue;
        int lo = j->first > in->first ? j->first : in->first;
        int hi = j->last < in->last ? j->last : in->last;
        for (int f = lo; f <= hi; f++)
            if (args_frame_set_has(in, f) && j->written[f - j->first] != SCHED_NOT_IN_JOB) {
                snprintf(err, errlen, "output %.900s: frame %d is also written by job %llu (%s)",
                         out, f, (unsigned long long)j->id,
                         j->state == SCHED_JOB_QUEUED ? "queued" : "running");
                return -1;
            }
    }
    return 0;
}

/* The frames an ended job j renders once sched_requeue(first..last) has queued it again: those
 * of the range in its list (the frames it never wrote outside the range leave it). Free fs. */
static void s_requeue_frames(const sched_job_t *j, int first, int last, args_frame_set_t *fs)
{
    *fs = (args_frame_set_t){j->first, j->last, 0, xcalloc((size_t)(j->last - j->first) + 1, 1)};
    for (int f = j->first; f <= j->last; f++) {
        unsigned char w = j->written[f - j->first];
        fs->in[f - j->first] = w != SCHED_NOT_IN_JOB && f >= first && f <= last;
        fs->n += fs->in[f - j->first];
    }
}

/* s_check_output_clash for a submit of sub writing to out. Returns 0 or -1. */
static int s_check_submit_clash(s_master *m, const proto_submit_t *sub, const char *out,
                                char *err, size_t errlen)
{
    args_frame_set_t in;
    args_frame_set_init(&in, sub->frames, sub->first, sub->last);
    int rc = s_check_output_clash(m, 0, out, &in, sub->after, sub->nafter, err, errlen);
    args_frame_set_free(&in);
    return rc;
}

static void s_on_submit(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    proto_submit_t sub;
    char err[1024], path[4096];
    if (proto_decode_submit(data, len, &sub, err, sizeof err)) {
        s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_BADREQ, 0, err);
        return;
    }
    scene_t sc;
    scene_defaults(&sc);
    char out[4096];
    char *mapped_ini = NULL;
    /* --path-map first: every check below, the out-root's included, sees the master's paths. */
    int bad = s_map_submit(m, &sub, &sc, out, sizeof out, &mapped_ini, err, sizeof err) ||
              s_check_after(m, &sub, err, sizeof err);
    /* --after a job that already failed or was cancelled: the job would fail at once. */
    char parent_failed[128] = "";
    if (!bad) sched_after_failed(m->sched, sub.after, sub.nafter, parent_failed, sizeof parent_failed);
    /* An output outside the root is refused for that, before its writability is probed. */
    bad = bad || scene_validate(&sc, err, sizeof err) ||
          cli_check_job(&sc, sub.first, sub.last, out, CLI_OUT_IMAGE, err, sizeof err) ||
          output_check_frame_bytes(&sc, err, sizeof err) ||
          outroot_check_pattern(m->out_root, out, sub.first, sub.last, err, sizeof err) ||
          cli_format_path(out, sub.first, path, sizeof path, err, sizeof err) ||
          outroot_check_writable(m->out_root_fd, m->out_root, path, err, sizeof err) ||
          s_check_submit_clash(m, &sub, out, err, sizeof err);
    if (!bad && sc.source == SCENE_SOURCE_FILES && sc.particles[0] != '/') {
        snprintf(err, sizeof err, "gas.particles %.900s: the master needs an absolute path", sc.particles);
        bad = 1;
    }
    /* --check also looks at every frame's particle file, as stf render does before it renders.
     * A real submit does not: the files may still be on their way (a simulation job first). */
    if (!bad && (sub.flags & PROTO_SUBMIT_CHECK) && sc.source == SCENE_SOURCE_FILES) {
        args_frame_set_t in;
        args_frame_set_init(&in, sub.frames, sub.first, sub.last);
        for (int f = sub.first; !bad && f <= sub.last; f++)
            bad = args_frame_set_has(&in, f) && anim_frame_file_check(&sc, f, err, sizeof err);
        args_frame_set_free(&in);
    }
    for (int i = 0; !bad && i < SCENE_MAX_MESHES; i++)
        if (sc.mesh[i].file[0] && sc.mesh[i].file[0] != '/') {
            char sec[16];
            scene_mesh_section(i, sec, sizeof sec);
            snprintf(err, sizeof err, "%s.file %.900s: the master needs an absolute path", sec,
                     sc.mesh[i].file);
            bad = 1;
        }
    /* Read once here, so that a bad mesh refuses the job before anything renders. */
    mesh_set_t meshes;
    mesh_set_init(&meshes);
    if (!bad && meshload_scene(&sc, &meshes, err, sizeof err)) bad = 1;
    uint64_t id = sched_next_id(m->sched);
    if (!bad && (sub.flags & PROTO_SUBMIT_CHECK) && parent_failed[0]) {
        log_debug("submit --check: would fail at once: %s", parent_failed);
        s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_STATE, 0, parent_failed);
    } else if (!bad && (sub.flags & PROTO_SUBMIT_CHECK)) {
        log_debug("submit --check: ok (would be job %llu)", (unsigned long long)id);
        s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_OK, id, "checked; no job made");
    } else if (bad) {
        log_info("submit rejected: %s", err);
        s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_BADREQ, 0, err);
    } else if (s_store_add(m, id, &sub, mapped_ini ? mapped_ini : sub.scene, out)) {
        s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_INTERNAL, 0, "the master cannot record the job");
    } else {
        /* Recorded before the reply: a job the client was told about survives a crash. */
        sched_submit(m->sched, &sc, sub.first, sub.last, out, sub.priority);
        sched_job_get(m->sched, id)->flags = sub.flags & ~(uint32_t)PROTO_SUBMIT_FRAME_LIST;
        sched_job_set_frames(m->sched, id, sub.frames);   /* checked by the decoder */
        sched_set_after(m->sched, id, sub.after, sub.nafter);
        log_info("job %llu: frames %d-%d%s%.200s%s -> %s (priority %d)", (unsigned long long)id,
                 sub.first, sub.last, sub.frames[0] ? " (" : "", sub.frames,
                 sub.frames[0] ? ")" : "", out, sub.priority);
        sched_job_t *j = sched_job_get(m->sched, id);
        if (j) sched_job_take_meshes(j, &meshes);
        s_persist(m);           /* a job --after one that already failed fails at once */
        /* That job is made, and failed: the reply says so (PROTO_ST_STATE with its id), so
         * that the submit fails as stf wait would on it, not with exit 0. */
        if (j && j->state == SCHED_JOB_FAILED)
            s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_STATE, id, j->message);
        else
            s_reply(m, peer, PROTO_SUBMIT_REPLY, PROTO_ST_OK, id, "");
    }
    mesh_set_free(&meshes);
    free(mapped_ini);
    proto_submit_free(&sub);
}

/* A job's STATUS record, for the STATUS reply and the HTTP API alike: the scheduler's, with its
 * monotonic times turned into UNIX seconds (0 stays "not yet") by one offset taken at start,
 * so that the same time reads the same in every reply. */
static void s_job_info(s_master *m, const sched_job_t *j, double now, proto_job_info_t *info)
{
    sched_job_info(m->sched, j, now, info);
    if (info->submitted > 0) info->submitted += m->to_unix;
    if (info->started > 0) info->started += m->to_unix;
    if (info->ended > 0) info->ended += m->to_unix;
}

static void s_on_status(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    proto_job_req_t req;
    char err[256];
    if (proto_decode_job_req(data, len, PROTO_STATUS, &req, err, sizeof err)) {
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    double now = clock_now();
    proto_status_reply_t rep = {0, NULL, NULL};
    if (req.job) {
        sched_job_t *j = sched_job_get(m->sched, req.job);
        if (!j) {
            snprintf(err, sizeof err, "unknown job %llu", (unsigned long long)req.job);
            s_reply(m, peer, PROTO_ERROR, PROTO_ST_NOTFOUND, 0, err);
            return;
        }
        rep.jobs = xcalloc(1, sizeof *rep.jobs);
        s_job_info(m, j, now, &rep.jobs[0]);
        rep.count = 1;
    } else {
        sched_job_t **jobs;
        size_t n = sched_jobs(m->sched, &jobs);
        rep.jobs = xcalloc(n ? n : 1, sizeof *rep.jobs);
        for (size_t i = 0; i < n; i++)
            if (jobs[i]) s_job_info(m, jobs[i], now, &rep.jobs[rep.count++]);
    }
    int rc = proto_encode_status_reply(&m->out, &rep);
    free(rep.jobs);
    if (rc == 0) s_send_buf(m, peer);
    else s_reply(m, peer, PROTO_ERROR, PROTO_ST_INTERNAL, 0, proto_strerror(rc));
}

/* Why a job that ended refuses a job command, the reason in "cannot pause job N: REASON":
 * "it is already done", "it has already failed" or "it is already cancelled". */
static const char *s_ended_why(sched_job_state_t state)
{
    return state == SCHED_JOB_DONE     ? "it is already done"
           : state == SCHED_JOB_FAILED ? "it has already failed"
                                       : "it is already cancelled";
}

static void s_on_cancel(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    proto_job_req_t req;
    char err[256];
    if (proto_decode_job_req(data, len, PROTO_CANCEL, &req, err, sizeof err)) {
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    int st = sched_cancel(m->sched, req.job);
    const sched_job_t *j = sched_job_get(m->sched, req.job);
    char msg[128];
    /* An ended job: what it ended as, so that "already cancelled" reads as such. */
    if (st == PROTO_ST_OK) snprintf(msg, sizeof msg, "cancelled");
    else if (st == PROTO_ST_NOTFOUND || !j) snprintf(msg, sizeof msg, "unknown job");
    else snprintf(msg, sizeof msg, "%s", s_ended_why(j->state));
    if (st == PROTO_ST_OK) log_info("job %llu cancelled", (unsigned long long)req.job);
    /* On disk before the reply; a cancel that is not says so (the job is cancelled here all
     * the same, and recorded by a later persist). */
    if (s_persist(m) && st == PROTO_ST_OK) {
        st = PROTO_ST_INTERNAL;
        snprintf(msg, sizeof msg, "cancelled, but the state file cannot record it yet (see "
                                  "the master's log)");
    }
    s_reply(m, peer, PROTO_CANCEL_REPLY, st, req.job, msg);
}

/* One job control (CONTROL, or a dashboard button): applied by the scheduler, recorded before
 * the answer, logged, and in the job's log. Returns a PROTO_ST_*, with msg "key=value ..." for
 * the client to print when OK, else why not. */
static int s_control(s_master *m, const proto_control_t *c, const char *via, char *msg,
                     size_t msglen)
{
    static const char *const ops[PROTO_CTL_END] = {"", "paused", "resumed", "priority", "requeued"};
    sched_job_t *j = sched_job_get(m->sched, c->job);
    if (!j) {
        snprintf(msg, msglen, "unknown job %llu", (unsigned long long)c->job);
        return PROTO_ST_NOTFOUND;
    }
    int first = c->all ? j->first : c->first, last = c->all ? j->last : c->last, st;
    char text[128] = "", why[256] = "";
    sched_clock(m->sched, clock_now());   /* pause times count from now (a dashboard POST too) */
    if (c->op == PROTO_CTL_PAUSE || c->op == PROTO_CTL_RESUME) {
        st = sched_pause(m->sched, c->job, c->op == PROTO_CTL_PAUSE);
        snprintf(msg, msglen, "paused=%s", c->op == PROTO_CTL_PAUSE ? "yes" : "no");
    } else if (c->op == PROTO_CTL_PRIORITY) {
        st = sched_set_priority(m->sched, c->job, c->priority);
        snprintf(msg, msglen, "priority=%d", (int)c->priority);
        snprintf(text, sizeof text, "%d", (int)c->priority);
    } else {
        /* An ended job comes back to life on its old output: the submit's clash check, or it
         * and a job submitted on its pattern since would overwrite each other's frames. A live
         * one was checked when it became live. */
        if (j->state >= SCHED_JOB_DONE && j->output && first >= j->first && last <= j->last &&
            first <= last) {
            args_frame_set_t in;
            s_requeue_frames(j, first, last, &in);
            int clash = s_check_output_clash(m, j->id, j->output, &in, j->after, j->nafter, msg,
                                             msglen);
            args_frame_set_free(&in);
            if (clash) return PROTO_ST_BADREQ;
        }
        st = sched_requeue(m->sched, c->job, first, last, why, sizeof why);
        snprintf(msg, msglen, "state=%s frames=%d-%d", proto_job_state_name((int32_t)j->state),
                 first, last);
        snprintf(text, sizeof text, "frames %d-%d", first, last);
    }
    if (st == PROTO_ST_STATE && c->op == PROTO_CTL_REQUEUE) {
        /* sched_requeue refuses an ended job only for its meshes, freed when it ended. */
        snprintf(msg, msglen, "its meshes were let go when it ended; submit it again");
        return st;
    }
    if (st == PROTO_ST_STATE) {
        snprintf(msg, msglen, "%s", s_ended_why(j->state));
        return st;
    }
    if (st == PROTO_ST_BADREQ && why[0]) {
        snprintf(msg, msglen, "%s", why);
        return st;
    }
    if (st == PROTO_ST_BADREQ && first >= j->first && last <= j->last && first <= last) {
        snprintf(msg, msglen, "frames %d-%d hold none of job %llu's frames (%.200s)", first, last,
                 (unsigned long long)c->job, j->frames && *j->frames ? j->frames : "");
        return st;
    }
    if (st == PROTO_ST_BADREQ) {
        snprintf(msg, msglen, "frames %d-%d are not within job %llu's %d-%d", first, last,
                 (unsigned long long)c->job, j->first, j->last);
        return st;
    }
    log_info("job %llu %s%s%s%s", (unsigned long long)c->job, ops[c->op], text[0] ? " " : "", text, via);
    char err[512];
    double now = store_wall_now();
    s_take_changes(m);
    int bad = store_begin(m->store, err, sizeof err);
    if (!bad) {
        /* A requeue of an ended job may narrow its frame list (sched_requeue). */
        bad = (c->op == PROTO_CTL_REQUEUE &&
               (store_frames_forget(m->store, c->job, first, last, err, sizeof err) ||
                store_job_frames(m->store, c->job, j->frames ? j->frames : "", err, sizeof err))) ||
              store_event_add(m->store, c->job, now, ops[c->op], text, err, sizeof err) ||
              s_record_changes(m, err, sizeof err);
    }
    if (s_persist_end(m, bad, err, sizeof err)) {
        snprintf(msg, msglen, "%s, but the state file cannot record it yet (see the master's log)",
                 ops[c->op]);
        return PROTO_ST_INTERNAL;
    }
    return PROTO_ST_OK;
}

static void s_on_control(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    proto_control_t c;
    char err[256], msg[1024];
    if (proto_decode_control(data, len, &c, err, sizeof err)) {
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    int st = s_control(m, &c, "", msg, sizeof msg);
    s_reply(m, peer, PROTO_CONTROL_REPLY, st, c.job, msg);
}

static void s_on_workers(s_master *m, const transport_peer_t *peer)
{
    proto_workers_reply_t rep = {0, NULL, NULL};
    rep.workers = sched_worker_infos(m->sched, clock_now(), &rep.count);
    int rc = proto_encode_workers_reply(&m->out, &rep);
    free(rep.workers);
    if (rc == 0) s_send_buf(m, peer);
    else s_reply(m, peer, PROTO_ERROR, PROTO_ST_INTERNAL, 0, proto_strerror(rc));
}

/* What only the scheduler sees (tile failures, lost workers) goes into the job's log. */
static void s_on_event(void *ctx, uint64_t job, const char *kind, const char *text)
{
    s_master *m = ctx;
    char err[512];
    if (store_event_add(m->store, job, store_wall_now(), kind, text, err, sizeof err))
        log_error("%s", err);
}

/* The events of job after seq `after` (at most PROTO_MAX_EVENTS) as wire events pointing into
 * *sev. Returns the count, or -1 with the store's message logged. Free both arrays. */
static long s_job_events(s_master *m, uint64_t job, uint64_t after, store_event_t **sev,
                         proto_event_t **ev)
{
    char err[512];
    size_t n = 0;
    *ev = NULL;
    if (store_events(m->store, job, after > INT64_MAX ? INT64_MAX : (int64_t)after,
                     PROTO_MAX_EVENTS, sev, &n, err, sizeof err)) {
        log_error("%s", err);
        return -1;
    }
    *ev = xcalloc(n ? n : 1, sizeof **ev);
    for (size_t i = 0; i < n; i++)
        (*ev)[i] = (proto_event_t){(uint64_t)(*sev)[i].seq, (*sev)[i].t, (*sev)[i].kind, (*sev)[i].text};
    return (long)n;
}

static void s_on_logs(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    proto_logs_req_t req;
    char err[256];
    if (proto_decode_logs_req(data, len, &req, err, sizeof err)) {
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    const sched_job_t *j = sched_job_get(m->sched, req.job);
    if (!j) {
        snprintf(err, sizeof err, "unknown job %llu", (unsigned long long)req.job);
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_NOTFOUND, 0, err);
        return;
    }
    store_event_t *sev = NULL;
    proto_event_t *ev = NULL;
    long n = s_job_events(m, req.job, req.after, &sev, &ev);
    if (n < 0) {
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_INTERNAL, 0, "cannot read the job's log");
        return;
    }
    proto_logs_reply_t rep = {req.job, (int32_t)j->state, (uint32_t)n, ev, NULL};
    int rc = proto_encode_logs_reply(&m->out, &rep);
    if (rc == 0) s_send_buf(m, peer);
    else s_reply(m, peer, PROTO_ERROR, PROTO_ST_INTERNAL, 0, proto_strerror(rc));
    free(ev);
    store_events_free(sev, (size_t)n);
}

/* Answers one dashboard query from the scheduler and the job logs, as JSON built like bin/stf's
 * --json output. */
static void s_answer(void *ctx, http_query_t *q)
{
    s_master *m = ctx;
    double now = clock_now();
    char *body = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&body, &len);
    if (!f) {
        q->status = 500;
        return;
    }
    q->status = 200;
    int error_body = 0;   /* the body is an {"error":...} for the status */
    proto_job_info_t info;
    sched_job_t *j = q->job ? sched_job_get(m->sched, q->job) : NULL;
    if (q->kind != HTTP_Q_JOBS && q->kind != HTTP_Q_WORKERS && !j) {
        q->status = 404;
    } else if (q->kind == HTTP_Q_JOBS) {
        sched_job_t **jobs;
        size_t n = sched_jobs(m->sched, &jobs);
        int k = 0;
        fputc('[', f);
        for (size_t i = 0; i < n; i++) {
            if (!jobs[i]) continue;
            if (k++) fputc(',', f);
            s_job_info(m, jobs[i], now, &info);
            json_job(f, &info);
        }
        fputc(']', f);
    } else if (q->kind == HTTP_Q_JOB) {
        s_job_info(m, j, now, &info);
        json_job(f, &info);
    } else if (q->kind == HTTP_Q_WORKERS) {
        uint32_t n;
        proto_worker_info_t *ws = sched_worker_infos(m->sched, now, &n);
        fputc('[', f);
        for (uint32_t i = 0; i < n; i++) {
            if (i) fputc(',', f);
            json_worker(f, &ws[i]);
        }
        fputc(']', f);
        free(ws);
    } else if (q->kind == HTTP_Q_LOG) {
        store_event_t *sev = NULL;
        proto_event_t *ev = NULL;
        long n = s_job_events(m, q->job, q->after, &sev, &ev);
        if (n < 0) q->status = 500;
        fputc('[', f);
        for (long i = 0; i < n; i++) {
            if (i) fputc(',', f);
            json_event(f, &ev[i]);
        }
        fputc(']', f);
        free(ev);
        if (n >= 0) store_events_free(sev, (size_t)n);
    } else if (q->kind != HTTP_Q_CANCEL) {
        /* Job control: the answer is stf's --json for it, {"job":ID, KEY:VALUE...}. */
        proto_control_t c = {.job = q->job, .all = q->first < 0, .first = q->first,
                             .last = q->last, .priority = (int32_t)q->value,
                             .op = q->kind == HTTP_Q_PAUSE      ? PROTO_CTL_PAUSE
                                   : q->kind == HTTP_Q_RESUME   ? PROTO_CTL_RESUME
                                   : q->kind == HTTP_Q_PRIORITY ? PROTO_CTL_PRIORITY
                                                                : PROTO_CTL_REQUEUE};
        char msg[1024], why[1100];
        int st = s_control(m, &c, " (HTTP)", msg, sizeof msg);
        if (st == PROTO_ST_OK) {
            json_control(f, q->job, msg);
        } else {
            /* {"error":...}, worded as stf words it */
            q->status = st == PROTO_ST_STATE ? 409 : st == PROTO_ST_BADREQ ? 400 : 500;
            snprintf(why, sizeof why, "cannot %s job %llu: %s", proto_ctl_action(c.op),
                     (unsigned long long)q->job, msg);
            fputs("{\"error\":", f);
            json_str(f, why);
            fputc('}', f);
            error_body = 1;
        }
    } else {
        int st = sched_cancel(m->sched, q->job);
        if (s_persist(m) && st == PROTO_ST_OK) {
            q->status = 500;
        } else if (st == PROTO_ST_OK) {
            log_info("job %llu cancelled (dashboard)", (unsigned long long)q->job);
            fprintf(f, "{\"job\":%llu,\"state\":\"cancelled\"}", (unsigned long long)q->job);
        } else {
            q->status = 409;
        }
    }
    fputc('\n', f);
    if (fclose(f) || (q->status != 200 && !error_body)) {
        free(body);
        if (q->status == 200) q->status = 500;
        return;
    }
    q->body = body;
    q->len = len;
}

/* Notes in the store what is at path before the frame replaces it, so that a restart after a
 * crash between the rename and the frame's row still knows the frame is written. A store that
 * fails is logged: at worst the frame is rendered again after a crash. Returns 0. */
static int s_frame_pending(s_master *m, uint64_t job, int frame, int dirfd, const char *name,
                           const char *path)
{
    char err[512];
    struct stat st;
    uint64_t ino = 0;
    int64_t mtime = 0;
    if (fstatat(dirfd, name, &st, AT_SYMLINK_NOFOLLOW) == 0) {
        ino = (uint64_t)st.st_ino;
        mtime = (int64_t)st.st_mtim.tv_sec * 1000000000 + st.st_mtim.tv_nsec;
    }
    if (store_frame_pending(m->store, job, frame, path, ino, mtime, err, sizeof err))
        log_error("%s", err);
    return 0;
}

/* At start: a frame pending in the store whose path now holds another file than before was
 * renamed into place just before a crash. */
static int s_settle_one(void *ctx, uint64_t job, int frame, const char *path, uint64_t prev_ino,
                        int64_t prev_mtime_ns)
{
    (void)ctx;
    struct stat st;
    if (stat(path, &st) != 0) return 0;
    int64_t mtime = (int64_t)st.st_mtim.tv_sec * 1000000000 + st.st_mtim.tv_nsec;
    int written = (uint64_t)st.st_ino != prev_ino || mtime != prev_mtime_ns;
    if (written)
        log_info("job %llu frame %d: %s was renamed into place before the crash: written",
                 (unsigned long long)job, frame, path);
    return written;
}

/* Records, in one transaction, a frame's row and its event (text: NULL when the frame failed,
 * and has no row) with the job's new state and the frame's stf:error (negative: none, as for a
 * skipped frame): right after a frame's rename, or when --skip-existing leaves it out
 * (skipped = 1), so that a restart neither renders it nor looks at its file again, and shows
 * the job's latest error. */
static void s_record_frame(s_master *m, uint64_t job, int frame, int skipped, double error,
                           const char *text)
{
    char err[512];
    double wall = store_wall_now();
    if (store_begin(m->store, err, sizeof err)) {
        s_persist_end(m, 1, err, sizeof err);
        return;
    }
    /* A frame whose row is lost with a failed transaction still has its pending row (written
     * before its file): the next start finds it written. */
    int bad = text && (store_frame_written(m->store, job, frame, skipped, wall, err, sizeof err) ||
                       store_event_add(m->store, job, wall, skipped ? "skipped" : "frame", text,
                                       err, sizeof err) ||
                       (error >= 0 && store_job_error(m->store, job, error, err, sizeof err)));
    s_persist_end(m, bad || s_record_changes(m, err, sizeof err), err, sizeof err);
}

/* Ends frame f's write: logs it, gives its pixels to the dashboard and tells the scheduler how
 * it went (err: NULL when written), then records it. */
static void s_frame_end(s_master *m, sched_frame_t *f, double seconds, const char *path,
                        const char *err)
{
    sched_job_t *j = sched_job_get(m->sched, f->job);
    char etext[200];
    output_error_text(j, f, etext, sizeof etext);
    if (err) log_error("job %llu: %s", (unsigned long long)f->job, err);
    else
        /* The bytes come right after the time, where scripts read them (bench.sh, the
         * fan-out bench); the error and what else the frame says follow. */
        log_info("job %llu frame %d: %.3f s, %llu bytes to workers and %llu from them, %s, sets "
                 "sent: %u FRAME, %u FRAME_DELTA -> %s",
                 (unsigned long long)f->job, f->frame, seconds,
                 (unsigned long long)m->to_workers, (unsigned long long)m->from_workers, etext,
                 m->sets_full, m->sets_delta, path);
    if (!err && m->http && f->rgba) {
        /* The stitched pixels move to the dashboard rather than being freed with the frame. */
        http_set_preview(m->http, f->job, f->frame, f->width, f->height, f->rgba);
        f->rgba = NULL;
    }
    m->to_workers = m->from_workers = 0;
    m->sets_full = m->sets_delta = 0;
    char text[4200];
    uint64_t job = f->job;
    int frame = f->frame;
    double error = sched_frame_error(f);
    snprintf(text, sizeof text, "%d written in %.3f s, %s -> %.3800s", frame, seconds, etext, path);
    sched_frame_finish(m->sched, f, err);
    s_record_frame(m, job, frame, 0, error, err ? NULL : text);
}

/* Stitching is done: hands the frame (tries: the attempts made before this one) to the
 * writer, whose thread writes it while this loop goes on handing out the next frame's tiles
 * (an EXR's encode and its two fsyncs took a one-worker farm's cores for 10 to 15 % of its
 * time when they were done here). A refusal (outside the root, a symlink) ends the frame at
 * once. */
static void s_write_frame(s_master *m, sched_frame_t *f, double now, int tries)
{
    char path[4096], err[1024];
    /* By handle, not by name: the frame's directory is opened (and made) beneath the root's
     * descriptor following no symlink, and the frame written into it, so that a link swapped
     * in after any check cannot send the file elsewhere. A refusal there is not retried; a
     * write into the folder that fails is (s_frame_written). */
    sched_job_t *j = sched_job_get(m->sched, f->job);
    const char *name = NULL;
    int dirfd = -1;
    if (cli_format_path(j->output, f->frame, path, sizeof path, err, sizeof err) ||
        (dirfd = outroot_open_parent(m->out_root_fd, m->out_root, path, &name, err,
                                     sizeof err)) < 0) {
        s_frame_end(m, f, now - f->t_start, path, err);
        return;
    }
    s_frame_pending(m, f->job, f->frame, dirfd, name, path);
    writer_put(m->writer, &j->scene, f, now - f->t_start, dirfd, name, path, j->starts, tries);
}

/* A frame the writer is done with. One whose job ended or went back to queued meanwhile is
 * dropped (its frame in flight is gone, or is another run's); a failed write is tried again
 * after a pause while tries are left, the frame staying in flight with its pixels back. */
static void s_frame_written(s_master *m, writer_item_t *it, double now)
{
    sched_job_t *j = sched_job_get(m->sched, it->f.job);
    sched_frame_t *f = sched_frame_get(m->sched, it->f.job, it->f.frame);
    if (!j || !f || j->starts != it->tag || f->seq != it->f.seq || f->rgba) {
        log_debug("job %llu frame %d: written after its job stopped",
                  (unsigned long long)it->f.job, it->f.frame);
        writer_item_free(it);
        return;
    }
    f->rgba = it->f.rgba;
    f->extra = it->f.extra;
    it->f.rgba = it->f.extra = NULL;
    int tries = it->tries;
    if (it->rc && tries + 1 < S_WRITE_TRIES) {
        double wait = S_WRITE_RETRY_S * (double)(1 << tries);
        char text[1300];
        snprintf(text, sizeof text, "frame %d: %.1100s; attempt %d of %d in %.0f s", f->frame,
                 it->err, tries + 2, S_WRITE_TRIES, wait);
        log_warn("job %llu: write failed: %s", (unsigned long long)f->job, text);
        s_on_event(m, f->job, "write_failed", text);
        if (m->nretry == m->cap_retry) {
            m->cap_retry = m->cap_retry ? 2 * m->cap_retry : 4;
            m->retry = xrealloc(m->retry, m->cap_retry * sizeof *m->retry);
        }
        m->retry[m->nretry++] = (struct s_retry){f->job, f->frame, tries + 1, now + wait};
        writer_item_free(it);
        return;
    }
    char err[1100];
    if (it->rc && tries) snprintf(err, sizeof err, "%.900s (%d attempts)", it->err, tries + 1);
    else if (it->rc) snprintf(err, sizeof err, "%s", it->err);
    s_frame_end(m, f, it->seconds, it->path, it->rc ? err : NULL);
    writer_item_free(it);
}

/* Ends the frames the writer has written (with wait, every frame handed over). */
static void s_take_written(s_master *m, int wait)
{
    writer_item_t *it;
    while ((it = writer_take(m->writer, wait))) s_frame_written(m, it, clock_now());
}

/* A worker whose message we cannot decode is broken, and we cannot tell which tile it meant:
 * its tiles are requeued at once (as failures on it, so that a tile that breaks workers still
 * fails its job) rather than when the task timeout ends, and DISCONNECT makes it start over. */
static void s_drop_broken(s_master *m, sched_worker_t *w, const transport_peer_t *peer,
                          const char *what, const char *err)
{
    char why[512];
    snprintf(why, sizeof why, "worker %s sent a bad %s: %s", w->name, what, err);
    int n = sched_worker_lost(m->sched, w, 1, why, clock_now());
    log_warn("%s; dropped, %d tile(s) requeued", why, n);
    s_send_empty(m, peer, PROTO_DISCONNECT);
}

static void s_on_result(s_master *m, sched_worker_t *w, const transport_peer_t *peer,
                        const void *data, size_t len)
{
    proto_result_t r;
    char err[256];
    if (proto_decode_result(data, len, &r, err, sizeof err)) {
        s_drop_broken(m, w, peer, "RESULT", err);
        return;
    }
    double now = clock_now();
    sched_frame_t *done;
    tile_rect_t rect = {r.rect.x0, r.rect.y0, r.rect.w, r.rect.h};
    log_debug("tile back: job %llu frame %d tile %u attempt %u from %s", (unsigned long long)r.job,
              r.frame, r.tile, r.attempt, w->name);
    sched_tally_t tally = sched_tally_of(&r);
    int rc = sched_result(m->sched, w, r.job, r.frame, r.tile, r.attempt, rect, r.channels, r.pixels,
                          &tally, now, &done);
    if (rc != SCHED_R_DROPPED && !m->had_result) {
        m->had_result = 1;
        log_info("first tile result %.3f s after the start", now - m->t_up);
    }
    if (rc == SCHED_R_FRAME_DONE) s_write_frame(m, done, now, 0);
    proto_result_free(&r);
}

static void s_on_tile_failed(s_master *m, sched_worker_t *w, const transport_peer_t *peer,
                             const void *data, size_t len)
{
    proto_tile_failed_t tf;
    char err[256];
    if (proto_decode_tile_failed(data, len, &tf, err, sizeof err)) {
        s_drop_broken(m, w, peer, "TILE_FAILED", err);
        return;
    }
    log_warn("worker %s: job %llu frame %d tile %u attempt %u failed: %s", w->name,
             (unsigned long long)tf.job, tf.frame, tf.tile, tf.attempt, tf.message);
    sched_tile_failed(m->sched, w, tf.job, tf.frame, tf.tile, tf.attempt, tf.missing, tf.message,
                      clock_now());
    proto_tile_failed_free(&tf);
}

/* known: the worker the peer already was (from s_on_message's lookup), or NULL. */
static void s_on_hello(s_master *m, const transport_peer_t *peer, const sched_worker_t *known,
                       const void *data, size_t len)
{
    proto_hello_t h;
    char err[256];
    if (proto_decode_hello(data, len, &h, err, sizeof err)) {
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    sched_worker_hello(m->sched, peer->data, peer->len, h.name, h.pid, h.cores, h.threads,
                       clock_now());
    log_info("worker %s %s (pid %u, cores=%u threads=%u)", h.name,
             known ? "said HELLO again: reset" : "joined", h.pid, h.cores, h.threads);
    proto_hello_free(&h);
    /* An answer at once, so that the worker knows it was heard before any tile is due, with
     * our heartbeat interval, which the worker adopts. */
    proto_welcome_t wm = {(uint32_t)(m->hb_interval * 1000.0 + 0.5)};
    if (proto_encode_welcome(&m->out, &wm) == 0) s_send_buf(m, peer);
}

/* A message from a peer whose CURVE key the allow list does not hold (auth_refused_key): it
 * is answered with DENIED and otherwise ignored. What it sent tells a worker (HELLO, READY, ...)
 * from a client (SUBMIT, STATUS, ...), which the log says, with the key as .pub files hold it. */
static void s_on_refused(s_master *m, const transport_peer_t *peer, zmq_msg_t *msg,
                         const char *key)
{
    const void *data = zmq_msg_data(msg);
    size_t len = zmq_msg_size(msg);
    int type = -1;
    char err[256], who[320] = "";
    if (proto_peek_type(data, len, &type, err, sizeof err)) type = -1;
    int worker = type == PROTO_HELLO || type == PROTO_READY || type == PROTO_HEARTBEAT ||
                 type == PROTO_RESULT || type == PROTO_TILE_FAILED || type == PROTO_BYE ||
                 type == PROTO_LOAD;
    int client = type == PROTO_SUBMIT || type == PROTO_STATUS || type == PROTO_CANCEL ||
                 type == PROTO_WORKERS || type == PROTO_CONTROL;
    if (type == PROTO_HELLO) {
        proto_hello_t h;
        if (proto_decode_hello(data, len, &h, err, sizeof err) == 0) {
            snprintf(who, sizeof who, " %.200s (pid %u)", h.name, h.pid);
            proto_hello_free(&h);
        }
    }
    double now = clock_now();
    size_t slot = 0, n = sizeof m->refused / sizeof m->refused[0];
    for (size_t i = 0; i < n; i++) {
        if (strcmp(m->refused[i].key, key) == 0 && m->refused[i].worker == worker) {
            slot = i;
            break;
        }
        if (m->refused[i].logged < m->refused[slot].logged) slot = i;
    }
    if (strcmp(m->refused[slot].key, key) || m->refused[slot].worker != worker ||
        now - m->refused[slot].logged >= S_REFUSED_LOG_S) {
        const char *addr = zmq_msg_gets(msg, "Peer-Address");
        log_warn("refused a %s%s from %s: its CURVE public key %s is not in --curve-allow "
                 "(add its .pub file there to let it in)",
                 worker ? "worker" : client ? "client" : "peer that sent no farm message", who,
                 addr ? addr : "an unknown address", key);
        snprintf(m->refused[slot].key, sizeof m->refused[slot].key, "%s", key);
        m->refused[slot].worker = worker;
        m->refused[slot].logged = now;
    }
    char why[256];
    snprintf(why, sizeof why, "authentication failed: the master's --curve-allow does not list "
             "this key (%s); check --curve-key, or add its .pub to the master's allow list", key);
    s_reply(m, peer, PROTO_ERROR, PROTO_ST_DENIED, 0, why);
}

/* Logs the handshakes that failed since the last call (a peer holding another master's public
 * key, or one without CURVE where CURVE is on, or the other way round). */
static void s_monitor_drain(s_master *m)
{
    transport_event_t ev;
    char err[256];
    int r = 0;
    while (m->mon && (r = transport_monitor_read(m->mon, &ev, err, sizeof err)) == 1) {
        int failed = ev.event == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL ||
                     ev.event == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL ||
                     ev.event == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH;
        if (!failed) continue;
        double now = clock_now();
        size_t slot = 0, n = sizeof m->failed / sizeof m->failed[0];
        for (size_t i = 0; i < n; i++) {
            if (m->failed[i].event == ev.event && m->failed[i].value == ev.value) {
                slot = i;
                break;
            }
            if (m->failed[i].logged < m->failed[slot].logged) slot = i;
        }
        if (m->failed[slot].event == ev.event && m->failed[slot].value == ev.value &&
            now - m->failed[slot].logged < S_REFUSED_LOG_S)
            continue;
        m->failed[slot].event = ev.event;
        m->failed[slot].value = ev.value;
        m->failed[slot].logged = now;
        /* A peer that finds the mechanism wrong first just hangs up: this side may see only the
         * broken pipe (NO_DETAIL), not the mismatch. */
        const char *why =
            ev.event == ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL
                ? (m->zap ? "the peer broke the handshake off (it may not use CURVE, or hold "
                            "another master's public key)"
                          : "the peer broke the handshake off (it may use CURVE, which this "
                            "master runs without)")
            : ev.event != ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL ? "the handshake failed"
            : ev.value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH
                ? (m->zap ? "it does not use CURVE (no --curve-key and --curve-server)"
                          : "it uses CURVE, which this master runs without")
                : "its CURVE HELLO did not open: its --curve-server is not this master's public key";
        log_warn("authentication failed for a worker or client on %s: %s (event 0x%x, 0x%x; "
                 "logged once a minute)", ev.address, why, (unsigned)ev.event, ev.value);
    }
    if (r < 0) log_warn("%s", err);
}

/* One message from the ROUTER. Nothing here trusts the payload: every decoder checks it, and
 * anything we cannot use gets an ERROR reply (the identity is always known at a ROUTER). */
static void s_on_message(s_master *m, const transport_peer_t *peer, const void *data, size_t len)
{
    int type;
    char err[256];
    if (proto_peek_type(data, len, &type, err, sizeof err)) {
        log_debug("undecodable message (%zu bytes): %s", len, err);
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    sched_worker_t *w = sched_worker_find(m->sched, peer->data, peer->len);
    sched_clock(m->sched, clock_now());
    if (w) {
        w->last_seen = clock_now();
        m->from_workers += len;
    }
    switch (type) {
    case PROTO_HELLO: s_on_hello(m, peer, w, data, len); return;
    case PROTO_SUBMIT: s_on_submit(m, peer, data, len); return;
    case PROTO_STATUS: s_on_status(m, peer, data, len); return;
    case PROTO_CANCEL: s_on_cancel(m, peer, data, len); return;
    case PROTO_LOGS: s_on_logs(m, peer, data, len); return;
    case PROTO_CONTROL: s_on_control(m, peer, data, len); return;
    case PROTO_WORKERS:
        if (proto_decode_empty(data, len, type, err, sizeof err))
            s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        else s_on_workers(m, peer);
        return;
    case PROTO_READY: case PROTO_HEARTBEAT: case PROTO_BYE: case PROTO_RESULT:
    case PROTO_TILE_FAILED: case PROTO_LOAD:
        break;
    default:
        snprintf(err, sizeof err, "unexpected message type %s", proto_type_name(type));
        s_reply(m, peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, err);
        return;
    }
    if (!w) {
        /* A worker we do not know (we restarted, or declared it dead): make it start over. */
        if (type != PROTO_BYE) s_send_empty(m, peer, PROTO_DISCONNECT);
        return;
    }
    if (type == PROTO_READY) {
        proto_ready_t r;
        if (proto_decode_ready(data, len, &r, err, sizeof err) == 0) {
            log_debug("worker %s ready (credit %u)", w->name, (unsigned)r.credit);
            sched_worker_ready(m->sched, w, r.credit);
        } else {
            s_drop_broken(m, w, peer, "READY", err);
        }
    } else if (type == PROTO_BYE) {
        char name[256];
        snprintf(name, sizeof name, "%s", w->name);
        int n = sched_worker_lost(m->sched, w, 0, "worker left", clock_now());
        log_info("worker %s left (BYE), %d tile(s) requeued", name, n);
    } else if (type == PROTO_RESULT) {
        s_on_result(m, w, peer, data, len);
    } else if (type == PROTO_TILE_FAILED) {
        s_on_tile_failed(m, w, peer, data, len);
    } else if (type == PROTO_LOAD) {
        proto_load_t l;
        if (proto_decode_load(data, len, &l, err, sizeof err)) {
            s_drop_broken(m, w, peer, "LOAD", err);
            return;
        }
        snprintf(w->host, sizeof w->host, "%s", l.host);
        memcpy(w->load, l.load, sizeof w->load);
        w->mem_free = l.mem_free;
        w->mem_total = l.mem_total;
        proto_load_free(&l);
    }
}

/* A frame the producer could not make fails its job once the frames before it are written. */
static void s_fail_held(s_master *m, s_feed_t *fd)
{
    if (!fd->fail_job || sched_frames_in_flight(m->sched, fd->fail_job) > 0) return;
    log_error("job %llu: %s", (unsigned long long)fd->fail_job, fd->fail_msg);
    sched_job_fail(m->sched, fd->fail_job, fd->fail_msg);
    fd->fail_job = 0;
}

/* Hands the frames fd's producer made to the scheduler while its job wants them. */
static void s_feed_one(s_master *m, s_feed_t *fd, double now)
{
    uint64_t pjob;
    int wframe, pframe;
    unsigned char *msg, *delta;
    size_t len, delta_len;
    char err[sizeof fd->fail_msg];
    for (;;) {
        sched_job_t *j = sched_job_get(m->sched, fd->job);
        if (fd->fail_job || !sched_job_wants_frame(m->sched, j, &wframe) ||
            !producer_pop(fd->prod, &pjob, &pframe, &msg, &len, &delta, &delta_len, err,
                          sizeof err))
            return;
        if (!msg) {
            /* The frames before this one are still written: it fails when its turn comes. */
            fd->fail_job = pjob;
            snprintf(fd->fail_msg, sizeof fd->fail_msg, "%s", err);
            s_fail_held(m, fd);
            return;
        }
        /* --skip-existing: the dynamics ran (the next frame needs them), the render is left
         * out when this scene's frame is on disk already. So it is for a job restored from the
         * state file up to its first frame not on disk: a frame written just before a crash
         * whose record did not reach the store is not rendered again. */
        char path[4096];
        int probe = j->resume_probe;
        if (((j->flags & PROTO_SUBMIT_SKIP_EXISTING) || probe) &&
            output_frame_current(&j->scene, j->output, pframe, path, sizeof path)) {
            free(msg);
            free(delta);
            if (sched_frame_skip(m->sched, pjob, pframe, now) == 0) {
                char text[4200];
                const char *why = probe && !(j->flags & PROTO_SUBMIT_SKIP_EXISTING)
                                      ? "was written before the master's restart"
                                      : "is this scene's already";
                log_info("job %llu frame %d: %s %s: skipped", (unsigned long long)pjob, pframe,
                         path, why);
                snprintf(text, sizeof text, "%d: %.4000s %s", pframe, path, why);
                s_record_frame(m, pjob, pframe, 1, -1, text);
            }
            continue;
        }
        j->resume_probe = 0;
        if (sched_frame_ready(m->sched, pjob, pframe, msg, len, now)) {
            log_debug("producer frame %d of job %llu not wanted", pframe, (unsigned long long)pjob);
            free(msg);
            free(delta);
        } else if (delta && sched_frame_delta(m->sched, pjob, pframe, delta, delta_len)) {
            free(delta);
        } else {
            log_debug("job %llu frame %d ready", (unsigned long long)pjob, pframe);
        }
    }
}

/* Keeps one producer on each running job (a job that went back to queued and runs again
 * starts its dynamics over, at its first unwritten frame) and hands their frames to the
 * scheduler, the best job first. */
static void s_feed_frames(s_master *m, double now)
{
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) {
        s_feed_t *fd = &m->feeds[i];
        const sched_job_t *fj = fd->fail_job ? sched_job_get(m->sched, fd->fail_job) : NULL;
        if (fd->fail_job && (!fj || fj->state != SCHED_JOB_RUNNING || fj->starts != fd->starts))
            fd->fail_job = 0;    /* cancelled, paused or pre-empted meanwhile */
        s_fail_held(m, fd);
    }
    sched_job_t *const *run;
    size_t n = sched_running(m->sched, now, &run);
    /* Producers whose job no longer runs (in this run) stop; free ones take the new jobs. */
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) {
        s_feed_t *fd = &m->feeds[i];
        if (!fd->job) continue;
        int keep = 0;
        for (size_t k = 0; k < n; k++) keep |= run[k]->id == fd->job && run[k]->starts == fd->starts;
        if (keep) continue;
        producer_start(fd->prod, 0, NULL, 0, -1);
        fd->job = 0;
        fd->fail_job = 0;
    }
    for (size_t k = 0; k < n; k++) {
        int have = -1, free_slot = -1;
        for (int i = 0; i < SCHED_MAX_RUNNING; i++) {
            if (m->feeds[i].job == run[k]->id) have = i;
            if (!m->feeds[i].job && free_slot < 0) free_slot = i;
        }
        if (have >= 0) continue;
        assert(free_slot >= 0);
        s_feed_t *fd = &m->feeds[free_slot];
        log_info("job %llu started (priority %d)", (unsigned long long)run[k]->id, run[k]->priority);
        /* next_frame: a resumed job starts at its first unwritten frame. */
        producer_start(fd->prod, run[k]->id, &run[k]->scene, run[k]->next_frame, run[k]->last);
        fd->job = run[k]->id;
        fd->starts = run[k]->starts;
    }
    for (size_t k = 0; k < n; k++) {
        for (int i = 0; i < SCHED_MAX_RUNNING; i++)
            if (m->feeds[i].job && m->feeds[i].job == run[k]->id) {
                s_feed_one(m, &m->feeds[i], now);
                break;
            }
        n = sched_running(m->sched, now, &run);   /* a failure may have ended one */
    }
}

static void s_assign(s_master *m, double now)
{
    sched_assign_t a;
    while (sched_assign_next(m->sched, now, &a)) {
        transport_peer_t peer;
        peer.len = a.worker->ident_len;
        memcpy(peer.data, a.worker->ident, peer.len);
        /* A tile whose JOB, FRAME or TILE could not be sent never reached the worker: it is
         * not blamed for the loss (a master stalled under load can see every worker reconnect
         * at once, and must not fail a job for it). */
        if (a.job_msg && s_send_part(m, &peer, a.job_msg, a.job_len, &a)) continue;
        if (a.gap_msg && s_send_part(m, &peer, a.gap_msg, a.gap_len, &a)) continue;
        if (a.frame_msg && s_send_part(m, &peer, a.frame_msg, a.frame_len, &a)) continue;
        m->sets_delta += (a.gap_msg != NULL) + (a.frame_msg && a.frame_delta);
        m->sets_full += a.frame_msg && !a.frame_delta;
        proto_tile_t t = {a.job, a.frame, a.tile, a.attempt, {a.rect.x0, a.rect.y0, a.rect.w, a.rect.h},
                          a.target};
        log_debug("tile out: job %llu frame %d tile %u attempt %u to %s", (unsigned long long)a.job,
                  a.frame, a.tile, a.attempt, a.worker->name);
        if (proto_encode_tile(&m->out, &t) == 0) s_send_part(m, &peer, m->out.data, m->out.len, &a);
    }
}

static void s_heartbeats(s_master *m, double now)
{
    sched_worker_t **ws;
    size_t n = sched_workers(m->sched, &ws);
    for (size_t i = 0; i < n;) {
        sched_worker_t *w = ws[i];
        if (now - w->last_sent < m->hb_interval) {
            i++;
            continue;
        }
        transport_peer_t peer;
        peer.len = w->ident_len;
        memcpy(peer.data, w->ident, peer.len);
        size_t before = sched_workers(m->sched, &ws);
        s_send_empty(m, &peer, PROTO_HEARTBEAT);
        if (sched_workers(m->sched, &ws) == before) i++;
        n = sched_workers(m->sched, &ws);
    }
}

/* Writes again each frame whose retry is due; a frame no longer in flight (its job was
 * cancelled meanwhile) is forgotten. */
static void s_retry_writes(s_master *m, double now)
{
    for (size_t i = 0; i < m->nretry;) {
        struct s_retry r = m->retry[i];
        if (r.at > now) {
            i++;
            continue;
        }
        m->retry[i] = m->retry[--m->nretry];
        sched_frame_t *f = sched_frame_get(m->sched, r.job, r.frame);
        if (f) s_write_frame(m, f, now, r.tries);
    }
}

static int s_run(s_master *m, long max_batch)
{
    zmq_msg_t msg;
    transport_peer_t peer;
    /* Workers are expired only once every message that has arrived was read: after a stall of
     * the loop (a slow frame write, a busy machine) their heartbeats are still in the socket. */
    int drained = 1;
    while (!s_stop) {
        if (auth_zap_failed(m->zap)) {
            log_error("the CURVE authentication handler stopped: no worker or client can join");
            return STF_EXIT_FAIL;
        }
        s_monitor_drain(m);
        s_take_written(m, 0);
        double now = clock_now();
        s_retry_writes(m, now);
        s_feed_frames(m, now);
        s_assign(m, now);
        s_heartbeats(m, now);
        if (m->hook) hook_reap(m->hook);
        if (drained) sched_expire_workers(m->sched, now, PROTO_HEARTBEAT_LIVENESS * m->hb_interval);
        sched_check_timeouts(m->sched, now);
        s_persist(m);

        int wf;
        if (m->http) http_serve(m->http, s_answer, m);
        /* The socket, the frame writer, the dashboard's queries, and a ready frame of each job
         * that wants one. */
        zmq_pollitem_t items[3 + SCHED_MAX_RUNNING] = {{m->sock, 0, ZMQ_POLLIN, 0},
                                                       {NULL, writer_fd(m->writer), ZMQ_POLLIN, 0}};
        int nitems = 2;
        if (m->http) items[nitems++] = (zmq_pollitem_t){NULL, http_fd(m->http), ZMQ_POLLIN, 0};
        for (int i = 0; i < SCHED_MAX_RUNNING; i++)
            if (m->feeds[i].job &&
                sched_job_wants_frame(m->sched, sched_job_get(m->sched, m->feeds[i].job), &wf))
                items[nitems++] = (zmq_pollitem_t){NULL, producer_fd(m->feeds[i].prod), ZMQ_POLLIN, 0};
        int rc = transport_poll(items, nitems, (long)(m->hb_interval * 1000 / 2 + 1), m->err, sizeof m->err);
        if (rc < 0) {
            log_error("%s", m->err);
            return STF_EXIT_FAIL;
        }
        if (!(items[0].revents & ZMQ_POLLIN)) {
            drained = 1;
            continue;
        }
        /* Bounded batches keep heartbeats and assignment timely under a flood. */
        drained = 0;
        for (long k = 0; k < max_batch && !s_stop; k++) {
            transport_msg_init(&msg);
            rc = transport_router_recv(m->sock, &peer, &msg, ZMQ_DONTWAIT, m->err, sizeof m->err);
            const char *refused = rc == 0 && m->zap ? auth_refused_key(&msg) : NULL;
            if (refused) {
                s_on_refused(m, &peer, &msg, refused);
            } else if (rc == 0) {
                s_on_message(m, &peer, zmq_msg_data(&msg), zmq_msg_size(&msg));
            } else if (rc == TRANSPORT_EFRAMING) {
                log_debug("%s", m->err);
                if (peer.len) s_reply(m, &peer, PROTO_ERROR, PROTO_ST_BADREQ, 0, "expected one frame per message");
            } else if (rc == TRANSPORT_EAGAIN) {
                transport_msg_close(&msg);
                drained = 1;
                break;
            } else {
                transport_msg_close(&msg);
                log_error("%s", m->err);
                return STF_EXIT_FAIL;
            }
            transport_msg_close(&msg);
            /* Results free credit: hand out the next tiles right away. Heartbeats go out
             * between the messages of a batch too, so that no worker takes a long one (results
             * that each end a frame, messages that each end a job) for a dead master. */
            s_take_written(m, 0);
            s_feed_frames(m, clock_now());
            s_assign(m, clock_now());
            s_heartbeats(m, clock_now());
            s_persist(m);
            /* A batch of results that each finish a small frame can last seconds of frame
             * writes: the dashboard's queries are answered between messages, not after it. */
            if (m->http) http_serve(m->http, s_answer, m);
        }
    }
    return STF_EXIT_OK;
}

typedef struct {
    s_master *m;
    double now;
    size_t jobs, queued;
    uint64_t running[SCHED_MAX_RUNNING];   /* the jobs stored as running */
    size_t nrunning;
    uint64_t *hooks;        /* ended jobs whose --on-job-end has not run */
    size_t nhooks, caphooks;
} s_restore_ctx;

/* One stored job back into the scheduler. A stored scene that no longer loads (a key this
 * master does not know) fails its job rather than the start. */
static int s_restore_job(void *arg, const store_job_t *sj, const int *written, size_t nwritten)
{
    s_restore_ctx *c = arg;
    scene_t sc;
    char err[512];
    int state = sj->state;
    const char *message = sj->message;
    mesh_set_t meshes;
    mesh_set_init(&meshes);
    scene_defaults(&sc);
    int ended = state == PROTO_JOB_DONE || state == PROTO_JOB_FAILED || state == PROTO_JOB_CANCELLED;
    /* An ended job renders nothing, but status still shows its scene's name: its scene is
     * loaded too (one that no longer loads shows the default name, as nothing of it is kept). */
    int bad_scene = scene_load_string(&sc, sj->scene, "stored scene", err, sizeof err) ||
                    scene_validate(&sc, err, sizeof err);
    if (!ended && bad_scene) {
        state = PROTO_JOB_FAILED;
        message = err;
        log_warn("job %llu: %s", (unsigned long long)sj->id, err);
    } else if (!ended && scene_meshes(&sc) && meshload_scene(&sc, &meshes, err, sizeof err)) {
        /* The mesh files are read again: a file changed or gone since the submit fails the job. */
        state = PROTO_JOB_FAILED;
        message = err;
        log_warn("job %llu: %s", (unsigned long long)sj->id, err);
    } else if (!ended && (sj->flags & ~(uint32_t)PROTO_SUBMIT_ALL)) {
        snprintf(err, sizeof err, "stored submit flags 0x%x hold options this master does not know",
                 (unsigned)sj->flags);
        state = PROTO_JOB_FAILED;
        message = err;
        log_warn("job %llu: %s", (unsigned long long)sj->id, err);
    }
    /* A stored frame list that is not one of the job's frames: the file was edited. */
    char list[ARGS_MAX_FRAME_LIST + 1], why[256];
    int lf, ll;
    int list_ok = sj->frames[0] &&
                  !args_parse_frame_list(sj->frames, &lf, &ll, list, sizeof list, why, sizeof why) &&
                  lf >= sj->first && ll <= sj->last;
    if (!ended && sj->frames[0] && !list_ok) {
        snprintf(err, sizeof err, "stored frame list '%.200s' is not one of frames %d-%d",
                 sj->frames, sj->first, sj->last);
        state = PROTO_JOB_FAILED;
        message = err;
        log_warn("job %llu: %s", (unsigned long long)sj->id, err);
    }
    if (sched_restore(c->m->sched, sj->id, &sc, sj->first, sj->last, sj->output, sj->priority,
                      (sched_job_state_t)state, message, written, nwritten, c->now,
                      c->m->err, sizeof c->m->err)) {
        mesh_set_free(&meshes);
        return -1;
    }
    /* The stored times are UNIX seconds; the scheduler keeps its own clock. A time that falls
     * before this clock's zero (a job from before a reboot) stays "not known". */
    sched_job_t *j = sched_job_get(c->m->sched, sj->id);
    if (j && state != PROTO_JOB_FAILED) sched_job_take_meshes(j, &meshes);
    mesh_set_free(&meshes);
    if (j) j->flags = sj->flags & PROTO_SUBMIT_ALL;
    if (j) j->resume_probe = !ended;
    if (j) j->last_error = sj->last_error;
    /* Its frame list before anything runs (checked above). One narrower than the range (a
     * requeue of an ended job narrowed it) may be a plain range, whose canonical text is "":
     * its stored text says which frames. */
    if (j && list_ok) sched_job_set_frames(c->m->sched, sj->id, list[0] ? list : sj->frames);
    if (j && !ended && sj->paused) sched_pause(c->m->sched, sj->id, 1);
    if (j) {
        /* Its --after jobs are above in the file, so known by now (or forgotten: ended); an
         * ended job keeps them too, for status. */
        uint64_t after[SCHED_MAX_AFTER];
        size_t nafter = 0;
        for (const char *p = sj->after; *p && nafter < SCHED_MAX_AFTER;) {
            char *end;
            unsigned long long v = strtoull(p, &end, 10);
            if (end == p) break;
            after[nafter++] = v;
            p = *end == ',' ? end + 1 : end;
        }
        if (nafter) sched_set_after(c->m->sched, sj->id, after, nafter);
    }
    if (ended && !sj->hook_ran) {
        if (c->nhooks == c->caphooks) {
            c->caphooks = c->caphooks ? 2 * c->caphooks : 8;
            c->hooks = xrealloc(c->hooks, c->caphooks * sizeof *c->hooks);
        }
        c->hooks[c->nhooks++] = sj->id;
    }
    const double *from[3] = {&sj->submitted, &sj->started, &sj->ended};
    double *to[3] = {j ? &j->t_submit : NULL, j ? &j->t_start : NULL, j ? &j->t_end : NULL};
    for (int i = 0; i < 3 && j; i++)
        if (*from[i] > 0 && *from[i] - c->m->to_unix > 0) *to[i] = *from[i] - c->m->to_unix;
    if (j) {
        /* Its pauses: the ended ones, and the one it is in, which went on while no master ran
         * (from this clock's zero for a pause from before a reboot). */
        j->paused_s = sj->paused_total;
        if (j->paused && sj->paused_since > 0)
            j->t_paused = sj->paused_since - c->m->to_unix > 0 ? sj->paused_since - c->m->to_unix
                                                                : 1e-9;
        else if (j->paused)
            j->t_paused = c->now;   /* a file from before v7 does not say since when */
        /* A started job queued again waits from now until it runs (the ETA leaves that out;
         * how long it waited before, the state file does not say). */
        if (!j->paused && j->t_start > 0 && j->state == SCHED_JOB_QUEUED) j->t_waiting = c->now;
    }
    /* What a crash of the writer left beside this job's frames goes before any is written. */
    if (!ended && staletmp_clean(sj->output, sj->first, sj->last, c->m->out_root, err, sizeof err) < 0)
        log_warn("job %llu: %s", (unsigned long long)sj->id, err);
    c->jobs++;
    c->queued += state == PROTO_JOB_QUEUED;
    if (state == PROTO_JOB_RUNNING && c->nrunning < SCHED_MAX_RUNNING) c->running[c->nrunning++] = sj->id;
    return 0;
}

/* Loads the state file into the scheduler and reconciles it: the job that was running is
 * running again from its first unwritten frame. Returns 0, or -1 (logged). */
static int s_restore(s_master *m, const char *path)
{
    s_restore_ctx c = {m, clock_now(), 0, 0, {0}, 0, NULL, 0, 0};
    uint64_t next;
    if (store_begin(m->store, m->err, sizeof m->err) ||
        store_settle_pending(m->store, s_settle_one, NULL, store_wall_now(), m->err,
                             sizeof m->err) < 0 ||
        store_commit(m->store, m->err, sizeof m->err)) {
        log_error("%s", m->err);
        return -1;
    }
    if (store_load(m->store, s_restore_job, &c, m->err, sizeof m->err) ||
        store_next_id(m->store, &next, m->err, sizeof m->err)) {
        log_error("%s", m->err);
        free(c.hooks);
        return -1;
    }
    sched_set_next_id(m->sched, next);
    /* Jobs that ended without their --on-job-end (the master died between the two): now. */
    for (size_t i = 0; i < c.nhooks; i++) {
        const sched_job_t *j = sched_job_get(m->sched, c.hooks[i]);
        if (j && m->hook) log_info("job %llu ended while its --on-job-end had not run: running it",
                                   (unsigned long long)j->id);
        if ((!j || !m->hook || hook_run(m->hook, j->id, (int)j->state, j->message) == 0) &&
            store_job_hook_ran(m->store, c.hooks[i], m->err, sizeof m->err))
            log_error("%s", m->err);
    }
    free(c.hooks);
    /* Jobs the restore ended (every frame written, or a scene that no longer loads). */
    s_persist(m);
    sched_job_t *const *run;
    size_t nrun = sched_running(m->sched, c.now, &run);
    for (size_t k = 0; k < nrun; k++) {
        sched_job_t *j = run[k];
        int was = 0;
        for (size_t i = 0; i < c.nrunning; i++) was |= c.running[i] == j->id;
        if (!was) continue;
        char text[128];
        snprintf(text, sizeof text, "at frame %d, %u of %d frames already written", j->next_frame,
                 j->frames_done, (int)j->nframes);
        log_info("job %llu resumed %s", (unsigned long long)j->id, text);
        if (store_event_add(m->store, j->id, store_wall_now(), "resumed", text, m->err, sizeof m->err))
            log_error("%s", m->err);
    }
    s_persist(m);
    log_info("state %s: %zu job(s), %zu queued, %zu running, next job id %llu", path, c.jobs,
             c.queued, nrun, (unsigned long long)sched_next_id(m->sched));
    return 0;
}

int main(int argc, char **argv)
{
    log_set_program("stf-master");
    log_set_timestamps(1);
    const char *bind_ep = TRANSPORT_DEFAULT_ENDPOINT;
    long tile = SCHED_DEFAULT_TILE, hb_ms = PROTO_HEARTBEAT_MS;
    int tile_given = 0;
    long task_timeout = SCHED_DEFAULT_TASK_TIMEOUT;
    long keep_jobs = SCHED_KEEP_FINISHED;
    const char *curve_key = NULL, *curve_allow = NULL, *http_bind = NULL, *http_token = NULL;
    const char *state_path = "stf-master.db", *out_root = ".", *on_job_end = NULL;
    pathmap_t pmap;
    pathmap_init(&pmap);
    char m_err[512];
    static const char *const value_opts[] = {"--bind", "--tile", "--heartbeat-ms", "--task-timeout",
        "--curve-key", "--curve-allow", "--state", "--out-root", "--http", "--http-token",
        "--keep-jobs", "--on-job-end", "--path-map"};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        int has = i + 1 < argc;
        long *num = NULL, lo = 0, hi = 0;  /* a whole-number option: where, and its range */
        if (!strcmp(a, "--help") || !strcmp(a, "-h")) {
            fputs(s_usage, stdout);
            return STF_EXIT_OK;
        } else if (!strcmp(a, "--verbose") || !strcmp(a, "-v")) {
            log_set_verbose(1);
        } else if (!strcmp(a, "--bind") && has) {
            bind_ep = argv[++i];
        } else if (!strcmp(a, "--tile") && has) {
            num = &tile, lo = 1, hi = PROTO_MAX_TILE_EDGE;
            tile_given = 1;
        } else if (!strcmp(a, "--heartbeat-ms") && has) {
            num = &hb_ms, lo = PROTO_MIN_HEARTBEAT_MS, hi = PROTO_MAX_HEARTBEAT_MS;
        } else if (!strcmp(a, "--task-timeout") && has) {
            num = &task_timeout, lo = 1, hi = 86400 * 7;
        } else if (!strcmp(a, "--curve-key") && has) {
            curve_key = argv[++i];
        } else if (!strcmp(a, "--curve-allow") && has) {
            curve_allow = argv[++i];
        } else if (!strcmp(a, "--state") && has) {
            state_path = argv[++i];
        } else if (!strcmp(a, "--out-root") && has) {
            out_root = argv[++i];
        } else if (!strcmp(a, "--http") && has) {
            http_bind = argv[++i];
        } else if (!strcmp(a, "--http-token") && has) {
            http_token = argv[++i];
        } else if (!strcmp(a, "--keep-jobs") && has) {
            num = &keep_jobs, lo = 1, hi = SCHED_MAX_KEEP_FINISHED;
        } else if (!strcmp(a, "--on-job-end") && has) {
            on_job_end = argv[++i];
        } else if (!strcmp(a, "--path-map") && has) {
            if (pathmap_add(&pmap, argv[++i], m_err, sizeof m_err)) {
                log_error("%s (see stf-master --help)", m_err);
                pathmap_free(&pmap);
                return STF_EXIT_USAGE;
            }
        } else {
            for (size_t k = 0; k < sizeof value_opts / sizeof value_opts[0]; k++)
                if (!strcmp(a, value_opts[k])) {
                    log_error("%s needs a value (see stf-master --help)", a);
                    return STF_EXIT_USAGE;
                }
            char uerr[256];
            static const char *const known[] = {"--verbose", "--help", NULL};
            const char *all[sizeof value_opts / sizeof value_opts[0] + 3];
            size_t n = 0;
            for (size_t k = 0; k < sizeof value_opts / sizeof value_opts[0]; k++) all[n++] = value_opts[k];
            for (size_t k = 0; known[k]; k++) all[n++] = known[k];
            all[n] = NULL;
            args_unknown_option(a, all, uerr, sizeof uerr);
            log_error("%s (see stf-master --help)", uerr);
            return STF_EXIT_USAGE;
        }
        char nerr[256];
        if (num && args_option_int(a, argv[++i], lo, hi, num, nerr, sizeof nerr)) {
            log_error("%s (see stf-master --help)", nerr);
            return STF_EXIT_USAGE;
        }
    }
    if (!curve_key != !curve_allow) {
        log_error("--curve-key and --curve-allow go together (see stf-master --help)");
        return STF_EXIT_USAGE;
    }
    if (http_token && !http_bind) {
        log_error("--http-token needs --http (see stf-master --help)");
        return STF_EXIT_USAGE;
    }
    if (endpoint_check(bind_ep, 1, m_err, sizeof m_err)) {
        log_error("--bind: %s", m_err);
        return STF_EXIT_USAGE;
    }

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = s_on_signal;
    sigemptyset(&sa.sa_mask);
    if (sigaction(SIGINT, &sa, NULL) || sigaction(SIGTERM, &sa, NULL) || signal(SIGPIPE, SIG_IGN) == SIG_ERR) {
        log_error("sigaction: %s", strerror(errno));
        return STF_EXIT_FAIL;
    }

    s_master m;
    memset(&m, 0, sizeof m);
    m.t_up = clock_now();
    m.hb_interval = (double)hb_ms / 1000.0;
    struct timespec wall;
    clock_gettime(CLOCK_REALTIME, &wall);
    m.to_unix = (double)wall.tv_sec + 1e-9 * (double)wall.tv_nsec - clock_now();
    if (!(m.out_root = outroot_resolve(out_root, m.err, sizeof m.err)) ||
        (m.out_root_fd = outroot_open(m.out_root, m.err, sizeof m.err)) < 0) {
        log_error("%s", m.err);
        free(m.out_root);
        return STF_EXIT_USAGE;
    }
    proto_buf_init(&m.out);
    int rc = STF_EXIT_FAIL;
    void *ctx = zmq_ctx_new();
    if (!ctx) {
        log_error("zmq_ctx_new: %s", zmq_strerror(zmq_errno()));
        return STF_EXIT_FAIL;
    }
    /* First, so that a bad --http or token file is a usage error before anything listens. */
    if (http_bind) {
        int bad_usage;
        if (!(m.http = http_start(http_bind, http_token, &bad_usage, m.err, sizeof m.err))) {
            log_error("%s", m.err);
            rc = bad_usage ? STF_EXIT_USAGE : STF_EXIT_FAIL;
            goto out;
        }
        log_info("dashboard on http://%s/", http_address(m.http));
    }
    transport_opts_t to;
    transport_opts_init(&to);
    /* Without CURVE anyone may connect: take no more than a message can be. */
    to.max_msg = proto_max_to_master((uint32_t)(tile * tile));
    auth_keys_t keys;
    if (curve_key) {
        /* The ZAP handler must be up before the CURVE socket accepts anyone. */
        int bad_file = 1;
        if (auth_read_keys(curve_key, 1, &keys, m.err, sizeof m.err) ||
            !(m.zap = auth_zap_start(ctx, curve_allow, &bad_file, m.err, sizeof m.err))) {
            log_error("%s", m.err);
            rc = bad_file ? STF_EXIT_USAGE : STF_EXIT_FAIL;
            goto out;
        }
        to.curve_secret = keys.secret_key;
        log_info("CURVE on: %zu client key(s) allowed", auth_zap_count(m.zap));
    }
    m.pmap = pmap;
    if (on_job_end) m.hook = hook_new(on_job_end);
    m.sched = sched_new((int)tile, (double)task_timeout);
    /* Without --tile, a frame's tiles shrink on a farm of many workers (sched_set_auto_tile). */
    sched_set_auto_tile(m.sched, !tile_given);
    sched_set_keep_finished(m.sched, (size_t)keep_jobs);
    /* A master that could not write a frame takes no job. */
    if (image_check(m.err, sizeof m.err)) {
        log_error("%s", m.err);
        goto out;
    }
    /* The state before the socket: a master that cannot have its file binds nothing. */
    if (!(m.store = store_open(state_path, m.err, sizeof m.err))) {
        log_error("%s", m.err);
        goto out;
    }
    int found = store_found_version(m.store);
    if (found > 0 && found < STORE_SCHEMA_VERSION)
        log_info("state %s: schema upgraded from version %d to %d", state_path, found,
                 STORE_SCHEMA_VERSION);
    if (s_restore(&m, state_path)) goto out;
    m.sock = transport_router_bind(ctx, bind_ep, &to, m.err, sizeof m.err);
    if (!m.sock) {
        log_error("%s", m.err);
        goto out;
    }
    /* Only for the log: a master without it still serves, it just cannot say who failed. */
    if (!(m.mon = transport_monitor_open(ctx, m.sock, m.err, sizeof m.err)))
        log_warn("%s: failed handshakes will not be logged", m.err);
    for (int i = 0; i < SCHED_MAX_RUNNING; i++)
        if (!(m.feeds[i].prod = producer_new(m.err, sizeof m.err))) {
            log_error("%s", m.err);
            goto out;
        }
    sched_listener_t listener = {s_on_event, &m};
    sched_set_listener(m.sched, &listener);
    log_info("listening on %s (tile %ld, heartbeat %ld ms); frames are written only under %s",
             bind_ep, tile, hb_ms, m.out_root);
    if (!(m.writer = writer_new(m.err, sizeof m.err))) {
        log_error("%s", m.err);
        goto out;
    }
    image_preload();                    /* OpenImageIO loads while the first frame renders */
    rc = s_run(&m, 4096);
    s_take_written(&m, 1);              /* the frames in writing are written and recorded */
    image_preload_wait();
    if (rc == STF_EXIT_OK) log_info("stopping on signal; the state is in %s", state_path);
out:
    writer_free(m.writer);
    http_stop(m.http);
    hook_free(m.hook);
    pathmap_free(&m.pmap);
    store_close(&m.store);
    free(m.out_root);
    close(m.out_root_fd);
    for (int i = 0; i < SCHED_MAX_RUNNING; i++) producer_free(m.feeds[i].prod);
    sched_free(m.sched);
    free(m.retry);
    proto_buf_free(&m.out);
    free(m.unsaved);
    free(m.hooked);
    transport_monitor_close(m.sock, &m.mon);
    transport_close(&m.sock);
    auth_zap_stop(m.zap);
    if (zmq_ctx_term(ctx)) log_warn("zmq_ctx_term: %s", zmq_strerror(zmq_errno()));
    return rc;
}
