/* client.h: bin/stf's farm commands (submit, status, wait, cancel, workers, logs): requests to a
 * master over ZeroMQ, with key=value or JSON output for shell scripts. */
#ifndef STF_CLIENT_H
#define STF_CLIENT_H
#include <stddef.h>
#include <stdint.h>

/* How a client command ended, as far as a script cares: bin/stf's main turns it into the exit
 * code (the mapping lives there, nothing here picks a number). */
typedef enum {
    CLIENT_OK,              /* done as asked (or --help); a waited-for job is done */
    CLIENT_FAILED,          /* a runtime failure: transport, a bad reply, a CURVE refusal, a
                             * cancel the master refused (the job already ended) */
    CLIENT_BAD_REQUEST,     /* a bad command line, scene, output, endpoint or key file, found
                             * here (nothing was sent) or by the master (no job was made) */
    CLIENT_JOB_FAILED,      /* wait, submit --wait: the job ended failed */
    CLIENT_JOB_CANCELLED,   /* wait, submit --wait: the job ended cancelled */
    CLIENT_NO_REPLY,        /* the master did not answer in time */
    CLIENT_WAIT_TIMEOUT,    /* wait --timeout: the master answers, the job did not end in time */
    CLIENT_UNKNOWN_JOB      /* the master knows no job of that id */
} client_outcome_t;

/* What a command reports besides its message, for the main's exit code and --json. */
typedef struct {
    client_outcome_t outcome;
    int json;               /* --json was on the command line (anywhere, even after a bad option) */
    int json_printed;       /* a JSON document is on stdout already */
    uint64_t job;           /* the job the command concerns, 0 = none */
} client_result_t;

/* The main's mapping from an outcome to the process exit code; client_run reports it as the
 * "exit" field of the JSON document that ends wait and submit --wait. */
typedef int (*client_exit_fn_t)(client_outcome_t outcome);

/* 1 if cmd names a client command (submit, status, wait, cancel, workers, logs), else 0. */
int client_is_command(const char *cmd);

/* Runs client command cmd with argv[0] = cmd, filling *res. Returns 0 with res->outcome
 * CLIENT_OK, or CLIENT_JOB_CANCELLED for a waited-for job that was cancelled (its end is on
 * stdout; it is not an error); otherwise -1 with a one-line message in err and why in
 * res->outcome. */
int client_run(const char *cmd, int argc, char **argv, client_exit_fn_t exit_code,
               client_result_t *res, char *err, size_t errlen);

/* --json: a command that failed without printing a document (res->json_printed 0) prints one
 * on stdout, {"job":ID,"error":MESSAGE,"exit":CODE} ("job" only when res->job is set). */
void client_json_error(const client_result_t *res, const char *message, int exit_code);

#endif
