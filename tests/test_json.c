/* test_json.c: json_str, the one escaper of every string the JSON API and --json print (job
 * outputs, messages, worker names, event texts: anything a user or a path may hold). Exact
 * outputs for quotes, backslashes, every control character, DEL, invalid UTF-8 (stray
 * continuation bytes, overlong forms, surrogates, sequences cut short, bytes past U+10FFFF) and
 * markup ("</script>", "<!--", "&"); then 20,000 random byte strings, whose output must be valid
 * UTF-8 with no raw control byte, '<', '>' or '&', and must decode back to the input wherever the
 * input was valid UTF-8. */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "master/json.h"

/* json_str(s) as a malloc'd string. */
static char *s_json(const char *s)
{
    char *out = NULL;
    size_t len = 0;
    FILE *f = open_memstream(&out, &len);
    assert_non_null(f);
    json_str(f, s);
    assert_int_equal(fclose(f), 0);
    return out;
}

static void s_expect(const char *in, const char *want)
{
    char *got = s_json(in);
    assert_string_equal(got, want);
    free(got);
}

static void test_exact(void **st)
{
    (void)st;
    s_expect(NULL, "\"\"");
    s_expect("", "\"\"");
    s_expect("plain /path/f_0001.exr", "\"plain /path/f_0001.exr\"");
    s_expect("a\"b\\c", "\"a\\\"b\\\\c\"");
    s_expect("\n\r\t", "\"\\n\\r\\t\"");
    s_expect("\x01\x08\x0b\x0c\x1f\x7f", "\"\\u0001\\u0008\\u000b\\u000c\\u001f\\u007f\"");
    s_expect("</script><script>alert(1)</script>",
             "\"\\u003c/script\\u003e\\u003cscript\\u003ealert(1)\\u003c/script\\u003e\"");
    s_expect("<!-- & -->", "\"\\u003c!-- \\u0026 --\\u003e\"");
    s_expect("\xc3\xa9\xe2\x82\xac\xf0\x9d\x84\x9e", "\"\xc3\xa9\xe2\x82\xac\xf0\x9d\x84\x9e\"");  /* é € 𝄞 */
    s_expect("\xf4\x8f\xbf\xbf", "\"\xf4\x8f\xbf\xbf\"");                  /* U+10FFFF, the last */
    s_expect("\x80", "\"\\ufffd\"");                                        /* stray continuation */
    s_expect("\xff\xfe", "\"\\ufffd\\ufffd\"");
    s_expect("\xc0\xaf", "\"\\ufffd\\ufffd\"");                            /* overlong '/' */
    s_expect("\xe0\x80\xaf", "\"\\ufffd\\ufffd\\ufffd\"");                 /* overlong, 3 bytes */
    s_expect("\xed\xa0\x80", "\"\\ufffd\\ufffd\\ufffd\"");                 /* a surrogate, U+D800 */
    s_expect("\xf4\x90\x80\x80", "\"\\ufffd\\ufffd\\ufffd\\ufffd\"");      /* past U+10FFFF */
    s_expect("ab\xe2\x82", "\"ab\\ufffd\\ufffd\"");                        /* cut short at the end */
    s_expect("\xe2\x82z", "\"\\ufffd\\ufffdz\"");                          /* cut short mid-string */
}

/* Decodes a JSON string literal made by json_str (only the escapes it makes) into out; returns
 * its length, or -1 if it is not one. */
static long s_decode(const char *j, char *out)
{
    size_t n = strlen(j), k = 0;
    if (n < 2 || j[0] != '"' || j[n - 1] != '"') return -1;
    for (size_t i = 1; i + 1 < n; i++) {
        if (j[i] != '\\') {
            out[k++] = j[i];
            continue;
        }
        char c = j[++i];
        if (c == 'n') out[k++] = '\n';
        else if (c == 'r') out[k++] = '\r';
        else if (c == 't') out[k++] = '\t';
        else if (c == '"' || c == '\\') out[k++] = c;
        else if (c == 'u') {
            unsigned v;
            if (sscanf(j + i + 1, "%4x", &v) != 1) return -1;
            i += 4;
            if (v == 0xfffd) {
                memcpy(out + k, "\xef\xbf\xbd", 3);
                k += 3;
            } else {
                if (v >= 0x80) return -1;
                out[k++] = (char)v;
            }
        } else {
            return -1;
        }
    }
    out[k] = 0;
    return (long)k;
}

/* 1 if s[0..n) is valid UTF-8 (no overlong forms, surrogates or values past U+10FFFF). */
static int s_valid_utf8(const unsigned char *s, size_t n)
{
    for (size_t i = 0; i < n;) {
        unsigned c = s[i], cp, len, min;
        if (c < 0x80) { i++; continue; }
        if (c >= 0xc2 && c <= 0xdf) len = 2, min = 0x80;
        else if (c >= 0xe0 && c <= 0xef) len = 3, min = 0x800;
        else if (c >= 0xf0 && c <= 0xf4) len = 4, min = 0x10000;
        else return 0;
        if (i + len > n) return 0;
        cp = c & (0x3fu >> (len - 1));
        for (unsigned k = 1; k < len; k++) {
            if ((s[i + k] & 0xc0) != 0x80) return 0;
            cp = (cp << 6) | (s[i + k] & 0x3fu);
        }
        if (cp < min || cp > 0x10ffff || (cp >= 0xd800 && cp <= 0xdfff)) return 0;
        i += len;
    }
    return 1;
}

static void test_random(void **st)
{
    (void)st;
    unsigned seed = 12345;
    char in[64], back[64 * 3 + 1];
    int valid_seen = 0;
    for (int t = 0; t < 20000; t++) {
        size_t n = (size_t)(t % 40);
        for (size_t i = 0; i < n; i++) {
            seed = seed * 1103515245u + 12345u;
            unsigned r = (seed >> 8) & 0xff;
            /* Mostly printable and markup, some control bytes and UTF-8 lead/continuation bytes. */
            unsigned b = r % 3 == 0 ? (unsigned char)"<>&\"\\/\n\x01\x7f"[r % 9]
                         : r % 3 == 1 ? 0x20 + r % 95 : r;
            in[i] = (char)b;
            if (!in[i]) in[i] = 'x';
        }
        in[n] = 0;
        char *j = s_json(in);
        size_t jn = strlen(j);
        assert_true(s_valid_utf8((const unsigned char *)j, jn));
        for (size_t i = 0; i < jn; i++) {
            unsigned char c = (unsigned char)j[i];
            assert_false(c < 0x20 || c == 0x7f || c == '<' || c == '>' || c == '&');
        }
        long k = s_decode(j, back);
        assert_true(k >= 0);
        if (s_valid_utf8((const unsigned char *)in, n)) {
            valid_seen++;
            assert_int_equal((size_t)k, n);
            assert_memory_equal(back, in, n);
        }
        free(j);
    }
    assert_true(valid_seen > 1000);   /* the round trip was checked, not only the escaping */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_exact),
        cmocka_unit_test(test_random),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
