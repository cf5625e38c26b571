/* image_oiio.cpp: the OpenImageIO shim behind image.h, the project's only C++ (apart from
 * benchmarks). It is built as a module of its own (bin/stf-oiio.so) that common/image.c loads on
 * first use, so that only the processes that touch an image pay OpenImageIO's start-up. Every
 * entry point catches all exceptions and reports them as -1 + message. */
#include "common/image_module.h"

extern "C" {
#include "common/xalloc.h"
}

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/deepdata.h>
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>


#include <algorithm>
#include <cctype>
#include <cstring>
#include <cerrno>
#include <climits>
#include <cstdlib>
#include <cstdio>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

using namespace OIIO;

namespace {

/* OpenImageIO and OpenEXR start thread pools of their own for a write. The frames are written
 * one at a time by processes whose cores are busy rendering, so their pools only add threads,
 * and threads alive at exit crashed LeakSanitizer's exit-time scan. */
struct s_single_threaded {
    s_single_threaded()
    {
        OIIO::attribute("threads", 1);
        OIIO::attribute("exr_threads", -1);
    }
} s_single_threaded_once;

enum s_format { S_FMT_NONE, S_FMT_EXR, S_FMT_PNG };

/* Copies "path: why" into err as one line: OIIO error text can span several lines, and callers
 * print err straight into a log line. */
void s_error(char *err, size_t errlen, const char *path, const std::string &why)
{
    if (!err || errlen == 0) return;
    std::string msg = std::string(path ? path : "(null)") + ": " + why;
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    std::replace(msg.begin(), msg.end(), '\r', ' ');
    while (!msg.empty() && msg.back() == ' ') msg.pop_back();
    std::snprintf(err, errlen, "%s", msg.c_str());
}

/* OIIO sometimes fails without text (e.g. an open() that only set errno); strerror is then the
 * best reason there is. */
std::string s_why(const std::string &oiio_msg, int saved_errno)
{
    if (!oiio_msg.empty()) return oiio_msg;
    if (saved_errno) return std::strerror(saved_errno);
    return "OpenImageIO failed without a message";
}

s_format s_format_of(const char *path)
{
    const char *dot = std::strrchr(path, '.');
    const char *slash = std::strrchr(path, '/');
    if (!dot || (slash && dot < slash)) return S_FMT_NONE;
    std::string ext(dot + 1);
    std::transform(ext.begin(), ext.end(), ext.begin(),
                   [](unsigned char c) { return (char)std::tolower(c); });
    if (ext == "exr") return S_FMT_EXR;
    if (ext == "png") return S_FMT_PNG;
    return S_FMT_NONE;
}

/* Turns the caller's linear, associated-alpha buffer into the pixels to hand to ImageOutput.
 * PNG stores straight alpha, so un-premultiply in float before the sRGB encode; leaving it to
 * the PNG writer would divide after 8-bit quantization and lose precision at low alpha.
 * "linear" -> "sRGB" resolves through OIIO's built-in colour config when no OCIO config is set
 * (checked on Debian 12's OIIO 2.4.7: 0.5 -> 0.7354, the sRGB OETF). */
bool s_encode_png(int w, int h, const float *rgba, ImageBuf &out, std::string &why)
{
    /* Wraps the caller's pixels without copying; unpremult writes to a new buffer. */
    ImageBuf src(ImageSpec(w, h, 4, TypeDesc::FLOAT), const_cast<float *>(rgba));
    ImageBuf straight;
    if (!ImageBufAlgo::unpremult(straight, src)) {
        why = straight.geterror();
        return false;
    }
    if (!ImageBufAlgo::colorconvert(out, straight, "linear", "sRGB", false)) {
        why = out.geterror();
        return false;
    }
    return true;
}

/* The ImageSpec of an 8-bit sRGB PNG with straight alpha, as image_write writes them. */
ImageSpec s_png_spec(int w, int h)
{
    ImageSpec spec(w, h, 4, TypeDesc::UINT8);
    spec.attribute("oiio:ColorSpace", "sRGB");
    spec.attribute("oiio:UnassociatedAlpha", 1);
    spec.alpha_channel = 3;
    spec.attribute("Software", "spacetime-farm");
    return spec;
}

void s_attr_int(ImageSpec &spec, const char *name, int v, bool as_text)
{
    if (as_text)
        spec.attribute(name, std::to_string(v));
    else
        spec.attribute(name, v);
}

void s_put_meta(ImageSpec &spec, const image_meta_t *meta, bool text)
{
    if (!meta) return;
    /* OIIO's PNG writer keeps only string attributes (as text chunks) and silently drops
     * ints and floats, so PNG gets the numbers as decimal text. */
    s_attr_int(spec, "stf:frame", meta->frame, text);
    s_attr_int(spec, "stf:spp", meta->spp, text);
    s_attr_int(spec, "stf:history", meta->history, text);
    if (text)
        spec.attribute("stf:seconds", Strutil::fmt::format("{:.9g}", meta->seconds));
    else
        spec.attribute("stf:seconds", (float)meta->seconds);
    if (meta->error >= 0) {
        if (text)
            spec.attribute("stf:error", Strutil::fmt::format("{:.9g}", meta->error));
        else
            spec.attribute("stf:error", (float)meta->error);
    }
    if (meta->target_error > 0) {
        /* stf:spp stays the scene's render.spp, which --skip-existing compares; an adaptive
         * frame's own samples are its mean. */
        if (text) {
            spec.attribute("stf:target_error", Strutil::fmt::format("{:.9g}", meta->target_error));
            spec.attribute("stf:spp_mean", Strutil::fmt::format("{:.9g}", meta->spp_mean));
        } else {
            spec.attribute("stf:target_error", (float)meta->target_error);
            spec.attribute("stf:spp_mean", (float)meta->spp_mean);
        }
    }
    if (meta->scene_name) spec.attribute("stf:scene", meta->scene_name);
    if (meta->scene_hash) spec.attribute("stf:scene_hash", meta->scene_hash);
}

/* Opens target with spec (the writer chosen by format name, because the temporary's name has no
 * image extension), runs write_fn on it and closes it. Returns 0, or -1 naming path. */
template <typename F>
int s_output(const char *target, const char *path, const char *format, const ImageSpec &spec,
             F write_fn, char *err, size_t errlen)
{
    auto out = ImageOutput::create(format);
    if (!out) {
        s_error(err, errlen, path, s_why(OIIO::geterror(), 0));
        return -1;
    }
    if (spec.deep && !out->supports("deepdata")) {
        s_error(err, errlen, path, std::string(format) + " cannot write deep images here");
        return -1;
    }
    errno = 0;
    if (!out->open(target, spec)) {
        int e = errno;
        s_error(err, errlen, path, s_why(out->geterror(), e));
        return -1;
    }
    errno = 0;
    bool ok = write_fn(*out);
    ok = out->close() && ok;
    if (!ok) {
        int e = errno;
        s_error(err, errlen, path, s_why(out->geterror(), e));
        return -1;
    }
    return 0;
}

/* image.deep: d as a scanline deep OpenEXR. Scanline, not tiled: Nuke reads only scanline
 * deep files. */
int s_write_deep(const char *target, const char *path, int w, int h, const image_deep_t *d,
                 const image_meta_t *meta, char *err, size_t errlen)
{
    if (!d->count || !d->samples) {
        s_error(err, errlen, path, "invalid deep image (no samples)");
        return -1;
    }
    ImageSpec spec(w, h, IMAGE_DEEP_CHANNELS, TypeDesc::FLOAT);
    spec.channelnames = {"R", "G", "B", "A", "Z", "ZBack"};
    /* Colour and alpha in half when the flat frame would be (image.exr_half); depths always in
     * float, as for the flat Z. */
    TypeDesc cf = meta && meta->exr_half ? TypeDesc::HALF : TypeDesc::FLOAT;
    spec.channelformats = {cf, cf, cf, cf, TypeDesc::FLOAT, TypeDesc::FLOAT};
    spec.alpha_channel = 3;
    spec.z_channel = 4;
    spec.deep = true;
    spec.attribute("compression", "zips");
    spec.attribute("oiio:ColorSpace", "linear");
    spec.attribute("Software", "spacetime-farm");
    s_put_meta(spec, meta, false);
    size_t npix = (size_t)w * (size_t)h;
    DeepData dd;
    dd.init(spec);
    std::vector<unsigned int> counts(d->count, d->count + npix);
    dd.set_all_samples(counts);
    const float *smp = d->samples;
    for (size_t p = 0; p < npix; p++)
        for (unsigned k = 0; k < d->count[p]; k++, smp += IMAGE_DEEP_CHANNELS)
            for (int c = 0; c < IMAGE_DEEP_CHANNELS; c++)
                dd.set_deep_value((int64_t)p, c, (int)k, smp[c]);
    return s_output(target, path, "openexr", spec,
                    [&](ImageOutput &out) { return out.write_deep_image(dd); }, err, errlen);
}

/* Writes the frame into the file named target, which image.c has created (a /proc/self/fd/N of
 * its temporary); path gives the format by its extension, and names the file in messages. */
int s_write(const char *target, const char *path, const image_frame_t *f, const image_meta_t *meta,
            char *err, size_t errlen)
{
    s_format fmt = s_format_of(path);
    if (fmt == S_FMT_NONE) {
        s_error(err, errlen, path, "unsupported image format (use .exr or .png)");
        return -1;
    }
    int w = f->w, h = f->h;
    if (w <= 0 || h <= 0 || (!f->rgba && !f->deep)) {
        s_error(err, errlen, path, "invalid image (need w > 0, h > 0 and pixels)");
        return -1;
    }
    const image_layers_t *layers = f->layers;
    int nx = layers ? layers->n : 0;
    if (nx < 0 || (nx > 0 && (!layers->names || !layers->pixels))) {
        s_error(err, errlen, path, "invalid extra channels");
        return -1;
    }
    if ((nx > 0 || f->deep) && fmt != S_FMT_EXR) {
        s_error(err, errlen, path, f->deep ? "a deep image needs an .exr file"
                                           : "extra channels need an .exr file");
        return -1;
    }
    if (f->deep) return s_write_deep(target, path, w, h, f->deep, meta, err, errlen);

    const float *pixels = f->rgba;
    ImageBuf encoded;
    std::vector<float> all;
    ImageSpec spec(w, h, 4 + nx, TypeDesc::FLOAT);
    if (fmt == S_FMT_EXR) {
        TypeDesc pf = meta && meta->exr_half ? TypeDesc::HALF : TypeDesc::FLOAT;
        spec.set_format(pf);
        if (nx > 0) {
            /* One interleaved buffer of R G B A and the layers, as the file holds them. */
            size_t npix = (size_t)w * (size_t)h, nc = 4 + (size_t)nx;
            all.resize(npix * nc);
            for (size_t i = 0; i < npix; i++) {
                std::memcpy(&all[i * nc], f->rgba + 4 * i, 4 * sizeof(float));
                std::memcpy(&all[i * nc + 4], layers->pixels + (size_t)nx * i, (size_t)nx * sizeof(float));
            }
            pixels = all.data();
            spec.channelnames.resize(nc);
            spec.channelformats.assign(nc, pf);
            spec.z_channel = -1;
            for (int c = 0; c < nx; c++) {
                spec.channelnames[4 + (size_t)c] = layers->names[c];
                /* Half keeps 11 bits: a depth of 100 would be off by 0.03. */
                if (!std::strcmp(layers->names[c], "Z")) {
                    spec.channelformats[4 + (size_t)c] = TypeDesc::FLOAT;
                    spec.z_channel = 4 + c;
                }
            }
        }
        spec.attribute("compression", "zip");
        spec.attribute("oiio:ColorSpace", "linear");
    } else {
        std::string why;
        if (!s_encode_png(w, h, f->rgba, encoded, why)) {
            s_error(err, errlen, path, s_why(why, 0));
            return -1;
        }
        pixels = static_cast<const float *>(encoded.localpixels());
        spec = s_png_spec(w, h);
    }
    spec.alpha_channel = 3;
    spec.attribute("Software", "spacetime-farm");
    s_put_meta(spec, meta, fmt == S_FMT_PNG);
    return s_output(target, path, fmt == S_FMT_EXR ? "openexr" : "png", spec,
                    [&](ImageOutput &out) { return out.write_image(TypeDesc::FLOAT, pixels); },
                    err, errlen);
}

/* Opens path for reading, with PNG alpha left straight so that reads give the stored values. */
std::unique_ptr<ImageInput> s_open(const char *path, char *err, size_t errlen)
{
    ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    errno = 0;
    auto in = ImageInput::open(path, &config);
    if (!in) s_error(err, errlen, path, s_why(OIIO::geterror(), errno));
    return in;
}

int s_read(const char *path, int *w, int *h, float **rgba, char *err, size_t errlen)
{
    auto in = s_open(path, err, errlen);
    if (!in) return -1;
    const ImageSpec &spec = in->spec();
    int nc = spec.nchannels;
    if (spec.width <= 0 || spec.height <= 0 || nc <= 0 || spec.depth > 1) {
        s_error(err, errlen, path, "not a 2D image with channels");
        return -1;
    }
    size_t npix = (size_t)spec.width * (size_t)spec.height;
    std::unique_ptr<float[]> raw(new float[npix * (size_t)nc]);
    if (!in->read_image(0, 0, 0, nc, TypeDesc::FLOAT, raw.get())) {
        s_error(err, errlen, path, s_why(in->geterror(), 0));
        return -1;
    }
    in->close();

    /* 2 channels is grey + alpha (PNG's LA); wider images keep their first four. */
    float *px = static_cast<float *>(xmalloc(npix * 4 * sizeof(float)));
    for (size_t i = 0; i < npix; i++) {
        const float *s = raw.get() + i * (size_t)nc;
        float *d = px + i * 4;
        if (nc <= 2) {
            d[0] = d[1] = d[2] = s[0];
            d[3] = nc == 2 ? s[1] : 1.0f;
        } else {
            d[0] = s[0];
            d[1] = s[1];
            d[2] = s[2];
            d[3] = nc >= 4 ? s[3] : 1.0f;
        }
    }
    *w = spec.width;
    *h = spec.height;
    *rgba = px;
    return 0;
}

int s_read_meta_int(const char *path, const char *name, int *value, char *err, size_t errlen)
{
    auto in = s_open(path, err, errlen);
    if (!in) return -1;
    /* An int attribute (EXR) or decimal text (PNG, see s_write) that is a whole int. */
    const ParamValue *p = in->spec().find_attribute(name);
    if (p && p->type() == TypeInt && p->nvalues() == 1) {
        *value = p->get_int();
        return 0;
    }
    if (p && p->type() == TypeString && p->nvalues() == 1) {
        std::string text = p->get_string();
        errno = 0;
        char *end = nullptr;
        long v = std::strtol(text.c_str(), &end, 10);
        if (!text.empty() && *end == '\0' && errno == 0 && v >= INT_MIN && v <= INT_MAX) {
            *value = (int)v;
            return 0;
        }
    }
    s_error(err, errlen, path, std::string("no int attribute \"") + name + "\"");
    return -1;
}

int s_downscale(int w, int h, const float *rgba, int max_edge, int *ow, int *oh, float **out,
                char *err, size_t errlen)
{
    const char *what = "preview";
    if (w <= 0 || h <= 0 || !rgba || max_edge <= 0) {
        s_error(err, errlen, what, "invalid image (need w > 0, h > 0, pixels and max_edge > 0)");
        return -1;
    }
    int nw = w, nh = h;
    if (w > max_edge || h > max_edge) {
        /* The long side becomes max_edge; the short one keeps the aspect, at least 1. */
        if (w >= h) {
            nw = max_edge;
            nh = std::max(1, (int)((long long)h * max_edge / w));
        } else {
            nh = max_edge;
            nw = std::max(1, (int)((long long)w * max_edge / h));
        }
    }
    float *px = static_cast<float *>(xmalloc((size_t)nw * (size_t)nh * 4 * sizeof(float)));
    if (nw == w && nh == h) {
        std::memcpy(px, rgba, (size_t)w * (size_t)h * 4 * sizeof(float));
    } else {
        /* Associated alpha filters correctly as it is. */
        ImageBuf src(ImageSpec(w, h, 4, TypeDesc::FLOAT), const_cast<float *>(rgba));
        ImageBuf dst(ImageSpec(nw, nh, 4, TypeDesc::FLOAT), px);
        if (!ImageBufAlgo::resize(dst, src, "", 0.0f, ROI(0, nw, 0, nh, 0, 1, 0, 4))) {
            s_error(err, errlen, what, s_why(dst.geterror(), 0));
            free(px);
            return -1;
        }
    }
    *ow = nw;
    *oh = nh;
    *out = px;
    return 0;
}

int s_png_memory(int w, int h, const float *rgba, unsigned char **png, size_t *len, char *err,
                 size_t errlen)
{
    const char *what = "PNG in memory";
    if (w <= 0 || h <= 0 || !rgba) {
        s_error(err, errlen, what, "invalid image (need w > 0, h > 0 and pixels)");
        return -1;
    }
    ImageBuf encoded;
    std::string why;
    if (!s_encode_png(w, h, rgba, encoded, why)) {
        s_error(err, errlen, what, s_why(why, 0));
        return -1;
    }
    auto out = ImageOutput::create("png");
    if (!out || !out->supports("ioproxy")) {
        s_error(err, errlen, what, out ? "the PNG writer cannot write to memory" : s_why(OIIO::geterror(), 0));
        return -1;
    }
    std::vector<unsigned char> bytes;
    Filesystem::IOVecOutput vec(bytes);
    out->set_ioproxy(&vec);
    bool ok = out->open("preview.png", s_png_spec(w, h)) &&
              out->write_image(TypeDesc::FLOAT, encoded.localpixels());
    ok = out->close() && ok;
    if (!ok || bytes.empty()) {
        s_error(err, errlen, what, s_why(out->geterror(), 0));
        return -1;
    }
    *png = static_cast<unsigned char *>(xmalloc(bytes.size()));
    std::memcpy(*png, bytes.data(), bytes.size());
    *len = bytes.size();
    return 0;
}

int s_read_meta_str(const char *path, const char *name, char *out, size_t outlen, char *err,
                    size_t errlen)
{
    auto in = s_open(path, err, errlen);
    if (!in) return -1;
    const ParamValue *p = in->spec().find_attribute(name);
    if (!p || p->type() != TypeString || p->nvalues() != 1) {
        s_error(err, errlen, path, std::string("no text attribute \"") + name + "\"");
        return -1;
    }
    std::string text = p->get_string();
    if (text.size() >= outlen) {
        s_error(err, errlen, path, std::string("attribute \"") + name + "\" is too long");
        return -1;
    }
    std::memcpy(out, text.c_str(), text.size() + 1);
    return 0;
}

} // namespace

