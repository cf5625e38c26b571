/* client.h: bin/stf's farm commands (submit, status, wait, cancel, workers, logs): requests to a
 * master over ZeroMQ, with key=value or JSON output for shell scripts. */
#ifndef STF_CLIENT_H
#define STF_CLIENT_H

/* Runs the client command cmd with argv[0] = cmd. Returns the exit code, or -1 if cmd is not
 * a client command. */
int client_main(const char *cmd, int argc, char **argv);

#endif
