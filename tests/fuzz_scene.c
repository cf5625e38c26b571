/* fuzz_scene.c: libFuzzer entry point for the scene parser: arbitrary text as a scene file and
 * as a --set assignment; a scene that loads and validates must survive its own wire form
 * (scene_to_ini, which the JOB message carries) unchanged. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include "common/scene.h"
#include "common/xalloc.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char err[512];
    char *text = xmalloc(size + 1);
    memcpy(text, data, size);
    text[size] = 0;
    scene_t s;
    scene_defaults(&s);
    if (scene_load_string(&s, text, "fuzz.ini", err, sizeof err) == 0 &&
        scene_validate(&s, err, sizeof err) == 0) {
        char *ini = scene_to_ini(&s);
        scene_t t;
        scene_defaults(&t);
        if (scene_load_string(&t, ini, "wire", err, sizeof err) || scene_validate(&t, err, sizeof err))
            abort();          /* a valid scene's wire form must load */
        char *again = scene_to_ini(&t);
        if (strcmp(ini, again) != 0) abort();   /* and mean the same scene */
        free(again);
        free(ini);
    }
    scene_defaults(&s);
    if (scene_set(&s, text, err, sizeof err) == 0) scene_validate(&s, err, sizeof err);
    free(text);
    return 0;
}
