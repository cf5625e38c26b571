/* obj_tinyobj.cpp: the OBJ reader behind obj.h. tinyobjloader parses; a first pass of our own
 * checks each vertex and face line, because tinyobjloader reads "v 1 x 0" as 0 and reports an
 * index out of range only as a warning, and a user needs the line of the mistake. Every entry
 * point catches all exceptions and reports them as -1 + message. */
#include "common/obj.h"

extern "C" {
#include "common/xalloc.h"
}

#include <tiny_obj_loader.h>

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

/* One whitespace-separated token of line at *pos, or "" at its end. */
std::string s_token(const std::string &line, size_t *pos)
{
    size_t a = line.find_first_not_of(" \t\r", *pos);
    if (a == std::string::npos) {
        *pos = line.size();
        return "";
    }
    size_t b = line.find_first_of(" \t\r", a);
    if (b == std::string::npos) b = line.size();
    *pos = b;
    return line.substr(a, b - a);
}

/* A number as tinyobjloader's own parser reads it: sign, digits, point, exponent. strtod also
 * takes hex (0x1), inf and nan, which tinyobjloader reads as 0: those are refused here. */
bool s_number(const std::string &t, double *v)
{
    if (t.empty() || t.find_first_not_of("0123456789+-.eE") != std::string::npos) return false;
    errno = 0;
    char *end;
    *v = std::strtod(t.c_str(), &end);
    return *end == '\0' && std::isfinite(*v);
}

/* A face's vertex reference: v, v/vt, v//vn or v/vt/vn; v is 1..nv or -nv..-1. */
bool s_face_ref(const std::string &t, long nv, std::string *why)
{
    size_t slash = t.find('/');
    std::string v = t.substr(0, slash);
    char *end;
    errno = 0;
    long i = v.empty() ? 0 : std::strtol(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || errno) {
        *why = "malformed vertex reference '" + t + "' in a face";
        return false;
    }
    if (i == 0 || i > nv || i < -nv) {
        *why = "face refers to vertex " + std::to_string(i) + ", but " + std::to_string(nv) +
               " vertices are defined before it";
        return false;
    }
    return true;
}

/* The first pass: every v and f line well-formed, every face index defined before its face
 * (as OBJ requires). Returns 0, or the line number of the first mistake with *why. */
long s_check_lines(std::istream &in, std::string *why, long *nv_out, long *nf_out)
{
    std::string line;
    long no = 0, nv = 0, nf = 0;
    while (std::getline(in, line)) {
        no++;
        size_t pos = 0;
        std::string key = s_token(line, &pos);
        /* OBJ joins a line ending in a backslash with the next; tinyobjloader does not, so such
         * a line is refused rather than misread. */
        if (!line.empty() && (line.back() == '\\' || (line.size() > 1 && line.back() == '\r' &&
                                                       line[line.size() - 2] == '\\'))) {
            *why = "line continuations (a trailing \\) are not supported";
            return no;
        }
        if (key == "v") {
            double c[4];
            int n = 0;
            for (std::string t; !(t = s_token(line, &pos)).empty(); n++) {
                if (n >= 4 || !s_number(t, &c[n])) {
                    *why = n >= 4 ? std::string("a vertex has more than 4 numbers")
                                  : "malformed or non-finite number '" + t + "' in a vertex";
                    return no;
                }
            }
            if (n < 3) {
                *why = "a vertex needs x y z, got " + std::to_string(n) + " number(s)";
                return no;
            }
            if (++nv > (long)MESH_MAX_VERTICES) {
                *why = "more than " + std::to_string(MESH_MAX_VERTICES) + " vertices (MESH_MAX_VERTICES)";
                return no;
            }
        } else if (key == "f") {
            int n = 0;
            for (std::string t; !(t = s_token(line, &pos)).empty(); n++)
                if (!s_face_ref(t, nv, why)) return no;
            if (n < 3) {
                *why = "a face needs at least 3 vertices, got " + std::to_string(n);
                return no;
            }
            nf += n - 2;
            if (nf > (long)MESH_MAX_TRIANGLES) {
                *why = "more than " + std::to_string(MESH_MAX_TRIANGLES) + " triangles (MESH_MAX_TRIANGLES)";
                return no;
            }
        }
    }
    *nv_out = nv;
    *nf_out = nf;
    return 0;
}

/* "path: msg" as one line. */
void s_error(char *err, size_t errlen, const char *path, long line, const std::string &msg)
{
    if (!err || !errlen) return;
    std::string m = msg;
    for (char &c : m)
        if (c == '\n' || c == '\r') c = ' ';
    while (!m.empty() && (m.back() == ' ' || m.back() == '.')) m.pop_back();
    if (line > 0) std::snprintf(err, errlen, "%s:%ld: %s", path, line, m.c_str());
    else std::snprintf(err, errlen, "%s: %s", path, m.c_str());
}

