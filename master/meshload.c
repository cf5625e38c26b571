/* meshload.c: a scene's meshes from their files (meshload.h). */
#include "master/meshload.h"
#include "common/obj.h"
#include <stdio.h>

int meshload_scene(const scene_t *s, mesh_set_t *ms, char *err, size_t errlen)
{
    mesh_set_init(ms);
    for (int i = 0; i < SCENE_MAX_MESHES; i++) {
        if (!s->mesh[i].file[0]) continue;
        char why[1200], sec[16];
        scene_mesh_section(i, sec, sizeof sec);
        if (obj_read(s->mesh[i].file, &ms->m[i], why, sizeof why)) {
            /* The file's own position first, as a compiler's: FILE:LINE: message. */
            snprintf(err, errlen, "%s (%s.file)", why, sec);
            mesh_set_free(ms);
            return -1;
        }
        if (mesh_set_check(ms, why, sizeof why) ||
            mesh_place(&s->mesh[i], &ms->m[i], NULL, why, sizeof why)) {
            snprintf(err, errlen, "%s: %s", s->mesh[i].file, why);
            mesh_set_free(ms);
            return -1;
        }
    }
    return 0;
}
