/* tiles.h: how a frame is cut into tiles and stitched back; shared by the one-process renderer
 * and the master, so that both cut frames the same way. */
#ifndef STF_TILES_H
#define STF_TILES_H
#include <stddef.h>

typedef struct {
    int x0, y0, w, h;
} tile_rect_t;

/* Number of tiles of size `tile` covering a width x height image (row-major order). */
int tiles_count(int width, int height, int tile);

/* The rectangle of tile i (0 <= i < tiles_count); edge tiles are clipped to the image. */
tile_rect_t tiles_rect(int width, int height, int tile, int i);

/* Copies a w x h RGBA tile into a frame of the given width at (x0, y0). */
void tiles_blit(float *frame, int width, const float *tile_rgba, tile_rect_t r);

/* Copies channels [c0, c0 + fch) of each pixel of a w x h tile of tch channels into a frame
 * of fch channels per pixel and the given width at (x0, y0); c0 + fch <= tch. */
void tiles_blit_channels(float *frame, int width, int fch, const float *tile, int tch, int c0,
                         tile_rect_t r);

#endif
