/* auth.h: CURVE keys and authentication for the farm's sockets: key files (INI, libinih), and
 * a ZAP handler that lets only listed client keys connect to a CURVE master. */
#ifndef STF_AUTH_H
#define STF_AUTH_H
#include <stddef.h>
#include <stdio.h>

#define AUTH_KEY_LEN 40         /* a Z85 CURVE key, without its NUL */
#define AUTH_MAX_ALLOWED 4096   /* client keys one allow file may list */

/* A key file: "[curve]" with "public = Z85" and, in a key pair's file, "secret = Z85". */
typedef struct {
    char public_key[AUTH_KEY_LEN + 1];
    char secret_key[AUTH_KEY_LEN + 1];  /* "" when the file has only the public key */
} auth_keys_t;

/* Makes a new key pair and writes it to path (mode 0600, refusing to overwrite) and its
 * public half to path.pub. Returns 0 or -1 with a message. */
int auth_keygen(const char *path, char *err, size_t errlen);

/* Reads a key file. need_secret: the file must be a key pair (its public key the secret's);
 * else it must hold only a public key. Every key is checked to be valid Z85 of 32 bytes.
 * Returns 0 or -1 with "FILE:LINE: message" or "FILE: message". */
int auth_read_keys(const char *path, int need_secret, auth_keys_t *k, char *err, size_t errlen);

/* auth_read_keys on a file already open (path only names it in messages); the fuzzer's way in.
 * f is not closed. */
int auth_read_keys_stream(FILE *f, const char *path, int need_secret, auth_keys_t *k, char *err,
                          size_t errlen);

/* Reads an allow file already open (path only names it in messages): every "public = Z85"
 * under [curve] into list (room for AUTH_MAX_ALLOWED keys), their number into *n. A secret key,
 * another section or key, a bad key or no key at all is an error. f is not closed; the fuzzer's
 * way in to the allow-file reader of auth_zap_start. Returns 0 or -1 with "FILE:LINE: message"
 * or "FILE: message". */
int auth_read_allowed_stream(FILE *f, const char *path, char (*list)[AUTH_KEY_LEN + 1],
                             size_t *n, char *err, size_t errlen);

typedef struct auth_zap auth_zap_t;

#define AUTH_REFUSED_PREFIX "refused:"

/* For a message (a zmq_msg_t *) received on a socket whose ZAP handler is auth_zap_start's:
 * the Z85 public key of its sender if that key is not in the allow list (the master must then
 * refuse whatever it sent), or NULL for an allowed sender. */
const char *auth_refused_key(void *msg);

/* Starts a ZAP handler in ctx (before any CURVE server socket of ctx binds) that accepts the
 * CURVE clients whose public keys allow_path lists: "public = Z85" lines under [curve], so
 * that concatenated .pub files make an allow file (a secret key in it is an error). A key not
 * listed is let through the handshake marked as refused (auth_refused_key), so that the
 * master can log who it refused and answer why. Returns NULL with a message, and *bad_file set if the file was at fault
 * rather than the handler's start. */
auth_zap_t *auth_zap_start(void *ctx, const char *allow_path, int *bad_file, char *err,
                         size_t errlen);

/* The number of client keys the handler accepts. */
size_t auth_zap_count(const auth_zap_t *z);

/* Non-zero once the handler has stopped on a socket error (no CURVE client can then get in);
 * 0 for NULL. */
int auth_zap_failed(auth_zap_t *z);

/* Stops the handler and frees it (NULL-safe); call before zmq_ctx_term. */
void auth_zap_stop(auth_zap_t *z);

/* The handshake watcher of a worker or client: fed every monitor event of its DEALER, it says
 * when the connection to the master failed for authentication, with what to check. */
typedef struct {
    int curve;              /* this side uses CURVE */
    int connected;          /* CONNECTED seen, no handshake result yet */
    int failures;           /* handshakes broken off in a row */
} auth_watch_t;

#define AUTH_WATCH_TRIES 3      /* handshakes broken off without a reason before we say so */

/* Feeds one event (ZMQ_EVENT_* and its value, see transport_event_t). Returns 1 with a
 * one-line "authentication failed: why; check ..." in msg when the event shows the master
 * refused us or the handshake cannot succeed, else 0. */
int auth_watch_event(auth_watch_t *w, int event, unsigned value, char *msg, size_t msglen);

#endif
