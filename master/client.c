/* client.c: bin/stf's farm client commands (submit, status, wait, cancel, workers, logs): one DEALER
 * per invocation, one bounded request/reply at a time, key=value or JSON on stdout. */
#include "master/client.h"
#include "master/anim.h"
#include "common/args.h"
#include "common/auth.h"
#include "common/clock.h"
#include "common/endpoint.h"
#include "master/cli.h"
#include "master/json.h"
#include "common/log.h"
#include "protocol/proto.h"
#include "common/scene.h"
#include "common/transport.h"
#include "common/xalloc.h"
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <time.h>
#include <unistd.h>
#include <zmq.h>

#define S_DEFAULT_MASTER TRANSPORT_DEFAULT_ENDPOINT
#define S_DEFAULT_TIMEOUT 10.0
#define S_POLL_SECONDS 0.25
#define S_POLL_MIN_SECONDS 0.02   /* a wait's poll as the job's ETA nears zero */
#define S_OUTAGE_SECONDS 60.0   /* wait without a total timeout: the master may be silent this long */
#define S_MAX_TIMEOUT (365.0 * 86400.0)
#define S_CHECK_PROBE_SECONDS 2.0   /* submit --check: how long a master may take to answer */

static const char s_common_help[] =
    "common options:\n"
    "  --master EP      master endpoint (default: $STF_MASTER, then " S_DEFAULT_MASTER ")\n"
    "  --json           print JSON instead of key=value lines; an error is then also one\n"
    "                   object on stdout, {\"error\":MESSAGE,\"exit\":N}, besides stderr\n"
    "  --curve-key FILE    CURVE: this client's key pair (stf keygen FILE; default\n"
    "                      $STF_CURVE_KEY), listed in the master's --curve-allow\n"
    "  --curve-server FILE the master's public key file (default $STF_CURVE_SERVER)\n"
    "  --help           this text\n";

static const char s_exit_help[] =
    "exit codes:\n"
    "  0  success\n"
    "  1  runtime failure (transport error, bad reply, job not cancellable), or refused by a\n"
    "     CURVE master (\"authentication failed: ...\" says what to check)\n"
    "  2  bad command line, bad scene or an output that cannot be written, found here\n"
    "     (submit --check; nothing was sent) or by the master (no job was made)\n"
    "  3  the job failed (wait, submit --wait; submit, submit --check: --after a job that\n"
    "     already failed or was cancelled)\n"
    "  4  the job was cancelled (wait, submit --wait)\n"
    "  5  no reply from the master within the timeout\n"
    "  6  unknown job id (\"unknown job ID\")\n"
    "  7  wait --timeout ran out while the job was still running (the master answered)\n";

static const char s_submit_help[] =
    "usage: stf submit [SCENE.ini] [options]\n"
    "\n"
    "Builds the scene here (defaults, then SCENE.ini, then every --set), checks it and queues\n"
    "it on the master as a job. Prints job=ID (JSON: {\"job\":ID}). A scene error is reported\n"
    "as FILE:LINE: message and nothing is sent.\n"
    "\n"
    "options:\n"
    "  --frames LIST    frames: A-B, N, A-BxS (every S-th: 1-48x4) or a comma-separated list\n"
    "                   of those (1,5,9), sent to the master as the job's frame list; default\n"
    "                   anim.first-anim.last of the scene\n"
    "  --out PATTERN    output path with a printf frame number (default out/frame_%04d.exr);\n"
    "                   a relative path is resolved against this working directory\n"
    "  --set KEY=VALUE  override a scene key (section.key), repeatable; wins over the file\n"
    "  --target-error E  adaptive sampling to the frame RMSE E: --set render.target_error=E\n"
    "  --priority N     higher runs first, FIFO within a priority (default 0)\n"
    "  --after JOB[,JOB...]  start only once every one of those jobs ended done; if one fails\n"
    "                   or is cancelled, this job fails, its message naming that job\n"
    "  --wait           then poll the job (every 0.25 s, down to 20 ms as its ETA nears 0)\n"
    "                   until it ends and print state=STATE\n"
    "                   (and message=... if it failed), through a restart of the master, as\n"
    "                   stf wait does; with --json one document at the end,\n"
    "                   {\"job\":ID,\"state\":STATE,\"message\":...,\"exit\":N}; when stderr is a\n"
    "                   terminal, a progress line there (frames done/total, tiles per second,\n"
    "                   ETA) is redrawn in place meanwhile\n"
    "  --skip-existing  the master leaves out each frame whose file exists and was written for\n"
    "                   this scene (stf:scene, stf:spp and stf:scene_hash in its metadata)\n"
    "  --check          check everything that can be checked here (scene, frames, output\n"
    "                   pattern, endpoint, key files, and, as stf render does, that the first\n"
    "                   frame's file can be written from this machine, creating nothing),\n"
    "                   then, if the master answers within 2 s (or --timeout S), have it\n"
    "                   make its own: the output under its --out-root and writable from\n"
    "                   there, and with gas.source = files every frame's particle file; no\n"
    "                   job is made. Prints what would be sent and master_check=ok (or none:\n"
    "                   no master answered, said on stderr); exit 0 or the exit code the\n"
    "                   submit would have\n"
    "  --timeout S      seconds to wait for each reply (default 10)\n";

static const char s_status_help[] =
    "usage: stf status [JOB] [options]\n"
    "\n"
    "Without JOB, prints one line a job under a header: ID STATE (paused for a job stf pause\n"
    "holds; --state queued lists it) PRI FRAMES DONE (frames done/total) ETA ELAPSED\n"
    "(H:MM:SS, or - ; ETA \"no workers\" while none is connected, - while paused) SCENE\n"
    "SUBMITTED (UTC) MESSAGE. With JOB or --long, each job as key=value lines, a blank\n"
    "line between jobs:\n"
    "  id state(queued|running|done|failed|cancelled) scene (its name) frames (A-B)\n"
    "  frames_done frames_total frame tiles_done tiles_total (of the current frame)\n"
    "  tiles_inflight (of the frames in flight) workers eta (seconds, unknown, or\n"
    "  \"no workers\" for a running job while no worker is connected)\n"
    "  submitted started ended (UTC, ISO 8601; empty until then) elapsed (wall seconds from\n"
    "  start to end, or to now; empty if not started) error (stf:error, the estimated RMSE,\n"
    "  of the latest frame written; empty until then) priority paused (yes|no: stf pause)\n"
    "  paused_seconds (the part of elapsed it was paused; the ETA is from the rest, less\n"
    "  the time it sat queued after it had started: pre-empted, requeued, or resumed while\n"
    "  better jobs held every place) after\n"
    "  (the jobs its submit --after named, comma-separated) output message (also \"waiting\n"
    "  for job N\" for one submitted --after N)\n"
    "Control characters in values are printed as spaces, so each key is one line. With no\n"
    "job to list it says so on stderr (exit 0). --json prints an object for JOB, else an\n"
    "array (eta, started, ended, elapsed and error null when unknown; no_workers true when the ETA\n"
    "is missing for want of a worker; paused_seconds a number, after an array of ids).\n"
    "\n"
    "options:\n"
    "  --state STATE    list only jobs in STATE: queued, running, done, failed, cancelled,\n"
    "                   or ended (done, failed or cancelled)\n"
    "  --last N         list only the N most recent (highest id) of those, in id order\n"
    "  --long           every job as key=value lines, as for one JOB\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

static const char s_wait_help[] =
    "usage: stf wait JOB [options]\n"
    "\n"
    "Polls JOB every 0.25 s (down to 20 ms as its ETA nears 0) until it ends, then prints\n"
    "state=STATE (and message=... if it failed); --json prints\n"
    "{\"job\":ID,\"state\":STATE,\"message\":...,\"exit\":N}. Meanwhile,\n"
    "when stderr is a terminal, one progress line there is redrawn in place: frames done/total,\n"
    "the current frame's tiles, tiles per second and ETA (the current frame left out on a\n"
    "terminal too narrow for it; no carriage returns when stderr is not a terminal).\n"
    "\n"
    "options:\n"
    "  --timeout S      give up after S seconds in total: exit 7 while the job still runs\n"
    "                   (exit 5 if the master was silent at the end); default: wait as long\n"
    "                   as the job runs, each poll waiting at most 10 s for its reply\n"
    "A master that stops answering (it is restarting on its state file) is asked again until\n"
    "the --timeout ends, or, without one, until it has been silent for 60 s (then exit 5).\n";

static const char s_cancel_help[] =
    "usage: stf cancel JOB [options]\n"
    "\n"
    "Cancels a queued or running job and prints state=cancelled. A job that already ended\n"
    "cannot be cancelled: exit 1, \"cannot cancel job N: job already cancelled\" (or done,\n"
    "or failed).\n"
    "\n"
    "options:\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

static const char s_logs_help[] =
    "usage: stf logs JOB [--follow] [options]\n"
    "\n"
    "Prints what happened to JOB, one event a line with its UTC time, as the master's state keeps\n"
    "them:\n"
    "  TIME submitted frames A-B -> OUTPUT\n"
    "  TIME started | resumed ...\n"
    "  TIME frame N written in S s -> PATH   (S: from its first tile out to its write)\n"
    "  TIME tile_failed frame N tile T on WORKER: ERROR\n"
    "  TIME write_failed frame N: ERROR; attempt K of 4 in S s\n"
    "  TIME worker_lost WORKER: WHY; K tile(s) requeued\n"
    "  TIME frame_pass frame N: error E above its target T: pass P plans for T2\n"
    "  TIME cancelled | done | failed MESSAGE\n"
    "--json prints an array of {\"seq\",\"time\",\"unix_time\",\"event\",\"text\"} objects (with\n"
    "--follow: one object a line). The events go with the job: kept while status knows it.\n"
    "\n"
    "options:\n"
    "  --follow         keep printing new events every 0.5 s until the job ends, through a\n"
    "                   restart of the master, as stf wait does (exit 5 once it has been\n"
    "                   silent for 60 s)\n"
    "  --timeout S      seconds to wait for each reply (default 10)\n";