static int s_api_downscale(int w, int h, const float *rgba, int max_edge, int *ow, int *oh,
                               float **out, char *err, size_t errlen)
{
    try {
        if (!ow || !oh || !out) {
            s_error(err, errlen, "preview", "null argument");
            return -1;
        }
        return s_downscale(w, h, rgba, max_edge, ow, oh, out, err, errlen);
    } catch (const std::exception &e) {
        s_error(err, errlen, "preview", std::string("OpenImageIO exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, "preview", "unknown exception in OpenImageIO");
    }
    return -1;
}

static int s_api_png_memory(int w, int h, const float *rgba, unsigned char **png, size_t *len,
                                char *err, size_t errlen)
{
    try {
        if (!png || !len) {
            s_error(err, errlen, "PNG in memory", "null argument");
            return -1;
        }
        return s_png_memory(w, h, rgba, png, len, err, errlen);
    } catch (const std::exception &e) {
        s_error(err, errlen, "PNG in memory", std::string("OpenImageIO exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, "PNG in memory", "unknown exception in OpenImageIO");
    }
    return -1;
}

static int s_api_read_meta_str(const char *path, const char *name, char *out, size_t outlen,
                                   char *err, size_t errlen)
{
    try {
        if (!path || !name || !out || outlen == 0) {
            s_error(err, errlen, path, "null argument");
            return -1;
        }
        return s_read_meta_str(path, name, out, outlen, err, errlen);
    } catch (const std::exception &e) {
        s_error(err, errlen, path, std::string("OpenImageIO exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, path, "unknown exception in OpenImageIO");
    }
    return -1;
}

static int s_api_write_to(const char *target, const char *path, const image_frame_t *f,
                          const image_meta_t *meta, char *err, size_t errlen)
{
    try {
        if (!path || !target || !f) {
            s_error(err, errlen, path, "no path or no frame");
            return -1;
        }
        return s_write(target, path, f, meta, err, errlen);
    } catch (const std::exception &e) {
        s_error(err, errlen, path, std::string("OpenImageIO exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, path, "unknown exception in OpenImageIO");
    }
    return -1;
}

static int s_api_read(const char *path, int *w, int *h, float **rgba, char *err,
                          size_t errlen)
{
    try {
        if (!path || !w || !h || !rgba) {
            s_error(err, errlen, path, "null argument");
            return -1;
        }
        return s_read(path, w, h, rgba, err, errlen);
    } catch (const std::exception &e) {
        s_error(err, errlen, path, std::string("OpenImageIO exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, path, "unknown exception in OpenImageIO");
    }
    return -1;
}

static int s_api_read_meta_int(const char *path, const char *name, int *value, char *err,
                                   size_t errlen)
{
    try {
        if (!path || !name || !value) {
            s_error(err, errlen, path, "null argument");
            return -1;
        }
        return s_read_meta_int(path, name, value, err, errlen);
    } catch (const std::exception &e) {
        s_error(err, errlen, path, std::string("OpenImageIO exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, path, "unknown exception in OpenImageIO");
    }
    return -1;
}

extern "C" __attribute__((visibility("default"))) const image_module_t image_module_v3 = {
    s_api_write_to, s_api_read, s_api_read_meta_int, s_api_read_meta_str, s_api_downscale,
    s_api_png_memory,
};
