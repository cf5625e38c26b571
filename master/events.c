/* events.c: the in-memory job logs: one growable array of events per job, in seq order. */
#include "master/events.h"

#include <stdlib.h>
#include <string.h>

#include "common/xalloc.h"

typedef struct {
    proto_event_t *v;
    char **text;                /* text[i] holds v[i]'s worker and message, one after the other */
    size_t n, cap;
    uint64_t dropped;
} s_log;

/* logs[id - 1], as the scheduler keeps its jobs: ids are dense and never reused, and a
 * forgotten job leaves one NULL pointer behind. */
struct events {
    s_log **logs;
    size_t nlogs;
};

events_t *events_new(void)
{
    return xcalloc(1, sizeof(events_t));
}

static void s_log_free(s_log *l)
{
    if (!l) return;
    for (size_t i = 0; i < l->n; i++) free(l->text[i]);
    free(l->text);
    free(l->v);
    free(l);
}

void events_free(events_t *ev)
{
    if (!ev) return;
    for (size_t i = 0; i < ev->nlogs; i++) s_log_free(ev->logs[i]);
    free(ev->logs);
    free(ev);
}

static s_log *s_find(const events_t *ev, uint64_t job)
{
    return job >= 1 && job <= ev->nlogs ? ev->logs[job - 1] : NULL;
}

static s_log *s_get(events_t *ev, uint64_t job)
{
    if (job > ev->nlogs) {
        size_t n = ev->nlogs ? ev->nlogs : 16;
        while (n < job) n *= 2;
        ev->logs = xrealloc(ev->logs, n * sizeof *ev->logs);
        memset(ev->logs + ev->nlogs, 0, (n - ev->nlogs) * sizeof *ev->logs);
        ev->nlogs = n;
    }
    if (!ev->logs[job - 1]) ev->logs[job - 1] = xcalloc(1, sizeof(s_log));
    return ev->logs[job - 1];
}

void events_append(events_t *ev, uint64_t job, const proto_event_t *e)
{
    if (job == 0 || job > SIZE_MAX / 2) return;
    s_log *l = s_get(ev, job);
    int end = e->kind == PROTO_EV_CANCELLED || e->kind == PROTO_EV_DONE || e->kind == PROTO_EV_FAILED;
    if (l->n >= EVENTS_MAX_PER_JOB && !end) {
        l->dropped++;
        return;
    }
    if (l->n == l->cap) {
        l->cap = l->cap ? 2 * l->cap : 16;
        l->v = xrealloc(l->v, l->cap * sizeof *l->v);
        l->text = xrealloc(l->text, l->cap * sizeof *l->text);
    }
    const char *w = e->worker ? e->worker : "", *m = e->message ? e->message : "";
    size_t nw = strlen(w) + 1, nm = strlen(m) + 1;
    char *text = xmalloc(nw + nm);
    memcpy(text, w, nw);
    memcpy(text + nw, m, nm);
    proto_event_t *d = &l->v[l->n];
    *d = *e;
    d->worker = text;
    d->message = text + nw;
    l->text[l->n] = text;
    d->seq = (uint32_t)l->n++;
}

size_t events_list(const events_t *ev, uint64_t job, uint32_t after, uint32_t max,
                   const proto_event_t **out, uint32_t *total)
{
    const s_log *l = s_find(ev, job);
    *out = NULL;
    *total = l ? (uint32_t)l->n : 0;
    if (!l || after >= l->n) return 0;
    size_t n = l->n - after;
    if (n > max) n = max;
    *out = l->v + after;
    return n;
}

uint64_t events_dropped(const events_t *ev, uint64_t job)
{
    const s_log *l = s_find(ev, job);
    return l ? l->dropped : 0;
}

void events_forget(events_t *ev, uint64_t job)
{
    s_log *l = s_find(ev, job);
    if (!l) return;
    s_log_free(l);
    ev->logs[job - 1] = NULL;
}