static const char s_workers_help[] =
    "usage: stf workers [options]\n"
    "\n"
    "Prints each worker the master knows as key=value lines, a blank line between workers:\n"
    "  name pid cores (the CPUs it may run on) threads (its render threads; its credit scales\n"
    "  with them) state(idle|busy|lost) tiles_done tiles_inflight last_seen (seconds ago)\n"
    "  failures host load (1, 5 and 15 minute load averages) mem_free_mb (MemAvailable)\n"
    "  mem_total_mb, the last three from the LOAD it sends every heartbeat interval\n"
    "Connected workers come first, then the latest 32 the master gave up on (silent past the\n"
    "heartbeat liveness, a failed send, or a message it could not decode), as state=lost until\n"
    "a worker of that name joins again. A worker that left (SIGINT/SIGTERM) is not listed.\n"
    "--json prints an array of objects.\n"
    "\n"
    "options:\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

/* The options of every command, for "did you mean": the common ones, then each command's. */
#define S_COMMON_OPTS "--master", "--json", "--curve-key", "--curve-server", "--timeout", "--help"
static const char *const s_submit_opts[] = {S_COMMON_OPTS, "--frames", "--set", "--out",
    "--priority", "--wait", "--check", "--skip-existing", NULL};
static const char *const s_status_opts[] = {S_COMMON_OPTS, "--state", "--last", "--long", NULL};
static const char *const s_logs_opts[] = {S_COMMON_OPTS, "--follow", NULL};
static const char *const s_other_opts[] = {S_COMMON_OPTS, NULL};

/* Options every client command takes. */
typedef struct {
    const char *master;
    int master_from_env;    /* master came from $STF_MASTER, not --master */
    const char *curve_key, *curve_server;   /* key files; CURVE when both are set */
    double timeout;      /* seconds; per request, or in total for wait */
    int timeout_set;
    int json;
    int help;
    uint64_t job;        /* positional JOB; 0 = none */
    int state;           /* status --state: a PROTO_JOB_* state, S_STATE_ENDED, or -1 = all */
    long last;           /* status --last N; 0 = all */
    int long_form;       /* status --long */
} s_opts;

#define S_STATE_ENDED PROTO_JOB_END

/* One command's run: what it reports to the main (client_run's res and err) and how the main
 * numbers outcomes, for the "exit" field of a JSON end document. */
typedef struct {
    client_result_t *res;
    client_exit_fn_t exit_code;
    char *err;
    size_t errlen;
} s_run;

/* One DEALER connection to the master for the whole command. */
typedef struct {
    void *ctx, *sock;
    void *mon;              /* the DEALER's monitor: a failed CURVE handshake shows there only */
    auth_watch_t watch;
    const char *ep;
} s_conn;

static void s_opts_init(s_opts *o)
{
    memset(o, 0, sizeof *o);
    const char *env = getenv("STF_MASTER");
    o->master = env && *env ? env : S_DEFAULT_MASTER;
    o->master_from_env = env && *env;
    env = getenv("STF_CURVE_KEY");
    o->curve_key = env && *env ? env : NULL;
    env = getenv("STF_CURVE_SERVER");
    o->curve_server = env && *env ? env : NULL;
    o->timeout = S_DEFAULT_TIMEOUT;
    o->state = -1;
}

/* Consumes argv[*i] if it is a common option or (when want_job) the positional JOB.
 * Returns 1 if consumed, 0 if not ours, -1 on an error (message in err). */
static int s_common_arg(s_opts *o, int want_job, int argc, char **argv, int *i, char *err,
                        size_t errlen)
{
    const char *a = argv[*i];
    if (strcmp(a, "--help") == 0 || strcmp(a, "-h") == 0) {
        o->help = 1;
        return 1;
    }
    if (strcmp(a, "--json") == 0) {
        o->json = 1;
        return 1;
    }
    if (strcmp(a, "--curve-key") == 0 || strcmp(a, "--curve-server") == 0) {
        if (*i + 1 >= argc) {
            snprintf(err, errlen, "%s needs a value", a);
            return -1;
        }
        if (strcmp(a, "--curve-key") == 0) o->curve_key = argv[++*i];
        else o->curve_server = argv[++*i];
        return 1;
    }
    if (strcmp(a, "--master") == 0 || strcmp(a, "--timeout") == 0) {
        if (*i + 1 >= argc) {
            snprintf(err, errlen, "%s needs a value", a);
            return -1;
        }
        const char *v = argv[++*i];
        if (a[2] == 'm') {
            if (!*v) {
                snprintf(err, errlen, "--master: empty endpoint");
                return -1;
            }
            o->master = v;
            o->master_from_env = 0;
            return 1;
        }
        char *end;
        errno = 0;
        double t = strtod(v, &end);
        if (errno || end == v || *end || !(t > 0) || t > S_MAX_TIMEOUT) {
            snprintf(err, errlen, "--timeout %s: expected seconds > 0", v);
            return -1;
        }
        o->timeout = t;
        o->timeout_set = 1;
        return 1;
    }
    if (want_job && a[0] != '-') {
        long id;
        if (o->job) {
            snprintf(err, errlen, "unexpected argument '%s' (one JOB only)", a);
            return -1;
        }
        if (args_parse_int(a, 1, LONG_MAX, &id)) {
            snprintf(err, errlen, "job id '%s': expected a positive integer", a);
            return -1;
        }
        o->job = (uint64_t)id;
        return 1;
    }
    return 0;
}

