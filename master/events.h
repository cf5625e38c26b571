/* events.h: each job's log of what happened to it (submitted, started, frames written, tile
 * failures, workers lost, cancelled, done, failed), kept beside the job state for stf logs and
 * the dashboard. In memory; the interface is append/list/forget so that a durable store can
 * back it. */
#ifndef STF_EVENTS_H
#define STF_EVENTS_H
#include <stddef.h>
#include <stdint.h>
#include "protocol/proto.h"

#define EVENTS_MAX_PER_JOB 100000   /* past this, only the job's end is still recorded */

typedef struct events events_t;

events_t *events_new(void);
void events_free(events_t *ev);    /* NULL-safe */

/* Appends a copy of e (strings copied; e->seq is ignored and set to the job's next number).
 * Once a job holds EVENTS_MAX_PER_JOB events only its end (cancelled, done, failed) is still
 * appended, and the number left out is counted. */
void events_append(events_t *ev, uint64_t job, const proto_event_t *e);

/* The job's events numbered after .. after + max - 1 (borrowed: valid until the next append or
 * forget of that job) in *out, their count as the return value, and the job's total in *total
 * (0 for a job with none). */
size_t events_list(const events_t *ev, uint64_t job, uint32_t after, uint32_t max,
                   const proto_event_t **out, uint32_t *total);

/* Events left out of the job's log because it was full. */
uint64_t events_dropped(const events_t *ev, uint64_t job);

/* Forgets a job's events (when the scheduler forgets the job). */
void events_forget(events_t *ev, uint64_t job);

#endif