int s_read(const char *path, mesh_t *m, char *err, size_t errlen)
{
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode)) {
        s_error(err, errlen, path, 0, "is a directory, not an OBJ file");
        return -1;
    }
    /* The whole file is read into memory: a device (/dev/zero) or a file larger than any
     * within the vertex and triangle limits could need is refused before a byte is read. */
    if (stat(path, &st) == 0 && !S_ISREG(st.st_mode)) {
        s_error(err, errlen, path, 0, "not a regular file");
        return -1;
    }
    if (stat(path, &st) == 0 && (uint64_t)st.st_size > OBJ_MAX_FILE) {
        s_error(err, errlen, path, 0, std::to_string((uint64_t)st.st_size) + " bytes, more than the " +
                std::to_string(OBJ_MAX_FILE) + " an OBJ within the mesh limits needs (OBJ_MAX_FILE)");
        return -1;
    }
    errno = 0;
    std::ifstream f(path, std::ios::binary);
    if (!f) {
        s_error(err, errlen, path, 0, std::string("cannot open: ") + std::strerror(errno));
        return -1;
    }
    std::stringstream text;
    text << f.rdbuf();
    if (f.bad()) {
        s_error(err, errlen, path, 0, "read error");
        return -1;
    }
    std::string why;
    long nv = 0, nf = 0;
    {
        std::istringstream in(text.str());
        long bad = s_check_lines(in, &why, &nv, &nf);
        if (bad) {
            s_error(err, errlen, path, bad, why);
            return -1;
        }
    }
    if (nf == 0) {
        s_error(err, errlen, path, 0, "no faces: an OBJ mesh needs 'f' lines");
        return -1;
    }
    tinyobj::ObjReaderConfig cfg;
    cfg.triangulate = true;
    cfg.vertex_color = false;
    cfg.mtl_search_path = "";
    tinyobj::ObjReader r;
    /* From the text already read, and without its .mtl: materials are not used. */
    if (!r.ParseFromString(text.str(), "", cfg)) {
        s_error(err, errlen, path, 0, r.Error().empty() ? "tinyobjloader failed" : r.Error());
        return -1;
    }
    const tinyobj::attrib_t &a = r.GetAttrib();
    size_t nvert = a.vertices.size() / 3, ntri = 0;
    for (const tinyobj::shape_t &s : r.GetShapes()) ntri += s.mesh.indices.size() / 3;
    if (nvert != (size_t)nv || ntri == 0 || ntri > (size_t)MESH_MAX_TRIANGLES) {
        s_error(err, errlen, path, 0, "tinyobjloader read " + std::to_string(nvert) + " vertices and " +
                std::to_string(ntri) + " triangles, not the file's " + std::to_string(nv) +
                " and at most " + std::to_string(nf) + (r.Warning().empty() ? "" : ": " + r.Warning()));
        return -1;
    }
    m->v = static_cast<float *>(xmalloc(nvert * 3 * sizeof(float)));
    m->tri = static_cast<uint32_t *>(xmalloc(ntri * 3 * sizeof(uint32_t)));
    for (size_t i = 0; i < 3 * nvert; i++) m->v[i] = (float)a.vertices[i];
    size_t k = 0;
    for (const tinyobj::shape_t &s : r.GetShapes())
        for (const tinyobj::index_t &ix : s.mesh.indices) {
            if (ix.vertex_index < 0 || (size_t)ix.vertex_index >= nvert) {
                s_error(err, errlen, path, 0, "tinyobjloader gave a vertex index out of range");
                return -1;
            }
            m->tri[k++] = (uint32_t)ix.vertex_index;
        }
    m->nv = (uint32_t)nvert;
    m->nt = (uint32_t)ntri;
    return 0;
}

}  // namespace

extern "C" int obj_read(const char *path, mesh_t *m, char *err, size_t errlen)
{
    std::memset(m, 0, sizeof *m);
    int rc = -1;
    try {
        rc = s_read(path, m, err, errlen);
    } catch (const std::bad_alloc &) {
        s_error(err, errlen, path, 0, "out of memory reading the mesh");
    } catch (const std::exception &e) {
        s_error(err, errlen, path, 0, std::string("tinyobjloader exception: ") + e.what());
    } catch (...) {
        s_error(err, errlen, path, 0, "unknown exception in tinyobjloader");
    }
    if (rc) {
        std::free(m->v);
        std::free(m->tri);
        std::memset(m, 0, sizeof *m);
    }
    return rc;
}