/* Ends a command: why in the result, the message formatted into its err. Returns -1. */
static int s_fail(s_run *r, client_outcome_t why, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
static int s_fail(s_run *r, client_outcome_t why, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(r->err, r->errlen, fmt, ap);
    va_end(ap);
    r->res->outcome = why;
    return -1;
}

/* A bad command line: the message msg (which may be r->err) and where to read more. */
static int s_usage_error(s_run *r, const char *cmd, const char *msg)
{
    char copy[1024];
    snprintf(copy, sizeof copy, "%s", msg);
    return s_fail(r, CLIENT_BAD_REQUEST, "%s: %s (see stf %s --help)", cmd, copy, cmd);
}

static void s_print_help(const char *text)
{
    fputs(text, stdout);
    fputc('\n', stdout);
    fputs(s_common_help, stdout);
    fputc('\n', stdout);
    fputs(s_exit_help, stdout);
}

/* ---- transport ---- */

static void s_conn_close(s_conn *c)
{
    transport_monitor_close(c->sock, &c->mon);
    transport_close(&c->sock);
    if (c->ctx) {
        while (zmq_ctx_term(c->ctx) && zmq_errno() == EINTR) {}
        c->ctx = NULL;
    }
}

/* The checks made before connecting: the endpoint, and the key files (read into mine and
 * server when not NULL). All refuse the command line. Returns 0 or -1 with a message. */
static int s_conn_check(const s_opts *so, auth_keys_t *mine, auth_keys_t *server, char *err,
                        size_t errlen)
{
    char why[512];
    auth_keys_t m, sv;
    /* A name that does not exist would only be "no reply" after the timeout (a resolver that
     * cannot answer now is left to that). */
    if (endpoint_check(so->master, 0, why, sizeof why) ||
        endpoint_resolve(so->master, why, sizeof why) < 0) {
        snprintf(err, errlen, "%s: %s", so->master_from_env ? "$STF_MASTER" : "--master", why);
        return -1;
    }
    if (!so->curve_key != !so->curve_server) {
        snprintf(err, errlen, "--curve-key and --curve-server go together (or $STF_CURVE_KEY and "
                              "$STF_CURVE_SERVER)");
        return -1;
    }
    if (so->curve_key && (auth_read_keys(so->curve_key, 1, mine ? mine : &m, err, errlen) ||
                          auth_read_keys(so->curve_server, 0, server ? server : &sv, err, errlen)))
        return -1;
    return 0;
}

/* Connects a DEALER to o's master, with CURVE when o names both key files. LINGER 0: a client
 * that gives up must not hang on exit waiting to deliver a request nobody reads. Returns 0, or
 * -1 with a message and *why CLIENT_BAD_REQUEST (a malformed endpoint, bad key files) or
 * CLIENT_FAILED. */
static int s_conn_open(s_conn *c, const s_opts *so, client_outcome_t *why, char *err,
                       size_t errlen)
{
    char terr[512];
    const char *ep = so->master;
    memset(c, 0, sizeof *c);
    c->ep = ep;
    auth_keys_t mine, server;
    if (s_conn_check(so, &mine, &server, err, errlen)) {
        *why = CLIENT_BAD_REQUEST;
        return -1;
    }
    if (!(c->ctx = zmq_ctx_new())) {
        snprintf(err, errlen, "zmq_ctx_new: %s", zmq_strerror(zmq_errno()));
        *why = CLIENT_FAILED;
        return -1;
    }
    transport_opts_t o;
    transport_opts_init(&o);
    o.linger_ms = 0;
    o.max_msg = PROTO_MAX_MSG;
    o.monitor = &c->mon;
    c->watch.curve = so->curve_key != NULL;
    if (so->curve_key) {
        o.curve_server_public = server.public_key;
        o.curve_public = mine.public_key;
        o.curve_secret = mine.secret_key;
    }
    if (!(c->sock = transport_dealer_connect(c->ctx, ep, &o, terr, sizeof terr))) {
        /* zmq_errno() is still zmq_connect's: transport_close does not touch it on success. */
        int e = zmq_errno();
        snprintf(err, errlen, "--master %s: %s", ep, terr);
        s_conn_close(c);
        *why = e == EINVAL || e == EPROTONOSUPPORT || e == ENOCOMPATPROTO ? CLIENT_BAD_REQUEST
                                                                          : CLIENT_FAILED;
        return -1;
    }
    return 0;
}

/* Sends req and waits at most timeout seconds for one single-frame reply, copied into *reply
 * (replaced). Returns 0, or -1 with a message and *why CLIENT_NO_REPLY or CLIENT_FAILED. */
static int s_request(s_conn *c, const proto_buf_t *req, double timeout, proto_buf_t *reply,
                     client_outcome_t *why, char *err, size_t errlen)
{
    char terr[512];
    /* DONTWAIT: a full queue to an absent master is the same as no answer. */
    int r = transport_send(c->sock, req->data, req->len, ZMQ_DONTWAIT, terr, sizeof terr);
    if (r == TRANSPORT_EAGAIN) goto unreachable;
    if (r) {
        snprintf(err, errlen, "send to %s: %s", c->ep, terr);
        goto failed;
    }
    double deadline = clock_now() + timeout;
    for (;;) {
        double left = deadline - clock_now();
        if (left <= 0) goto unreachable;
        zmq_pollitem_t it[2] = {{c->sock, 0, ZMQ_POLLIN, 0}, {c->mon, 0, ZMQ_POLLIN, 0}};
        int n = transport_poll(it, c->mon ? 2 : 1, (long)ceil(left * 1000.0), err, errlen);
        if (n < 0) goto failed;
        transport_event_t ev;
        char merr[256];
        int mr = 0;
        while (c->mon && (it[1].revents & ZMQ_POLLIN) &&
               (mr = transport_monitor_read(c->mon, &ev, merr, sizeof merr)) == 1)
            if (auth_watch_event(&c->watch, ev.event, ev.value, err, errlen)) goto failed;
        if (mr < 0) log_warn("%s", merr);
        if (n > 0 && (it[0].revents & ZMQ_POLLIN)) break;
    }
    zmq_msg_t msg;
    transport_msg_init(&msg);
    r = transport_recv(c->sock, &msg, ZMQ_DONTWAIT, terr, sizeof terr);
    if (r) {
        snprintf(err, errlen, "bad reply from %s: %s", c->ep,
                 r == TRANSPORT_EAGAIN ? "nothing to read after POLLIN" : terr);
    } else {
        size_t len = zmq_msg_size(&msg);
        proto_buf_free(reply);
        reply->data = xmalloc(len ? len : 1);
        memcpy(reply->data, zmq_msg_data(&msg), len);
        reply->len = reply->cap = len;
    }
    transport_msg_close(&msg);
    if (!r) return 0;
failed:
    *why = CLIENT_FAILED;
    return -1;
unreachable:
    snprintf(err, errlen, "no reply from %s within %.3gs", c->ep, timeout);
    *why = CLIENT_NO_REPLY;
    return -1;
}

/* A copy of a master-supplied message with control characters as spaces, so that a log
 * line stays one line. */
static char *s_flat(const char *text)
{
    char *out = xstrdup(text);
    for (unsigned char *p = (unsigned char *)out; *p; p++)
        if (*p < 0x20 || *p == 0x7f) *p = ' ';
    return out;
}

/* key=value with control characters as spaces: one key per line whatever the master sent. */
static void s_kv_str(FILE *f, const char *key, const char *v)
{
    char *flat = s_flat(v);
    fprintf(f, "%s=%s\n", key, flat);
    free(flat);
}

/* "what: message" (or only message when what is NULL) into err, for a message that came from
 * the master. */
static void s_master_msg(char *err, size_t errlen, const char *what, const char *message)
{
    char *flat = s_flat(message);
    if (!what) snprintf(err, errlen, "%s", flat);
    else snprintf(err, errlen, "%s: %s", what, flat);
    free(flat);
}

/* ---- replies ---- */

/* What a refusal from the master (a PROTO_ST_* other than OK) means for the command. */
static client_outcome_t s_refusal(int status)
{
    switch (status) {
    case PROTO_ST_NOTFOUND: return CLIENT_UNKNOWN_JOB;
    case PROTO_ST_BADREQ: return CLIENT_BAD_REQUEST;
    default: return CLIENT_FAILED;
    }
}

/* Sends req and checks the reply: its type is want, or an ERROR reply has been turned into
 * its message and outcome. Returns 0 (reply holds a message of type want), or -1 with a
 * message and *why. */
static int s_call(s_conn *c, const proto_buf_t *req, double timeout, int want, proto_buf_t *reply,
                  client_outcome_t *why, char *err, size_t errlen)
{
    char derr[512];
    if (s_request(c, req, timeout, reply, why, err, errlen)) return -1;
    int type;
    if (proto_peek_type(reply->data, reply->len, &type, derr, sizeof derr)) {
        snprintf(err, errlen, "bad reply from %s: %s", c->ep, derr);
        *why = CLIENT_FAILED;
        return -1;
    }
    if (type == want) return 0;
    if (type == PROTO_ERROR) {
        proto_reply_t r;
        if (proto_decode_reply(reply->data, reply->len, PROTO_ERROR, &r, derr, sizeof derr)) {
            snprintf(err, errlen, "bad ERROR reply from %s: %s", c->ep, derr);
            *why = CLIENT_FAILED;
            return -1;
        }
        /* "unknown job N" reads the same from every command, with no "master:" before it. */
        if ((r.status == PROTO_ST_NOTFOUND || r.status == PROTO_ST_DENIED) && r.message[0])
            s_master_msg(err, errlen, NULL, r.message);
        else s_master_msg(err, errlen, "master", r.message[0] ? r.message : "request refused");
        *why = s_refusal(r.status);
        proto_reply_free(&r);
        return -1;
    }
    snprintf(err, errlen, "bad reply from %s: %s where %s was expected", c->ep,
             proto_type_name(type), proto_type_name(want));
    *why = CLIENT_FAILED;
    return -1;
}

/* ---- output ---- */

/* Seconds as H:MM:SS. */
static void s_hms(double seconds, char *out, size_t outlen)
{
    long e = (long)(seconds + 0.5);
    snprintf(out, outlen, "%ld:%02ld:%02ld", e / 3600, e / 60 % 60, e % 60);
}

/* A job's ETA for people: H:MM:SS, "no workers" or "unknown". */
static void s_eta_text(const proto_job_info_t *j, char *out, size_t outlen)
{
    if (j->eta >= 0) s_hms(j->eta, out, outlen);
    else snprintf(out, outlen, "%s", j->eta == PROTO_ETA_NO_WORKERS ? "no workers" : "unknown");
}

/* The one-line-a-job table of stf status without JOB: the columns are as wide as their widest
 * cell, the message last and unpadded, control characters in it as spaces. */
#define S_NCOLS 9
static void s_print_table(const proto_job_info_t *const *jobs, size_t n)
{
    static const char *const head[S_NCOLS] = {"ID", "STATE", "PRI", "FRAMES", "DONE", "ETA",
                                              "ELAPSED", "SCENE", "SUBMITTED"};
    char **cell = xcalloc((n + 1) * S_NCOLS, sizeof *cell);
    int width[S_NCOLS] = {0};
    for (size_t r = 0; r <= n; r++) {
        char c[S_NCOLS][96];
        if (r == 0) {
            for (int k = 0; k < S_NCOLS; k++) snprintf(c[k], sizeof c[k], "%s", head[k]);
        } else {
            const proto_job_info_t *j = jobs[r - 1];
            int unended = j->state == PROTO_JOB_RUNNING || j->state == PROTO_JOB_QUEUED;
            int held = unended && j->paused;
            double elapsed = json_job_elapsed(j);
            snprintf(c[0], sizeof c[0], "%llu", (unsigned long long)j->id);
            /* A paused job is queued to the scheduler, but what a wrangler wants to see is
             * that it is held: it starts no tile until stf resume. */
            snprintf(c[1], sizeof c[1], "%s", held ? "paused" : proto_job_state_name(j->state));
            snprintf(c[2], sizeof c[2], "%d", j->priority);
            if (j->first == j->last) snprintf(c[3], sizeof c[3], "%d", j->first);
            else snprintf(c[3], sizeof c[3], "%d-%d", j->first, j->last);
            snprintf(c[4], sizeof c[4], "%u/%u", j->frames_done, j->frames_total);
            if (unended && !held) s_eta_text(j, c[5], sizeof c[5]);
            else snprintf(c[5], sizeof c[5], "-");
            if (elapsed >= 0) s_hms(elapsed, c[6], sizeof c[6]);
            else snprintf(c[6], sizeof c[6], "-");
            snprintf(c[7], sizeof c[7], "%s", j->scene && j->scene[0] ? j->scene : "-");
            if (j->submitted > 0) {
                /* To the second: the milliseconds only widen the table. */
                json_iso_time(j->submitted, c[8], sizeof c[8]);
                char *dot = strchr(c[8], '.');
                if (dot) snprintf(dot, sizeof c[8] - (size_t)(dot - c[8]), "Z");
            } else {
                snprintf(c[8], sizeof c[8], "-");
            }
        }
        for (int k = 0; k < S_NCOLS; k++) {
            cell[r * S_NCOLS + k] = s_flat(c[k]);
            int w = (int)strlen(cell[r * S_NCOLS + k]);
            if (w > width[k]) width[k] = w;
        }
    }
    for (size_t r = 0; r <= n; r++) {
        for (int k = 0; k < S_NCOLS; k++) printf("%-*s  ", width[k], cell[r * S_NCOLS + k]);
        char *msg = s_flat(r == 0 ? "MESSAGE" : jobs[r - 1]->message);
        /* No trailing blanks on a line without a message. */
        if (msg[0]) fputs(msg, stdout);
        else printf("%s", "-");
        fputc('\n', stdout);
        free(msg);
    }
    for (size_t k = 0; k < (n + 1) * S_NCOLS; k++) free(cell[k]);
    free(cell);
}

static void s_print_job(const proto_job_info_t *j, int json)
{
    char iso[64];
    double elapsed = json_job_elapsed(j);
    if (json) {
        json_job(stdout, j);
        return;
    }
    printf("id=%llu\nstate=%s\n", (unsigned long long)j->id, proto_job_state_name(j->state));
    s_kv_str(stdout, "scene", j->scene ? j->scene : "");
    printf("frames=%d-%d\nframes_done=%u\nframes_total=%u\nframe=%d\ntiles_done=%u\n"
           "tiles_total=%u\ntiles_inflight=%u\nworkers=%u\n",
           j->first, j->last, j->frames_done, j->frames_total,
           j->frame, j->tiles_done, j->tiles_total, j->tiles_inflight, j->workers);
    static const char *const names[3] = {"submitted", "started", "ended"};
    const double times[3] = {j->submitted, j->started, j->ended};
    for (int k = 0; k < 3; k++) {
        iso[0] = '\0';
        if (times[k] > 0) json_iso_time(times[k], iso, sizeof iso);
        printf("%s=%s\n", names[k], iso);
    }
    if (elapsed >= 0) printf("elapsed=%.1f\n", elapsed);
    else fputs("elapsed=\n", stdout);
    if (j->eta >= 0) printf("eta=%.1f\n", j->eta);
    else if (j->eta == PROTO_ETA_NO_WORKERS) fputs("eta=no workers\n", stdout);
    else fputs("eta=unknown\n", stdout);
    if (j->error >= 0) printf("error=%.6g\n", j->error);
    else fputs("error=\n", stdout);
    printf("priority=%d\npaused=%s\npaused_seconds=%.1f\nafter=", j->priority,
           j->paused ? "yes" : "no", j->paused_s);
    for (uint32_t k = 0; k < j->nafter; k++)
        printf("%s%llu", k ? "," : "", (unsigned long long)j->after[k]);
    fputc('\n', stdout);
    s_kv_str(stdout, "output", j->output);
    s_kv_str(stdout, "message", j->message);
}

static void s_print_worker(const proto_worker_info_t *w, int json)
{
    if (json) {
        json_worker(stdout, w);
        return;
    }
    s_kv_str(stdout, "name", w->name);
    printf("pid=%u\ncores=%u\nthreads=%u\nstate=%s\ntiles_done=%llu\ntiles_inflight=%u\n"
           "last_seen=%.1f\nfailures=%u\n",
           w->pid, w->cores, w->threads, proto_worker_state_name(w->state),
           (unsigned long long)w->tiles_done,
           w->tiles_inflight, w->last_seen, w->failures);
    s_kv_str(stdout, "host", w->host ? w->host : "");
    printf("load=%.2f %.2f %.2f\nmem_free_mb=%.0f\nmem_total_mb=%.0f\n", w->load[0], w->load[1],
           w->load[2], (double)w->mem_free / 1048576.0, (double)w->mem_total / 1048576.0);
}

/* Prints the end of a waited-for job (r->res->json_printed set for a JSON document). Returns 0
 * with *how CLIENT_OK (done) or CLIENT_JOB_CANCELLED, or -1 with *how CLIENT_JOB_FAILED and
 * "job N failed: MESSAGE" in r->err. */
static int s_print_end(const proto_job_info_t *j, int json, s_run *r, client_outcome_t *how)
{
    *how = j->state == PROTO_JOB_FAILED      ? CLIENT_JOB_FAILED
           : j->state == PROTO_JOB_CANCELLED ? CLIENT_JOB_CANCELLED
                                             : CLIENT_OK;
    if (j->state == PROTO_JOB_FAILED) {
        char what[64];
        snprintf(what, sizeof what, "job %llu failed", (unsigned long long)j->id);
        s_master_msg(r->err, r->errlen, what, j->message);
    }
    if (json) {
        /* One document: the error and the exit code are in it, not in a second one. */
        printf("{\"job\":%llu,\"state\":\"%s\",\"message\":", (unsigned long long)j->id,
               proto_job_state_name(j->state));
        json_str(stdout, j->message);
        if (j->state == PROTO_JOB_FAILED) {
            fputs(",\"error\":", stdout);
            json_str(stdout, r->err);
        }
        printf(",\"exit\":%d}\n", r->exit_code(*how));
        r->res->json_printed = 1;
    } else {
        printf("state=%s\n", proto_job_state_name(j->state));
        if (j->state == PROTO_JOB_FAILED) s_kv_str(stdout, "message", j->message);
    }
    fflush(stdout);
    return j->state == PROTO_JOB_FAILED ? -1 : 0;
}

/* ---- requests ---- */

/* Asks the master for one job's status (job > 0) or all (job == 0) into *out. Returns 0, or
 * -1 with a message and *why. */
static int s_get_status(s_conn *c, uint64_t job, double timeout, proto_status_reply_t *out,
                        client_outcome_t *why, char *err, size_t errlen)
{
    char derr[512];
    proto_buf_t req, rep;
    proto_buf_init(&req);
    proto_buf_init(&rep);
    proto_job_req_t m = {job};
    int rc = -1;
    if (proto_encode_job_req(&req, PROTO_STATUS, &m)) {
        snprintf(err, errlen, "cannot encode STATUS");
        *why = CLIENT_FAILED;
        goto out;
    }
    if (s_call(c, &req, timeout, PROTO_STATUS_REPLY, &rep, why, err, errlen)) goto out;
    if (proto_decode_status_reply(rep.data, rep.len, out, derr, sizeof derr)) {
        snprintf(err, errlen, "bad STATUS_REPLY from %s: %s", c->ep, derr);
        *why = CLIENT_FAILED;
        goto out;
    }
    if (job && (out->count != 1 || out->jobs[0].id != job)) {
        proto_status_reply_free(out);
        snprintf(err, errlen, "unknown job %llu", (unsigned long long)job);
        *why = CLIENT_UNKNOWN_JOB;
        goto out;
    }
    rc = 0;
out:
    proto_buf_free(&req);
    proto_buf_free(&rep);
    return rc;
}

static void s_sleep(double seconds)
{
    struct timespec ts = {(time_t)seconds, (long)((seconds - floor(seconds)) * 1e9)};
    while (nanosleep(&ts, &ts) && errno == EINTR) {}
}

/* The progress line of wait and submit --wait: on a terminal (stderr) only, redrawn in place
 * with a carriage return; elsewhere nothing, so logs and pipes never see a CR. */
typedef struct {
    int on;
    int width;                   /* characters of the line on screen, to blank it */
    double t0;                   /* first poll that saw the job running */
    double tiles0;               /* tiles done by then */
} s_progress;

static void s_progress_clear(s_progress *p)
{
    if (!p->on || !p->width) return;
    fprintf(stderr, "\r%*s\r", p->width, "");
    fflush(stderr);
    p->width = 0;
}

/* The terminal's width in columns, or 0 when it is unknown. */
static int s_term_columns(void)
{
    struct winsize ws;
    return ioctl(2, TIOCGWINSZ, &ws) == 0 ? ws.ws_col : 0;
}

static void s_progress_show(s_progress *p, const proto_job_info_t *j)
{
    if (!p->on) return;
    char line[256], eta[32], rate[32];
    /* Every frame of a job has the same tiles, so done tiles are counted across frames. */
    double tiles = (double)j->frames_done * j->tiles_total + j->tiles_done, now = clock_now();
    if (j->state == PROTO_JOB_RUNNING && p->t0 == 0) {
        p->t0 = now;
        p->tiles0 = tiles;
    }
    if (p->t0 > 0 && now - p->t0 >= 0.5) snprintf(rate, sizeof rate, "%.1f", (tiles - p->tiles0) / (now - p->t0));
    else snprintf(rate, sizeof rate, "-");
    s_eta_text(j, eta, sizeof eta);
    int n = snprintf(line, sizeof line, "job %llu %s: %u/%u frames, frame %d %u/%u tiles, %s tiles/s, ETA %s",
                     (unsigned long long)j->id, proto_job_state_name(j->state), j->frames_done,
                     j->frames_total, j->frame, j->tiles_done, j->tiles_total, rate, eta);
    /* A line as wide as the terminal wraps, and the carriage return then redraws only its last
     * row: narrower terminals get the short form, cut to fit if even that is too wide. */
    int cols = s_term_columns();
    if (cols > 0 && n >= cols)
        n = snprintf(line, sizeof line, "job %llu: %u/%u frames, %s tiles/s, ETA %s",
                     (unsigned long long)j->id, j->frames_done, j->frames_total, rate, eta);
    if (n < 0) return;
    if (n > (int)sizeof line - 1) n = (int)sizeof line - 1;
    if (cols > 1 && n > cols - 1) n = cols - 1;
    int pad = p->width > n ? p->width - n : 0;
    if (cols > 1 && n + pad > cols - 1) pad = cols - 1 - n;
    fprintf(stderr, "\r%.*s%*s", n, line, pad, "");
    fflush(stderr);
    p->width = n + pad;
}

/* The pause before a wait's next poll: S_POLL_SECONDS, or half the job's ETA when that is
 * shorter, down to S_POLL_MIN_SECONDS, so that a wait ends within about 20 ms of its job's end
 * (on average 0.125 s later with a fixed 0.25 s) for a dozen more polls a job. */
static double s_poll_pause(double eta)
{
    if (!(eta >= 0)) return S_POLL_SECONDS;   /* unknown, or no worker */
    double p = eta / 2;
    return p < S_POLL_MIN_SECONDS ? S_POLL_MIN_SECONDS : p > S_POLL_SECONDS ? S_POLL_SECONDS : p;
}

/* Polls job until it ends. per_req bounds each reply; total > 0 bounds the whole wait.
 * Returns as s_print_end does once the job has ended (*how CLIENT_OK, CLIENT_JOB_CANCELLED,
 * or -1 with CLIENT_JOB_FAILED), else -1 with r->err and *how CLIENT_WAIT_TIMEOUT (the job
 * still running at the end of total), CLIENT_NO_REPLY (the master silent then),
 * CLIENT_UNKNOWN_JOB or CLIENT_FAILED. */
static int s_wait_job(s_conn *c, uint64_t job, double per_req, double total, int json, s_run *r,
                      client_outcome_t *how)
{
    double deadline = total > 0 ? clock_now() + total : 0;
    double silent_since = 0;     /* the first poll that got no reply, or 0 */
    s_progress pr = {isatty(2), 0, 0, 0};
    for (;;) {
        double t = per_req;
        if (deadline) {
            double left = deadline - clock_now();
            if (left <= 0) break;
            if (left < t) t = left;
        }
        proto_status_reply_t st;
        double asked = clock_now();
        if (s_get_status(c, job, t, &st, how, r->err, r->errlen)) {
            if (*how != CLIENT_NO_REPLY) {
                s_progress_clear(&pr);
                return -1;
            }
            /* Requests the dead master never read stay queued in our socket and reach the
             * restarted one; their replies are STATUS replies for this job as well. */
            if (!silent_since) {
                silent_since = asked;
                s_progress_clear(&pr);
                log_warn("no reply from %s within %.3gs: asking again (the master may be "
                         "restarting)", c->ep, t);
            }
            if (!deadline && clock_now() - silent_since >= S_OUTAGE_SECONDS) {
                s_progress_clear(&pr);
                snprintf(r->err, r->errlen, "no reply from %s for %gs", c->ep, S_OUTAGE_SECONDS);
                return -1;
            }
            s_sleep(S_POLL_SECONDS);
            continue;
        }
        if (silent_since) log_info("the master answers again");
        silent_since = 0;
        int ended = st.jobs[0].state == PROTO_JOB_DONE || st.jobs[0].state == PROTO_JOB_FAILED ||
                    st.jobs[0].state == PROTO_JOB_CANCELLED;
        int rc = 0;
        if (ended) {
            s_progress_clear(&pr);
            rc = s_print_end(&st.jobs[0], json, r, how);
        } else {
            s_progress_show(&pr, &st.jobs[0]);
        }
        double pause = s_poll_pause(st.jobs[0].eta);
        proto_status_reply_free(&st);
        if (ended) return rc;
        if (deadline && clock_now() + pause >= deadline) break;
        s_sleep(pause);
    }
    s_progress_clear(&pr);
    /* The job is still running as far as anyone knows, unless the master went silent. */
    if (silent_since) {
        snprintf(r->err, r->errlen, "no reply from %s within the --timeout of %gs", c->ep, total);
        *how = CLIENT_NO_REPLY;
    } else {
        snprintf(r->err, r->errlen, "job %llu did not end within %gs", (unsigned long long)job, total);
        *how = CLIENT_WAIT_TIMEOUT;
    }
    return -1;
}

/* Resolves a relative pattern against the real path of the working directory, since the
 * master runs elsewhere. Returns a malloc'd absolute pattern, or NULL with err filled. */
static char *s_abs_pattern(const char *pattern, char *err, size_t errlen)
{
    if (pattern[0] == '/') return xstrdup(pattern);
    char *cwd = realpath(".", NULL);
    if (!cwd) {
        snprintf(err, errlen, "cannot resolve the working directory: %s", strerror(errno));
        return NULL;
    }
    size_t n = strlen(cwd) + 1 + strlen(pattern) + 1;
    char *out = xmalloc(n);
    snprintf(out, n, "%s%s%s", cwd, strcmp(cwd, "/") == 0 ? "" : "/", pattern);
    free(cwd);
    return out;
}

/* ---- commands ---- */

/* --after JOB[,JOB...]: ids > 0, at most PROTO_MAX_AFTER. Returns 0 or -1 with a message. */
static int s_parse_after(const char *text, uint64_t *after, uint32_t *n, char *err, size_t errlen)
{
    *n = 0;
    for (const char *p = text;;) {
        char *end;
        errno = 0;
        unsigned long long v = *p >= '0' && *p <= '9' ? strtoull(p, &end, 10) : 0;
        if (!v || errno || (*end && *end != ',') || end == p) {
            snprintf(err, errlen, "--after %s: expected job ids, JOB[,JOB...]", text);
            return -1;
        }
        if (*n == PROTO_MAX_AFTER) {
            snprintf(err, errlen, "--after %s: at most %d jobs", text, PROTO_MAX_AFTER);
            return -1;
        }
        after[(*n)++] = v;
        if (!*end) return 0;
        p = end + 1;
    }
}

static int s_cmd_submit(int argc, char **argv, s_run *run)
{
    char err[1024];
    s_opts o;
    s_opts_init(&o);
    cli_scene_opts_t so;
    cli_scene_opts_init(&so, argc);
    const char *pattern = "out/frame_%04d.exr";
    long priority = 0;
    int wait = 0, check = 0, rc = -1;
    client_outcome_t *why = &run->res->outcome;
    uint32_t flags = 0, nafter = 0;
    uint64_t after[PROTO_MAX_AFTER];
    char *ini = NULL, *out = NULL;
    proto_buf_t req, rep;
    proto_buf_init(&req);
    proto_buf_init(&rep);
    s_conn c = {0};
    for (int i = 1; i < argc; i++) {
        int r = s_common_arg(&o, 0, argc, argv, &i, err, sizeof err);
        if (r == 0) r = cli_scene_arg(&so, argc, argv, &i, err, sizeof err);
        if (r == 0) r = cli_target_error_arg(&so, argc, argv, &i, err, sizeof err);
        if (r < 0) goto usage;
        if (r > 0) continue;
        if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            pattern = argv[++i];
        } else if (strcmp(argv[i], "--priority") == 0 && i + 1 < argc) {
            if (args_option_int("--priority", argv[++i], INT32_MIN, INT32_MAX, &priority, err,
                                sizeof err))
                goto usage;
        } else if (strcmp(argv[i], "--after") == 0 && i + 1 < argc) {
            if (s_parse_after(argv[++i], after, &nafter, err, sizeof err)) goto usage;
        } else if (strcmp(argv[i], "--wait") == 0) {
            wait = 1;
        } else if (strcmp(argv[i], "--check") == 0) {
            check = 1;
        } else if (strcmp(argv[i], "--skip-existing") == 0) {
            flags |= PROTO_SUBMIT_SKIP_EXISTING;
        } else {
            if (!strcmp(argv[i], "--out") || !strcmp(argv[i], "--priority") ||
                !strcmp(argv[i], "--after"))
                snprintf(err, sizeof err, "%s needs a value", argv[i]);
            else args_unknown_option(argv[i], s_submit_opts, err, sizeof err);
            goto usage;
        }
    }
    if (o.help) {
        s_print_help(s_submit_help);
        rc = 0;
        goto done;
    }
    scene_t s;
    int first, last;
    if (cli_scene_build(&so, &s, &first, &last, err, sizeof err)) {
        s_fail(run, CLIENT_BAD_REQUEST, "%s", err);
        goto done;
    }
    if (cli_check_job(&s, first, last, pattern, CLI_OUT_IMAGE, err, sizeof err)) goto usage;
    if (!(out = s_abs_pattern(pattern, err, sizeof err))) {
        s_fail(run, CLIENT_FAILED, "%s", err);
        goto done;
    }
    if (s.source == SCENE_SOURCE_FILES) {
        /* The master reads the files: a relative pattern means this working directory. */
        char *abs = s_abs_pattern(s.particles, err, sizeof err);
        if (!abs) {
            s_fail(run, CLIENT_FAILED, "%s", err);
            goto done;
        }
        int fits = strlen(abs) < sizeof s.particles;
        if (fits) snprintf(s.particles, sizeof s.particles, "%s", abs);
        free(abs);
        if (!fits) {
            snprintf(err, sizeof err, "gas.particles: the absolute path is longer than %zu characters",
                     sizeof s.particles - 1);
            goto usage;
        }
    }
    for (int i = 0; i < SCENE_MAX_MESHES; i++) {
        /* The master reads the meshes too: a relative file means this working directory. */
        char *f = s.mesh[i].file;
        if (!f[0] || f[0] == '/') continue;
        char *abs = s_abs_pattern(f, err, sizeof err);
        if (!abs) {
            s_fail(run, CLIENT_FAILED, "%s", err);
            goto done;
        }
        int fits = strlen(abs) < sizeof s.mesh[i].file;
        if (fits) snprintf(f, sizeof s.mesh[i].file, "%s", abs);
        free(abs);
        if (!fits) {
            char sec[16];
            scene_mesh_section(i, sec, sizeof sec);
            snprintf(err, sizeof err, "%s.file: the absolute path is longer than %zu characters", sec,
                     sizeof s.mesh[i].file - 1);
            goto usage;
        }
    }
    ini = scene_to_ini(&s);
    if (check) flags |= PROTO_SUBMIT_CHECK;
    proto_submit_t m = {.scene = ini, .first = first, .last = last, .output = out,
                        .priority = (int32_t)priority, .flags = flags, .frames = so.frames,
                        .nafter = nafter, .after = after};
    int e = proto_encode_submit(&req, &m);
    if (e) {
        snprintf(err, sizeof err, "cannot encode the job: %s", proto_strerror(e));
        goto usage;
    }
    if (check) {
        /* The output check the master's SUBMIT makes (and stf render), made here: the same
         * message and outcome as there. */
        if (cli_check_writable(out, first, err, sizeof err) ||
            s_conn_check(&o, NULL, NULL, err, sizeof err)) {
            s_fail(run, CLIENT_BAD_REQUEST, "%s", err);
            goto done;
        }
        /* Then the master's own checks, when one answers: its --out-root, the output from its
         * side, and every frame's particle file, which only it reads. A master that does not
         * answer within the probe leaves the check to this machine (local-farm.sh checks
         * before its master starts). */
        int master_ok = 0;
        client_outcome_t cw = CLIENT_OK;
        double probe = o.timeout_set ? o.timeout : S_CHECK_PROBE_SECONDS;
        if (s_conn_open(&c, &o, &cw, err, sizeof err) == 0 &&
            s_call(&c, &req, probe, PROTO_SUBMIT_REPLY, &rep, &cw, err, sizeof err) == 0) {
            proto_reply_t r;
            if (proto_decode_reply(rep.data, rep.len, PROTO_SUBMIT_REPLY, &r, err, sizeof err)) {
                s_fail(run, CLIENT_FAILED, "bad SUBMIT_REPLY from %s: %s", o.master, err);
                goto done;
            }
            if (r.status == PROTO_ST_STATE) {
                /* --after a job that failed or was cancelled: the job would fail at once,
                 * so the check says so with the code stf wait gives a failed job. */
                s_master_msg(run->err, run->errlen, "the job would fail at once", r.message);
                *why = CLIENT_JOB_FAILED;
                proto_reply_free(&r);
                goto done;
            }
            if (r.status != PROTO_ST_OK) {
                s_master_msg(run->err, run->errlen, "master refused the job",
                             r.message[0] ? r.message : "no reason given");
                *why = s_refusal(r.status);
                proto_reply_free(&r);
                goto done;
            }
            proto_reply_free(&r);
            master_ok = 1;
        } else if (cw == CLIENT_NO_REPLY) {
            log_warn("no master answered at %s within %.3gs: checked here only (not the "
                     "master's --out-root, nor the particle files)", o.master, probe);
        } else {
            s_fail(run, cw, "%s", err);
            goto done;
        }
        if (o.json) {
            printf("{\"check\":\"ok\",\"scene\":");
            json_str(stdout, s.name);
            printf(",\"first\":%d,\"last\":%d,\"output\":", first, last);
            json_str(stdout, out);
            fputs(",\"master\":", stdout);
            json_str(stdout, o.master);
            printf(",\"bytes\":%zu,\"master_check\":%s}\n", req.len,
                   master_ok ? "\"ok\"" : "null");
            run->res->json_printed = 1;
        } else {
            printf("check=ok\nscene=%s\nframes=%d-%d\n", s.name, first, last);
            s_kv_str(stdout, "output", out);
            s_kv_str(stdout, "master", o.master);
            printf("bytes=%zu\nmaster_check=%s\n", req.len, master_ok ? "ok" : "none");
        }
        rc = 0;
        goto done;
    }
    if (s_conn_open(&c, &o, why, run->err, run->errlen) ||
        s_call(&c, &req, o.timeout, PROTO_SUBMIT_REPLY, &rep, why, run->err, run->errlen))
        goto done;
    proto_reply_t r;
    if (proto_decode_reply(rep.data, rep.len, PROTO_SUBMIT_REPLY, &r, err, sizeof err)) {
        s_fail(run, CLIENT_FAILED, "bad SUBMIT_REPLY from %s: %s", o.master, err);
        goto done;
    }
    uint64_t job = r.job;
    /* Made, and failed at once (--after a job that failed or was cancelled): reported as
     * submit --wait reports a job that fails, whether or not --wait was given. */
    int failed_now = r.status == PROTO_ST_STATE && job;
    if (failed_now) wait = 1;
    if (r.status != PROTO_ST_OK && !failed_now) {
        s_master_msg(run->err, run->errlen, "master refused the job",
                     r.message[0] ? r.message : "no reason given");
        *why = s_refusal(r.status);
        proto_reply_free(&r);
        goto done;
    }
    proto_reply_free(&r);
    /* --wait --json prints one document, at the end (s_print_end), with the job in it. */
    if (o.json && !wait) printf("{\"job\":%llu}\n", (unsigned long long)job);
    else if (!o.json) printf("job=%llu\n", (unsigned long long)job);
    run->res->json_printed = o.json && !wait;
    run->res->job = job;
    fflush(stdout);
    rc = wait ? s_wait_job(&c, job, o.timeout, 0, o.json, run, why) : 0;
    goto done;
usage:
    s_usage_error(run, "submit", err);
done:
    s_conn_close(&c);
    proto_buf_free(&req);
    proto_buf_free(&rep);
    free(ini);
    free(out);
    cli_scene_opts_free(&so);
    return rc;
}

