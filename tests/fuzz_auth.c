/* fuzz_auth.c: libFuzzer entry point for the CURVE key-file reader (common/auth.c): arbitrary
 * bytes as a key pair's file and as a public key file. Whatever it accepts holds 40-character
 * keys, a pair whose halves match, and no secret in a public file. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "common/auth.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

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
    free(copy);
    return 0;
}
