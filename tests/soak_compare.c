/* soak_compare.c: the fault soak's pixel check. For each pair DIR_A DIR_B it reads every image
 * of DIR_A and the image of the same name in DIR_B and compares their float RGBA bit for bit,
 * printing "compare DIR_A: N frames, M mismatched, K missing" (and the first mismatches on
 * stderr). One process checks every job of a soak, since each start loads OpenImageIO. Exit 0
 * when every frame of every pair matches (and each DIR_A has one), 1 otherwise, 2 on a bad
 * command line. */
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

/* One pair; returns 0 if every frame matched, 1 if not, 2 if DIR_A cannot be read. */
static int s_compare(const char *dir_a, const char *dir_b)
{
    DIR *d = opendir(dir_a);
    if (!d) {
        fprintf(stderr, "soak_compare: %s: cannot open\n", dir_a);
        return 2;
    }
    long frames = 0, mismatched = 0, missing = 0;
    struct dirent *e;
    char err[512];
    while ((e = readdir(d))) {
        if (!s_is_image(e->d_name)) continue;
        char a[4096], b[4096];
        snprintf(a, sizeof a, "%s/%s", dir_a, e->d_name);
        snprintf(b, sizeof b, "%s/%s", dir_b, e->d_name);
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
    printf("compare %s: %ld frames, %ld mismatched, %ld missing\n", dir_a, frames, mismatched,
           missing);
    return mismatched || missing || frames == 0 ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc < 3 || argc % 2 == 0) {
        fprintf(stderr, "usage: soak_compare DIR_A DIR_B [DIR_A DIR_B]...\n");
        return 2;
    }
    int worst = 0;
    for (int i = 1; i + 1 < argc; i += 2) {
        int rc = s_compare(argv[i], argv[i + 1]);
        if (rc > worst) worst = rc;
    }
    fflush(stdout);
    return worst;
}
