/* json.h: the JSON forms of jobs, workers and job events, one writer for bin/stf's --json and
 * the master's HTTP API, so both give the same fields. */
#ifndef STF_JSON_H
#define STF_JSON_H
#include <stdio.h>
#include "protocol/proto.h"

/* s as a JSON string; bytes that are not UTF-8 (paths may be anything) become U+FFFD, so the
 * output always parses. */
void json_str(FILE *f, const char *s);

/* {"id":..,"state":"running","frames_done":..,"frames_total":..,"frame":..,"tiles_done":..,
 * "tiles_total":..,"tiles_inflight":..,"workers":..,"eta":SECONDS|null,"priority":..,
 * "output":"..","message":"..","scene":"..","first":..,"last":..,"submitted":ISO|null,
 * "started":ISO|null,"ended":ISO|null,"elapsed":SECONDS|null,"paused_seconds":SECONDS,
 * "after":[ID,...]}: elapsed is wall time since the start, paused_seconds the part of it the
 * job was paused, after the jobs its submit --after named */
void json_job(FILE *f, const proto_job_info_t *j);

/* Seconds from the job's start to its end, or to now while it runs (wall time: its pauses
 * included, paused_s says how much); negative before it starts. */
double json_job_elapsed(const proto_job_info_t *j);

/* {"name":"..","pid":..,"cores":..,"threads":..,"state":"idle|busy|lost","tiles_done":..,
 * "tiles_inflight":..,"last_seen":SECONDS_AGO,"failures":..} */
void json_worker(FILE *f, const proto_worker_info_t *w);

/* {"seq":..,"time":"ISO-8601 UTC","unix_time":..,"event":"frame","text":".."} */
void json_event(FILE *f, const proto_event_t *e);

/* The UTC ISO-8601 form of a Unix time, with milliseconds ("2026-12-15T09:29:11.549Z"). */
void json_iso_time(double unix_time, char *out, size_t outlen);

/* A job control's answer, {"job":ID,KEY:VALUE...}, from the master's "key=value key=value"
 * (stf pause --json and POST /api/jobs/ID/pause alike): yes and no as true and false, whole
 * numbers as numbers, the rest as strings. */
void json_control(FILE *f, uint64_t job, const char *kv);

#endif
