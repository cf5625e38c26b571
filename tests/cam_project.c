/* cam_project.c: the Blender test's view of our camera (tests/e2e_blender.sh). Reads a scene
 * file as stf render does (scene_load, scene_validate) and prints, for each "x y z" line on
 * stdin, the pixel geom_camera_project puts that point at ("px py", x right and y down from the
 * image's top-left corner) or "behind". Exit 0, 1 on a bad scene or input line, 2 on a bad
 * command line. */
#include <stdio.h>

#include "common/scene.h"
#include "worker/geom.h"

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: cam_project SCENE.ini < POINTS (x y z a line)\n");
        return 2;
    }
    static scene_t s;
    char err[1024];
    scene_defaults(&s);
    if (scene_load(&s, argv[1], err, sizeof err) || scene_validate(&s, err, sizeof err)) {
        fprintf(stderr, "cam_project: %s\n", err);
        return 1;
    }
    geom_camera_t cam;
    geom_camera_init(&cam, &s);
    char line[256];
    for (long n = 1; fgets(line, sizeof line, stdin); n++) {
        vec3_t p;
        double px, py;
        if (sscanf(line, "%lf %lf %lf", &p.x, &p.y, &p.z) != 3) {
            fprintf(stderr, "cam_project: stdin:%ld: expected x y z\n", n);
            return 1;
        }
        if (geom_camera_project(&cam, p, &px, &py)) printf("%.6f %.6f\n", px, py);
        else printf("behind\n");
    }
    return ferror(stdin) || fflush(stdout) ? 1 : 0;
}
