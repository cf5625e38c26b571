/* args.h: strict parsing of command-line values (whole numbers, frame ranges) shared by every
 * program, master and worker alike. */
#ifndef STF_ARGS_H
#define STF_ARGS_H
#include <stddef.h>

/* The largest frame number, as anim.last allows: frame counters never come near overflow. */
#define ARGS_MAX_FRAME 1000000

/* A macro's value as a string literal, for --help texts that quote a limit defined elsewhere. */
#define ARGS_STR(x) ARGS_STR_(x)
#define ARGS_STR_(x) #x

/* Strict integer parse of a whole string within [lo, hi]. Returns 0 or -1. */
int args_parse_int(const char *text, long lo, long hi, long *out);

/* args_parse_int of option opt's value text, with the message every program gives: returns 0,
 * or -1 with "OPT TEXT: expected an integer in LO..HI" in err ("OPT TEXT: out of range,
 * expected ..." when TEXT is a whole number outside the range). */
int args_option_int(const char *opt, const char *text, long lo, long hi, long *out, char *err,
                    size_t errlen);

/* "unknown option 'OPT'" into err, with " (did you mean --X?)" when one of known (a
 * NULL-ended list of a command's options) is within two edits of OPT, or the only one that
 * OPT (4 or more characters) begins. */
void args_unknown_option(const char *opt, const char *const *known, char *err, size_t errlen);

/* Parses "A-B" or "N" into a frame range, 0 <= A <= B <= ARGS_MAX_FRAME. Returns 0 or -1. */
int args_parse_frames(const char *text, int *first, int *last);

/* args_parse_frames for option opt, with what is wrong in err: "OPT TEXT: frame N: out of
 * range, expected an integer in 0..ARGS_MAX_FRAME" (args_option_int's words), "...: A is after
 * B", or "...: expected A-B or N". Returns 0 or -1. */
int args_option_frames(const char *opt, const char *text, int *first, int *last, char *err,
                       size_t errlen);

/* The longest frame list (its text) a job may carry. */
#define ARGS_MAX_FRAME_LIST 4096

/* Parses a frame list: comma-separated items "N", "A-B" or "A-BxS" (A, A+S, ... up to B; S >= 1),
 * as render farms write them ("1-48x4", "1,5,9", "1-10,20-30x2"), each frame in
 * 0..ARGS_MAX_FRAME, A <= B. Fills the range of the frames it holds (*first the smallest,
 * *last the largest) and, in list (listlen >= ARGS_MAX_FRAME_LIST + 1), its canonical text:
 * "" when the frames are every one of first..last (a plain range needs no list), else the
 * items without blanks. Returns 0, or -1 with "expected ..." in err. */
int args_parse_frame_list(const char *text, int *first, int *last, char *list, size_t listlen,
                          char *err, size_t errlen);

/* 1 if frame is in the canonical list from args_parse_frame_list ("" or NULL: every frame),
 * else 0. It reads the whole list: a loop over a job's frames takes an args_frame_set_t. */
int args_frame_in_list(const char *list, int frame);

/* The frames of first..last that a canonical list holds, for a test per frame that does not
 * read the list again: built in time linear in the frames its items name, so that a list of
 * many items over a long range costs no more than its frames (testing every frame against the
 * list's text cost frames x items, seconds for a 4 kB list). */
typedef struct {
    int first, last;
    long n;                     /* the frames of first..last in the list */
    unsigned char *in;          /* in[f - first] = 1 when frame f is in it; NULL: every frame */
} args_frame_set_t;

/* Fills fs from a canonical list ("" or NULL: every frame of first..last); an item that
 * args_parse_frame_list would refuse holds no frame, as for args_frame_in_list. */
void args_frame_set_init(args_frame_set_t *fs, const char *list, int first, int last);
/* 1 if frame is in the set (0 outside first..last). */
int args_frame_set_has(const args_frame_set_t *fs, int frame);
void args_frame_set_free(args_frame_set_t *fs);

/* The frame numbers (%d conversions; "%%" is none) in a pattern that args_check_pattern took. */
int args_pattern_frames(const char *p);

/* Checks a path pattern (frame outputs, gas.particles): at most one printf integer conversion
 * (%d, %04d, ...) and otherwise only "%%", not empty, and no '#' unless there is a frame
 * number (a #### run gets the %04d form of the pattern as a hint). Returns 0 or -1 with
 * "pattern 'P': why" in err. */
int args_check_pattern(const char *pattern, char *err, size_t errlen);

/* Formats a checked pattern for a frame into out. Returns 0, or -1 if it does not fit. */
int args_format_frame(const char *pattern, int frame, char *out, size_t outlen);

#endif