/* status's own options, --state and --last: returns 1 if consumed, 0 if not ours, -1. */
static int s_status_arg(s_opts *o, int argc, char **argv, int *i, char *err, size_t errlen)
{
    const char *a = argv[*i];
    if (strcmp(a, "--long") == 0) {
        o->long_form = 1;
        return 1;
    }
    if (strcmp(a, "--state") && strcmp(a, "--last")) return 0;
    if (*i + 1 >= argc) {
        snprintf(err, errlen, "%s needs a value", a);
        return -1;
    }
    const char *v = argv[++*i];
    if (a[2] == 'l') {
        if (args_parse_int(v, 1, LONG_MAX, &o->last)) {
            snprintf(err, errlen, "--last %s: expected a positive integer", v);
            return -1;
        }
        return 1;
    }
    static const char *const names[] = {"queued", "running", "done", "failed", "cancelled", "ended"};
    for (int k = 0; k < 6; k++)
        if (strcmp(v, names[k]) == 0) {
            o->state = k == 5 ? S_STATE_ENDED : k;
            return 1;
        }
    snprintf(err, errlen, "--state %s: expected queued, running, done, failed, cancelled or ended", v);
    return -1;
}

static int s_state_matches(int32_t state, int want)
{
    if (want < 0) return 1;
    if (want == S_STATE_ENDED)
        return state == PROTO_JOB_DONE || state == PROTO_JOB_FAILED || state == PROTO_JOB_CANCELLED;
    return state == want;
}

