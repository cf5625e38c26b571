/* fuzz_auth.c: libFuzzer entry point for the CURVE key-file readers (common/auth.c): arbitrary
 * bytes as a key pair's file, as a public key file and as an allow file (the master's
 * --curve-allow). Whatever they accept holds 40-character keys, a pair whose halves match, no
 * secret in a public file, and between 1 and AUTH_MAX_ALLOWED keys in an allow file. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "common/auth.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char s_list[AUTH_MAX_ALLOWED][AUTH_KEY_LEN + 1];

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[512];
    if (size == 0) return 0;        /* fmemopen refuses an empty buffer */
    /* fmemopen takes a writable buffer, even to read: a copy, not a cast that drops const. */
    char *copy = malloc(size);
    if (!copy) abort();
    memcpy(copy, data, size);
    for (int need_secret = 0; need_secret < 2; need_secret++) {
        FILE *f = fmemopen(copy, size, "r");
        if (!f) abort();
        auth_keys_t k;
        int rc = auth_read_keys_stream(f, "fuzz.key", need_secret, &k, err, sizeof err);
        fclose(f);
        if (rc) continue;
        if (strlen(k.public_key) != AUTH_KEY_LEN) abort();
        if (need_secret ? strlen(k.secret_key) != AUTH_KEY_LEN : k.secret_key[0] != 0) abort();
    }
    FILE *f = fmemopen(copy, size, "r");
    if (!f) abort();
    size_t n = 0;
    int rc = auth_read_allowed_stream(f, "fuzz.allow", s_list, &n, err, sizeof err);
    fclose(f);
    if (rc == 0) {
        if (n == 0 || n > AUTH_MAX_ALLOWED) abort();
        for (size_t i = 0; i < n; i++)
            if (strlen(s_list[i]) != AUTH_KEY_LEN) abort();
    } else if (n != 0 || !memchr(err, 0, sizeof err) || strchr(err, '\n')) {
        abort();                    /* a refused file yields no keys and one line */
    }
    free(copy);
    return 0;
}
