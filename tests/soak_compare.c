/* soak_compare.c: the fault soak's pixel check. For every image in DIR_A it reads the image of
 * the same name in DIR_B and compares their float RGBA bit for bit. Prints
 * "compare: N frames, M mismatched, K missing" (and the first mismatches); exit 0 when every
 * frame matches, 1 otherwise, 2 on a bad command line. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/image.h"

static int s_is_image(const char *name)
{
    size_t n = strlen(name);
    return name[0] != '.' && n > 4 && strcmp(name + n - 4, ".exr") == 0;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: soak_compare DIR_A DIR_B\n");
        return 2;
    }
    DIR *d = opendir(argv[1]);
    if (!d) {
        fprintf(stderr, "soak_compare: %s: cannot open\n", argv[1]);
        return 2;
    }
    long frames = 0, mismatched = 0, missing = 0;
    struct dirent *e;
    char err[512];
    while ((e = readdir(d))) {
        if (!s_is_image(e->d_name)) continue;
        char a[4096], b[4096];
        snprintf(a, sizeof a, "%s/%s", argv[1], e->d_name);
        snprintf(b, sizeof b, "%s/%s", argv[2], e->d_name);
        int wa, ha, wb, hb;
        float *pa = NULL, *pb = NULL;
        frames++;
        if (image_read(a, &wa, &ha, &pa, err, sizeof err) ||
            image_read(b, &wb, &hb, &pb, err, sizeof err)) {
            if (missing++ < 10) fprintf(stderr, "soak_compare: %s\n", err);
        } else if (wa != wb || ha != hb ||
                   memcmp(pa, pb, (size_t)wa * (size_t)ha * 4 * sizeof *pa) != 0) {
            if (mismatched++ < 10) fprintf(stderr, "soak_compare: %s differs from %s\n", a, b);
        }
        free(pa);
        free(pb);
    }
    closedir(d);
    printf("compare: %ld frames, %ld mismatched, %ld missing\n", frames, mismatched, missing);
    return mismatched || missing || frames == 0 ? 1 : 0;
}