/* Parses the options of status, wait, cancel, workers and logs (all: common options + JOB).
 * Returns 0 to go on, 1 when --help was printed (the command is done), or -1 (a usage error,
 * in run). */
static int s_simple_args(const char *cmd, const char *help, int want_job, int need_job,
                         int argc, char **argv, s_opts *o, s_run *run)
{
    char err[512];
    s_opts_init(o);
    int status = strcmp(cmd, "status") == 0;
    const char *const *known = status                    ? s_status_opts
                               : strcmp(cmd, "logs") == 0 ? s_logs_opts
                                                          : s_other_opts;
    for (int i = 1; i < argc; i++) {
        int r = s_common_arg(o, want_job, argc, argv, &i, err, sizeof err);
        if (r == 0 && status) r = s_status_arg(o, argc, argv, &i, err, sizeof err);
        if (r == 0 && argv[i][0] != '-')
            snprintf(err, sizeof err, "unexpected argument '%s' (%s takes %s)", argv[i], cmd,
                     want_job ? "one JOB" : "no JOB");
        else if (r == 0) args_unknown_option(argv[i], known, err, sizeof err);
        if (r <= 0) return s_usage_error(run, cmd, err);
    }
    if (o->help) {
        s_print_help(help);
        return 1;
    }
    if (need_job && !o->job) return s_usage_error(run, cmd, "JOB is required");
    run->res->job = o->job;
    return 0;
}

