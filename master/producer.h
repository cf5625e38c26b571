/* producer.h: the master's dynamics thread. For the running job it computes frames ahead in
 * order with one anim_t (as bin/stf render does) and encodes each FRAME message once, with its
 * FRAME_DELTA on the frame before for the workers that hold that one. */
#ifndef STF_PRODUCER_H
#define STF_PRODUCER_H
#include <stddef.h>
#include <stdint.h>
#include "common/scene.h"

#define PRODUCER_AHEAD 2    /* ready frames queued before the thread waits */

typedef struct producer producer_t;

/* Starts the thread. Returns NULL with a message if the thread or its wake-up pipe fails. */
producer_t *producer_new(char *err, size_t errlen);

/* Stops the thread and frees everything (NULL-safe). */
void producer_free(producer_t *p);

/* A file descriptor that becomes readable when a frame is ready (for zmq_poll); call
 * producer_pop until it returns 0, which also clears it. */
int producer_fd(const producer_t *p);

/* Switches to job (scene copied, frames first..last), discarding what was computed for any
 * other job. job 0 stops producing. */
void producer_start(producer_t *p, uint64_t job, const scene_t *s, int first, int last);

/* Takes the oldest ready frame of the current job. Returns 1 with *msg (malloc'd FRAME bytes,
 * the caller owns them) and *delta (malloc'd FRAME_DELTA bytes on frame - 1, or NULL when
 * there is none or it would not be shorter), or with *msg and *delta NULL and a message in err
 * when the frame could not be made (the job should fail); 0 if nothing is ready. */
int producer_pop(producer_t *p, uint64_t *job, int *frame, unsigned char **msg, size_t *len,
                 unsigned char **delta, size_t *delta_len, char *err, size_t errlen);

#endif
