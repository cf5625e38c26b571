/* clock.h: the monotonic clock that times frames, heartbeats, timeouts and waits. */
#ifndef STF_CLOCK_H
#define STF_CLOCK_H

/* Monotonic seconds (CLOCK_MONOTONIC), for timing and timeouts. */
double clock_now(void);

#endif