static int s_cmd_status(int argc, char **argv, s_run *run)
{
    s_opts o;
    int rc = s_simple_args("status", s_status_help, 1, 0, argc, argv, &o, run);
    if (rc) return rc < 0 ? -1 : 0;
    /* A usage error, found before any master is asked. */
    if (o.job && (o.state >= 0 || o.last))
        return s_usage_error(run, "status", "--state and --last filter the list; not with JOB");
    s_conn c;
    client_outcome_t *why = &run->res->outcome;
    if (s_conn_open(&c, &o, why, run->err, run->errlen)) return -1;
    proto_status_reply_t st;
    rc = s_get_status(&c, o.job, o.timeout, &st, why, run->err, run->errlen);
    s_conn_close(&c);
    if (rc) return -1;
    /* The filters: the jobs in the state, then the last N of them (ids grow with time). */
    uint32_t from = 0, n = 0;
    for (uint32_t k = 0; k < st.count; k++) n += s_state_matches(st.jobs[k].state, o.state);
    uint32_t skip = o.last > 0 && (uint32_t)o.last < n ? n - (uint32_t)o.last : 0;
    for (; from < st.count && skip; from++) skip -= s_state_matches(st.jobs[from].state, o.state);
    if (o.json && !o.job) fputc('[', stdout);
    int shown = 0, table = !o.json && !o.job && !o.long_form;
    const proto_job_info_t **rows = xcalloc(st.count ? st.count : 1, sizeof *rows);
    for (uint32_t k = from; k < st.count; k++) {
        if (!s_state_matches(st.jobs[k].state, o.state)) continue;
        if (table) {
            rows[shown++] = &st.jobs[k];
            continue;
        }
        if (shown++) fputs(o.json ? "," : "\n", stdout);
        s_print_job(&st.jobs[k], o.json);
    }
    if (table && shown) s_print_table(rows, (size_t)shown);
    free(rows);
    if (o.json) fputs(o.job ? "\n" : "]\n", stdout);
    run->res->json_printed = o.json;
    if (!shown && !o.json) {
        if (o.state >= 0)
            fprintf(stderr, "stf: no %s jobs on %s\n",
                    o.state == S_STATE_ENDED ? "ended" : proto_job_state_name(o.state), o.master);
        else
            fprintf(stderr, "stf: no jobs on %s\n", o.master);
    }
    proto_status_reply_free(&st);
    return 0;
}

