/* tiles.c: the tile grid of a frame and the stitch of a tile into its frame. */
#include "common/tiles.h"
#include <string.h>

int tiles_count(int width, int height, int tile)
{
    if (tile <= 0 || width <= 0 || height <= 0) return 0;
    return ((width + tile - 1) / tile) * ((height + tile - 1) / tile);
}

tile_rect_t tiles_rect(int width, int height, int tile, int i)
{
    int tx = (width + tile - 1) / tile;
    tile_rect_t r;
    r.x0 = (i % tx) * tile;
    r.y0 = (i / tx) * tile;
    r.w = width - r.x0 < tile ? width - r.x0 : tile;
    r.h = height - r.y0 < tile ? height - r.y0 : tile;
    return r;
}

void tiles_blit(float *frame, int width, const float *tile_rgba, tile_rect_t r)
{
    for (int y = 0; y < r.h; y++)
        memcpy(frame + 4 * ((size_t)(r.y0 + y) * (size_t)width + (size_t)r.x0),
               tile_rgba + 4 * (size_t)y * (size_t)r.w, (size_t)r.w * 4 * sizeof(float));
}

void tiles_blit_channels(float *frame, int width, int fch, const float *tile, int tch, int c0,
                         tile_rect_t r)
{
    if (fch == tch) {
        for (int y = 0; y < r.h; y++)
            memcpy(frame + (size_t)fch * ((size_t)(r.y0 + y) * (size_t)width + (size_t)r.x0),
                   tile + (size_t)tch * (size_t)y * (size_t)r.w, (size_t)r.w * (size_t)fch * sizeof(float));
        return;
    }
    for (int y = 0; y < r.h; y++)
        for (int x = 0; x < r.w; x++)
            memcpy(frame + (size_t)fch * ((size_t)(r.y0 + y) * (size_t)width + (size_t)(r.x0 + x)),
                   tile + (size_t)tch * ((size_t)y * (size_t)r.w + (size_t)x) + c0,
                   (size_t)fch * sizeof(float));
}
