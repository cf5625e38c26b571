/* json.c: JSON output of jobs, workers and events for bin/stf --json and the HTTP API. */
#include "master/json.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "common/xalloc.h"

/* Length of the valid UTF-8 sequence at p (1..4), or 0 if it is not one. */
static int s_utf8_len(const unsigned char *p)
{
    unsigned c = p[0];
    int n;
    unsigned min;
    if (c < 0x80) return 1;
    if (c >= 0xc2 && c <= 0xdf) n = 2, min = 0x80;
    else if (c >= 0xe0 && c <= 0xef) n = 3, min = 0x800;
    else if (c >= 0xf0 && c <= 0xf4) n = 4, min = 0x10000;
    else return 0;
    unsigned cp = c & (0x3fu >> (n - 1));
    for (int k = 1; k < n; k++) {
        if ((p[k] & 0xc0) != 0x80) return 0;
        cp = (cp << 6) | (p[k] & 0x3fu);
    }
    if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;
    return n;
}

void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)(s ? s : ""); *p;) {
        unsigned c = *p;
        int n = s_utf8_len(p);
        if (n == 0) {
            fputs("\\ufffd", f);
            p++;
            continue;
        }
        if (n > 1) {
            fwrite(p, 1, (size_t)n, f);
        } else if (c == '"' || c == '\\') {
            fputc('\\', f);
            fputc((int)c, f);
        } else if (c == '\n') {
            fputs("\\n", f);
        } else if (c == '\r') {
            fputs("\\r", f);
        } else if (c == '\t') {
            fputs("\\t", f);
        } else if (c < 0x20 || c == 0x7f || c == '<' || c == '>' || c == '&') {
            /* <, > and & escaped too, so that JSON inside a page can never close a tag. */
            fprintf(f, "\\u%04x", c);
        } else {
            fputc((int)c, f);
        }
        p += n;
    }
    fputc('"', f);
}

void json_job(FILE *f, const proto_job_info_t *j)
{
    fprintf(f, "{\"id\":%llu,\"state\":\"%s\",\"frames_done\":%u,\"frames_total\":%u,"
               "\"frame\":%d,\"tiles_done\":%u,\"tiles_total\":%u,\"tiles_inflight\":%u,"
               "\"workers\":%u,\"eta\":",
            (unsigned long long)j->id, proto_job_state_name(j->state), j->frames_done,
            j->frames_total, j->frame, j->tiles_done, j->tiles_total, j->tiles_inflight,
            j->workers);
    if (j->eta >= 0) fprintf(f, "%.3f", j->eta);
    else fputs("null", f);
    fprintf(f, ",\"no_workers\":%s", j->eta == PROTO_ETA_NO_WORKERS ? "true" : "false");
    fprintf(f, ",\"priority\":%d,\"paused\":%s,\"output\":", j->priority,
            j->paused ? "true" : "false");
    json_str(f, j->output);
    fputs(",\"message\":", f);
    json_str(f, j->message);
    fputs(",\"scene\":", f);
    json_str(f, j->scene ? j->scene : "");
    fprintf(f, ",\"first\":%d,\"last\":%d,\"error\":", j->first, j->last);
    if (j->error >= 0) fprintf(f, "%.6g", j->error);
    else fputs("null", f);
    static const char *const names[3] = {"submitted", "started", "ended"};
    const double times[3] = {j->submitted, j->started, j->ended};
    for (int k = 0; k < 3; k++) {
        char iso[64];
        fprintf(f, ",\"%s\":", names[k]);
        if (times[k] > 0) {
            json_iso_time(times[k], iso, sizeof iso);
            fprintf(f, "\"%s\"", iso);
        } else {
            fputs("null", f);
        }
    }
    double elapsed = json_job_elapsed(j);
    if (elapsed >= 0) fprintf(f, ",\"elapsed\":%.3f", elapsed);
    else fputs(",\"elapsed\":null", f);
    fprintf(f, ",\"paused_seconds\":%.3f,\"after\":[", j->paused_s);
    for (uint32_t k = 0; k < j->nafter; k++)
        fprintf(f, "%s%llu", k ? "," : "", (unsigned long long)j->after[k]);
    fputs("]}", f);
}

double json_job_elapsed(const proto_job_info_t *j)
{
    if (!(j->started > 0)) return -1;
    double end = j->ended;
    if (!(end > 0)) {
        struct timespec ts;
        clock_gettime(CLOCK_REALTIME, &ts);
        end = (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
    }
    return end > j->started ? end - j->started : 0;
}

void json_worker(FILE *f, const proto_worker_info_t *w)
{
    fputs("{\"name\":", f);
    json_str(f, w->name);
    fprintf(f, ",\"pid\":%u,\"cores\":%u,\"threads\":%u,\"state\":\"%s\",\"tiles_done\":%llu,"
               "\"tiles_inflight\":%u,\"last_seen\":%.3f,\"failures\":%u",
            w->pid, w->cores, w->threads, proto_worker_state_name(w->state),
            (unsigned long long)w->tiles_done, w->tiles_inflight, w->last_seen, w->failures);
    /* The machine as its latest LOAD saw it (host "" before the first). */
    fputs(",\"host\":", f);
    json_str(f, w->host ? w->host : "");
    fprintf(f, ",\"load\":[%.2f,%.2f,%.2f],\"mem_free\":%llu,\"mem_total\":%llu}", w->load[0],
            w->load[1], w->load[2], (unsigned long long)w->mem_free,
            (unsigned long long)w->mem_total);
}

void json_iso_time(double unix_time, char *out, size_t outlen)
{
    time_t sec = (time_t)floor(unix_time);
    int ms = (int)((unix_time - (double)sec) * 1000.0);
    if (ms > 999) ms = 999;
    struct tm tm;
    if (!gmtime_r(&sec, &tm)) {
        snprintf(out, outlen, "?");
        return;
    }
    snprintf(out, outlen, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900, tm.tm_mon + 1,
             tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
}

void json_event(FILE *f, const proto_event_t *e)
{
    char t[64];
    json_iso_time(e->time, t, sizeof t);
    fprintf(f, "{\"seq\":%llu,\"time\":\"%s\",\"unix_time\":%.3f,\"event\":",
            (unsigned long long)e->seq, t, e->time);
    json_str(f, e->kind);
    fputs(",\"text\":", f);
    json_str(f, e->text);
    fputc('}', f);
}

void json_control(FILE *f, uint64_t job, const char *kv)
{
    fprintf(f, "{\"job\":%llu", (unsigned long long)job);
    char *copy = xstrdup(kv);
    for (char *save = NULL, *t = strtok_r(copy, " ", &save); t; t = strtok_r(NULL, " ", &save)) {
        char *eq = strchr(t, '=');
        if (!eq) continue;
        *eq = '\0';
        const char *v = eq + 1;
        fputc(',', f);
        json_str(f, t);
        fputc(':', f);
        char *end;
        long n = strtol(v, &end, 10);
        if (!strcmp(v, "yes") || !strcmp(v, "no")) fputs(v[0] == 'y' ? "true" : "false", f);
        else if (*v && !*end) fprintf(f, "%ld", n);
        else json_str(f, v);
    }
    free(copy);
    fputc('}', f);
}