static int s_cmd_wait(int argc, char **argv, s_run *run)
{
    s_opts o;
    int rc = s_simple_args("wait", s_wait_help, 1, 1, argc, argv, &o, run);
    if (rc) return rc < 0 ? -1 : 0;
    s_conn c;
    if (s_conn_open(&c, &o, &run->res->outcome, run->err, run->errlen)) return -1;
    rc = s_wait_job(&c, o.job, S_DEFAULT_TIMEOUT, o.timeout_set ? o.timeout : 0, o.json, run,
                    &run->res->outcome);
    s_conn_close(&c);
    return rc;
}

/* A job command's round trip (cancel, pause, resume, priority, requeue): connects, sends req
 * (the encoded request), and decodes the reply of type want. Returns 0 with *r holding the
 * master's OK reply (the caller prints it and frees r), or -1 with the failure in run: an
 * unknown job, or "cannot ACTION job N: message" for any other refusal, where action reads as
 * English there ("cancel", proto_ctl_action's "change the priority of"). */
static int s_job_request(s_run *run, const s_opts *o, const char *action, const proto_buf_t *req,
                         int want, proto_reply_t *r)
{
    char err[512];
    client_outcome_t *why = &run->res->outcome;
    proto_buf_t rep;
    proto_buf_init(&rep);
    s_conn c = {0};
    int rc = -1;
    if (s_conn_open(&c, o, why, run->err, run->errlen) ||
        s_call(&c, req, o->timeout, want, &rep, why, run->err, run->errlen))
        goto out;
    if (proto_decode_reply(rep.data, rep.len, want, r, err, sizeof err)) {
        s_fail(run, CLIENT_FAILED, "bad %s from %s: %s", proto_type_name(want), o->master, err);
        goto out;
    }
    if (r->status == PROTO_ST_OK) {
        rc = 0;
        goto out;
    }
    if (r->status == PROTO_ST_NOTFOUND) {
        s_fail(run, s_refusal(r->status), "unknown job %llu", (unsigned long long)o->job);
    } else {
        char what[64];
        snprintf(what, sizeof what, "cannot %s job %llu", action, (unsigned long long)o->job);
        s_master_msg(run->err, run->errlen, what, r->message[0] ? r->message : "refused");
        *why = s_refusal(r->status);
    }
    proto_reply_free(r);
out:
    s_conn_close(&c);
    proto_buf_free(&rep);
    return rc;
}

static int s_cmd_cancel(int argc, char **argv, s_run *run)
{
    s_opts o;
    int rc = s_simple_args("cancel", s_cancel_help, 1, 1, argc, argv, &o, run);
    if (rc) return rc < 0 ? -1 : 0;
    proto_buf_t req;
    proto_buf_init(&req);
    proto_job_req_t m = {o.job};
    proto_reply_t r;
    rc = -1;
    if (proto_encode_job_req(&req, PROTO_CANCEL, &m)) {
        s_fail(run, CLIENT_FAILED, "cannot encode CANCEL");
    } else if (!s_job_request(run, &o, "cancel", &req, PROTO_CANCEL_REPLY, &r)) {
        if (o.json)
            printf("{\"job\":%llu,\"state\":\"cancelled\"}\n", (unsigned long long)o.job);
        else
            fputs("state=cancelled\n", stdout);
        run->res->json_printed = o.json;
        proto_reply_free(&r);
        rc = 0;
    }
    proto_buf_free(&req);
    return rc;
}

/* One event as a line of text (see s_logs_help). */
static void s_print_event(const proto_event_t *e)
{
    char t[64];
    json_iso_time(e->time, t, sizeof t);
    char *kind = s_flat(e->kind), *text = s_flat(e->text);
    /* A cancelled job's message is "cancelled": not said twice. */
    if (text[0] && strcmp(text, kind)) printf("%s %s %s\n", t, kind, text);
    else printf("%s %s\n", t, kind);
    free(kind);
    free(text);
}

static int s_cmd_logs(int argc, char **argv, s_run *run)
{
    char err[512];
    s_opts o;
    int follow = 0, rc;
    /* --follow is ours; the rest are the common options and JOB. */
    char **rest = xcalloc((size_t)argc + 1, sizeof *rest);
    int nrest = 0;
    for (int i = 0; i < argc; i++) {
        if (i > 0 && strcmp(argv[i], "--follow") == 0) follow = 1;
        else rest[nrest++] = argv[i];
    }
    rc = s_simple_args("logs", s_logs_help, 1, 1, nrest, rest, &o, run);
    free(rest);
    if (rc) return rc < 0 ? -1 : 0;
    client_outcome_t *why = &run->res->outcome;
    s_conn c;
    if (s_conn_open(&c, &o, why, run->err, run->errlen)) return -1;
    proto_buf_t req, rep;
    proto_buf_init(&req);
    proto_buf_init(&rep);
    uint64_t after = 0;
    int printed = 0;
    /* Without --follow the JSON array is printed only once every page has come, so that an
     * error (an unknown job, a timeout) leaves one document on stdout: the error's. */
    char *arr = NULL;
    size_t arrlen = 0;
    FILE *out = stdout;
    if (o.json && !follow && !(out = open_memstream(&arr, &arrlen))) {
        s_conn_close(&c);
        return s_fail(run, CLIENT_FAILED, "open_memstream: %s", strerror(errno));
    }
    if (o.json && !follow) fputc('[', out);
    double silent_since = 0;     /* --follow: the first request that got no reply, or 0 */
    for (;;) {
        proto_logs_req_t m = {o.job, after};
        proto_logs_reply_t lr;
        if (proto_encode_logs_req(&req, &m)) {
            rc = s_fail(run, CLIENT_FAILED, "cannot encode LOGS");
            break;
        }
        double asked = clock_now();
        if ((rc = s_call(&c, &req, o.timeout, PROTO_LOGS_REPLY, &rep, why, run->err,
                         run->errlen))) {
            /* --follow rides through a restart of the master as stf wait does. The requests
             * the dead master never read reach the restarted one, and their replies may come
             * after newer ones: events at or before `after` are dropped below. */
            if (!follow || *why != CLIENT_NO_REPLY) break;
            if (!silent_since) {
                silent_since = asked;
                log_warn("no reply from %s within %.3gs: asking again (the master may be "
                         "restarting)", c.ep, o.timeout);
            }
            if (clock_now() - silent_since >= S_OUTAGE_SECONDS) {
                rc = s_fail(run, CLIENT_NO_REPLY, "no reply from %s for %gs", c.ep,
                            S_OUTAGE_SECONDS);
                break;
            }
            s_sleep(S_POLL_SECONDS);
            continue;
        }
        if (silent_since) log_info("the master answers again");
        silent_since = 0;
        *why = CLIENT_OK;
        if (proto_decode_logs_reply(rep.data, rep.len, &lr, err, sizeof err) || lr.job != o.job) {
            rc = s_fail(run, CLIENT_FAILED, "bad LOGS_REPLY from %s: %s", o.master,
                        lr.job != o.job ? "another job" : err);
            proto_logs_reply_free(&lr);
            break;
        }
        uint32_t got = lr.count;
        for (uint32_t k = 0; k < lr.count; k++) {
            if (lr.events[k].seq <= after) continue;    /* a late reply to an older request */
            if (o.json) {
                if (printed && !follow) fputc(',', out);
                json_event(out, &lr.events[k]);
                if (follow) fputc('\n', out);
            } else {
                s_print_event(&lr.events[k]);
            }
            printed++;
        }
        fflush(stdout);
        if (got && lr.events[got - 1].seq > after) after = lr.events[got - 1].seq;
        int ended = lr.state == PROTO_JOB_DONE || lr.state == PROTO_JOB_FAILED ||
                    lr.state == PROTO_JOB_CANCELLED;
        proto_logs_reply_free(&lr);
        if (got == PROTO_MAX_EVENTS) continue;       /* more are waiting */
        /* Once the job has ended, one more question catches an event recorded with its end. */
        if (!follow || (ended && got == 0)) break;
        if (!ended) s_sleep(0.5);
    }
    if (out != stdout) {
        fputs("]\n", out);
        if (fclose(out) && rc == 0) rc = s_fail(run, CLIENT_FAILED, "open_memstream: %s", strerror(errno));
        if (rc == 0) fwrite(arr, 1, arrlen, stdout);
        free(arr);
    }
    s_conn_close(&c);
    proto_buf_free(&req);
    proto_buf_free(&rep);
    return rc;
}

static int s_cmd_workers(int argc, char **argv, s_run *run)
{
    char err[512];
    s_opts o;
    int rc = s_simple_args("workers", s_workers_help, 0, 0, argc, argv, &o, run);
    if (rc) return rc < 0 ? -1 : 0;
    client_outcome_t *why = &run->res->outcome;
    proto_buf_t req, rep;
    proto_buf_init(&req);
    proto_buf_init(&rep);
    s_conn c = {0};
    rc = -1;
    if (proto_encode_empty(&req, PROTO_WORKERS)) {
        s_fail(run, CLIENT_FAILED, "cannot encode WORKERS");
        goto out;
    }
    if (s_conn_open(&c, &o, why, run->err, run->errlen) ||
        s_call(&c, &req, o.timeout, PROTO_WORKERS_REPLY, &rep, why, run->err, run->errlen))
        goto out;
    proto_workers_reply_t w;
    if (proto_decode_workers_reply(rep.data, rep.len, &w, err, sizeof err)) {
        s_fail(run, CLIENT_FAILED, "bad WORKERS_REPLY from %s: %s", o.master, err);
        goto out;
    }
    if (o.json) fputc('[', stdout);
    for (uint32_t k = 0; k < w.count; k++) {
        if (k) fputs(o.json ? "," : "\n", stdout);
        s_print_worker(&w.workers[k], o.json);
    }
    if (o.json) fputs("]\n", stdout);
    run->res->json_printed = o.json;
    if (!w.count && !o.json) fprintf(stderr, "stf: no workers on %s\n", o.master);
    proto_workers_reply_free(&w);
    rc = 0;
out:
    s_conn_close(&c);
    proto_buf_free(&req);
    proto_buf_free(&rep);
    return rc;
}

static const char s_pause_help[] =
    "usage: stf pause JOB [options]\n"
    "\n"
    "Holds a queued or running job: it starts no new tile. A running one goes back to queued at\n"
    "once: its tiles in flight finish but are not kept, and the frames they were of are rendered\n"
    "again on resume. Prints paused=yes; status shows paused=yes until stf resume. Kept in the\n"
    "master's state file (a restart keeps it paused).\n"
    "\n"
    "options:\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

static const char s_resume_help[] =
    "usage: stf resume JOB [options]\n"
    "\n"
    "Lets a paused job run again, at its first unwritten frame, when its turn comes. Prints\n"
    "paused=no.\n"
    "\n"
    "options:\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

static const char s_priority_help[] =
    "usage: stf priority JOB N [options]\n"
    "\n"
    "Sets a queued or running job's priority to N (higher runs first; a running job's next\n"
    "tiles follow it at once). Prints priority=N.\n"
    "\n"
    "options:\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

static const char s_requeue_help[] =
    "usage: stf requeue JOB [--frames A-B] [options]\n"
    "\n"
    "Renders frames A-B of JOB again (default: all its frames): they count as not written, and\n"
    "a job that ended (done, failed or cancelled) is queued again, its message cleared; a\n"
    "running one starts over at its first unwritten frame. Prints state=queued or\n"
    "state=running and frames=A-B. An ended job whose frames to render a queued or running\n"
    "job writes to the same output is refused, exit 2, as its submit would be.\n"
    "\n"
    "options:\n"
    "  --frames A-B     the frames to render again (N = one frame); within the job's range\n"
    "  --timeout S      seconds to wait for the reply (default 10)\n";

/* pause, resume, priority and requeue: one CONTROL, one CONTROL_REPLY whose message is what
 * is printed (key=value lines; --json: the object the master built). */
static int s_control(const char *cmd, const char *help, int argc, char **argv, s_run *run)
{
    char err[512];
    proto_control_t m = {0};
    m.op = !strcmp(cmd, "pause") ? PROTO_CTL_PAUSE : !strcmp(cmd, "resume") ? PROTO_CTL_RESUME
           : !strcmp(cmd, "priority") ? PROTO_CTL_PRIORITY : PROTO_CTL_REQUEUE;
    m.all = 1;
    /* Our own arguments (priority's N, requeue's --frames) out; the rest are the common options
     * and JOB. N is the second word that is not an option or an option's value. */
    char **rest = xcalloc((size_t)argc + 1, sizeof *rest);
    int nrest = 0, words = 0, have_n = 0;
    for (int i = 0; i < argc; i++) {
        const char *a = argv[i];
        int value_opt = !strcmp(a, "--master") || !strcmp(a, "--timeout") ||
                        !strcmp(a, "--curve-key") || !strcmp(a, "--curve-server");
        if (i > 0 && m.op == PROTO_CTL_REQUEUE && !strcmp(a, "--frames")) {
            if (i + 1 >= argc) {
                free(rest);
                return s_usage_error(run, cmd, "--frames needs a value");
            }
            int first, last;
            if (args_option_frames("--frames", argv[++i], &first, &last, err, sizeof err)) {
                free(rest);
                return s_usage_error(run, cmd, err);
            }
            m.first = first;
            m.last = last;
            m.all = 0;
            continue;
        }
        if (i > 0 && value_opt && i + 1 < argc) {
            rest[nrest++] = argv[i++];
            rest[nrest++] = argv[i];
            continue;
        }
        int word = i > 0 && (a[0] != '-' || (a[1] >= '0' && a[1] <= '9'));
        if (word && ++words == 2 && m.op == PROTO_CTL_PRIORITY) {
            long n;
            /* submit --priority's words: one parser says what is wrong with a number. */
            if (args_option_int("N", a, INT32_MIN, INT32_MAX, &n, err, sizeof err)) {
                free(rest);
                return s_usage_error(run, cmd, err);
            }
            m.priority = (int32_t)n;
            have_n = 1;
            continue;
        }
        rest[nrest++] = argv[i];
    }
    s_opts o;
    int rc = s_simple_args(cmd, help, 1, 1, nrest, rest, &o, run);
    free(rest);
    if (rc) return rc < 0 ? -1 : 0;
    if (m.op == PROTO_CTL_PRIORITY && !have_n) return s_usage_error(run, cmd, "N is required");
    m.job = o.job;
    proto_buf_t req;
    proto_buf_init(&req);
    proto_reply_t r;
    rc = -1;
    if (proto_encode_control(&req, &m)) {
        s_fail(run, CLIENT_FAILED, "cannot encode CONTROL");
    } else if (!s_job_request(run, &o, proto_ctl_action(m.op), &req, PROTO_CONTROL_REPLY, &r)) {
        /* The message is "key=value key=value": lines, or one JSON object. */
        if (o.json) {
            json_control(stdout, o.job, r.message);
            fputc('\n', stdout);
        } else {
            char *kv = xstrdup(r.message);
            for (char *save = NULL, *t = strtok_r(kv, " ", &save); t; t = strtok_r(NULL, " ", &save))
                if (strchr(t, '=')) printf("%s\n", t);
            free(kv);
        }
        run->res->json_printed = o.json;
        proto_reply_free(&r);
        rc = 0;
    }
    proto_buf_free(&req);
    return rc;
}

static int s_cmd_pause(int argc, char **argv, s_run *run)
{
    return s_control("pause", s_pause_help, argc, argv, run);
}

static int s_cmd_resume(int argc, char **argv, s_run *run)
{
    return s_control("resume", s_resume_help, argc, argv, run);
}

static int s_cmd_priority(int argc, char **argv, s_run *run)
{
    return s_control("priority", s_priority_help, argc, argv, run);
}

static int s_cmd_requeue(int argc, char **argv, s_run *run)
{
    return s_control("requeue", s_requeue_help, argc, argv, run);
}

/* The client commands by name. */
static const struct {
    const char *name;
    int (*run)(int argc, char **argv, s_run *run);
} s_commands[] = {
    {"submit", s_cmd_submit}, {"status", s_cmd_status},   {"wait", s_cmd_wait},
    {"cancel", s_cmd_cancel}, {"workers", s_cmd_workers}, {"logs", s_cmd_logs},
    {"pause", s_cmd_pause},   {"resume", s_cmd_resume},   {"priority", s_cmd_priority},
    {"requeue", s_cmd_requeue},
};

int client_is_command(const char *cmd)
{
    for (size_t k = 0; k < sizeof s_commands / sizeof s_commands[0]; k++)
        if (strcmp(cmd, s_commands[k].name) == 0) return 1;
    return 0;
}

int client_run(const char *cmd, int argc, char **argv, client_exit_fn_t exit_code,
               client_result_t *res, char *err, size_t errlen)
{
    memset(res, 0, sizeof *res);
    err[0] = '\0';
    /* --json anywhere on the line, even after a bad option, asks for a JSON error. */
    for (int i = 1; i < argc; i++) res->json |= strcmp(argv[i], "--json") == 0;
    s_run run = {res, exit_code, err, errlen};
    for (size_t k = 0; k < sizeof s_commands / sizeof s_commands[0]; k++)
        if (strcmp(cmd, s_commands[k].name) == 0) return s_commands[k].run(argc, argv, &run);
    return s_fail(&run, CLIENT_BAD_REQUEST, "unknown command '%s' (see stf --help)", cmd);
}

void client_json_error(const client_result_t *res, const char *message, int exit_code)
{
    fputc('{', stdout);
    if (res->job) printf("\"job\":%llu,", (unsigned long long)res->job);
    fputs("\"error\":", stdout);
    json_str(stdout, message[0] ? message : "failed");
    printf(",\"exit\":%d}\n", exit_code);
    fflush(stdout);
}
