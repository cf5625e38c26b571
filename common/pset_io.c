/* pset_io.c: particle files. The CSV and PLY writer of stf particles, and the readers behind
 * gas.source = files; both readers feed one point check (finite values, time grouped newest first, a bounded number of steps), so that a bad
 * row gets the same FILE:LINE: message whatever the format. */
#include "common/pset_io.h"
#include "common/log.h"
#include "common/vdb.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define S_MAX_COLS 5            /* id, x, y, z, t */
#define S_MAX_PLY_PROPS 64

typedef struct {
    pset_t *ps;
    int max_steps;
    const char *path;
    char *err;
    size_t errlen;
    long line;                  /* the line (or, binary PLY, vertex) being read; 0 = none */
    int binary;                 /* name places by vertex index, not line */
    int have_id;
} s_in;

static int s_fail(s_in *in, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int s_fail(s_in *in, const char *fmt, ...)
{
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (in->line <= 0) snprintf(in->err, in->errlen, "%s: %s", in->path, msg);
    else if (in->binary) snprintf(in->err, in->errlen, "%s: vertex %ld: %s", in->path, in->line, msg);
    else snprintf(in->err, in->errlen, "%s:%ld: %s", in->path, in->line, msg);
    return -1;
}

/* One point, in file order: a new t opens a step, an older one than the last is an error. */
static int s_add(s_in *in, uint32_t id, const float v[4])
{
    static const char *const names[4] = {"x", "y", "z", "t"};
    pset_t *ps = in->ps;
    for (int k = 0; k < 4; k++)
        if (!isfinite(v[k])) return s_fail(in, "%s is not a finite number", names[k]);
    float t = v[3];
    if (ps->nsteps == 0 || t != ps->step_t[ps->nsteps - 1]) {
        if (ps->nsteps > 0 && t > ps->step_t[ps->nsteps - 1])
            return s_fail(in, "t = %.9g after t = %.9g: points must be grouped by time, newest "
                          "first (as stf particles writes them)", t, ps->step_t[ps->nsteps - 1]);
        if (ps->nsteps == in->max_steps)
            return s_fail(in, "t = %.9g is time step %d, more than the %d that gas.history "
                          "keeps", t, ps->nsteps + 1, in->max_steps);
        ps->step_t[ps->nsteps++] = t;
    }
    pset_push(ps, in->have_id ? id : (uint32_t)ps->n, v[0], v[1], v[2], t);
    return 0;
}

/* Strips leading and trailing blanks (and a CR) in place. */
static char *s_trim(char *s)
{
    s += strspn(s, " \t");
    size_t n = strlen(s);
    while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r' || s[n - 1] == '\n'))
        s[--n] = 0;
    return s;
}

static int s_parse_float(s_in *in, const char *tok, const char *what, float *out)
{
    char *end;
    if (!*tok) return s_fail(in, "%s is empty", what);
    errno = 0;
    float v = strtof(tok, &end);
    if (end == tok || *end) return s_fail(in, "%s: malformed number '%.40s'", what, tok);
    if (!isfinite(v)) return s_fail(in, "%s is not a finite number ('%.40s')", what, tok);
    *out = v;
    return 0;
}

static int s_parse_id(s_in *in, const char *tok, uint32_t *out)
{
    char *end;
    if (!*tok || *tok == '-' || *tok == '+') return s_fail(in, "id: expected an integer 0..4294967295, got '%.40s'", tok);
    errno = 0;
    unsigned long long v = strtoull(tok, &end, 10);
    if (end == tok || *end || errno || v > UINT32_MAX)
        return s_fail(in, "id: expected an integer 0..4294967295, got '%.40s'", tok);
    *out = (uint32_t)v;
    return 0;
}

/* Splits a CSV line at commas into at most S_MAX_COLS + 1 trimmed fields; returns the count. */
static int s_split(char *line, char **fields)
{
    int n = 0;
    for (char *p = line;; n++) {
        char *comma = strchr(p, ',');
        if (n <= S_MAX_COLS) fields[n] = s_trim(p);
        if (!comma) return n + 1;
        *comma = 0;
        p = comma + 1;
    }
}

static int s_read_csv(s_in *in, FILE *f)
{
    char *line = NULL, *fields[S_MAX_COLS + 1];
    size_t cap = 0;
    int cols = 0, rc = 0;           /* cols: 4 or 5 once known */
    long unended = 0;               /* a row that is the file's last and has no newline */
    ssize_t got;
    while (rc == 0 && (got = getline(&line, &cap, f)) >= 0) {
        in->line++;
        unended = got > 0 && line[got - 1] != '\n' ? in->line : 0;
        char *s = s_trim(line);
        if (!*s) continue;
        int n = s_split(s, fields);
        if (cols == 0) {
            /* A header names the columns; otherwise the first row's count decides. */
            char *end;
            strtod(fields[0], &end);
            int header = end == fields[0];
            if (header) {
                if (n == 4 && !strcasecmp(fields[0], "x") && !strcasecmp(fields[1], "y") &&
                    !strcasecmp(fields[2], "z") && !strcasecmp(fields[3], "t")) {
                    cols = 4;
                } else if (n == 5 && !strcasecmp(fields[0], "id") && !strcasecmp(fields[1], "x") &&
                           !strcasecmp(fields[2], "y") && !strcasecmp(fields[3], "z") &&
                           !strcasecmp(fields[4], "t")) {
                    cols = 5;
                } else {
                    rc = s_fail(in, "header must be x,y,z,t or id,x,y,z,t");
                    break;
                }
                in->have_id = cols == 5;
                continue;
            }
            if (n != 4 && n != 5) {
                rc = s_fail(in, "%d columns, expected 4 (x,y,z,t) or 5 (id,x,y,z,t)", n);
                break;
            }
            cols = n;
            in->have_id = cols == 5;
        }
        if (n != cols) {
            rc = s_fail(in, "%d columns, expected %d (%s)", n, cols, cols == 5 ? "id,x,y,z,t" : "x,y,z,t");
            break;
        }
        uint32_t id = 0;
        float v[4];
        int o = cols - 4;
        if ((o && s_parse_id(in, fields[0], &id)) || s_parse_float(in, fields[o], "x", &v[0]) ||
            s_parse_float(in, fields[o + 1], "y", &v[1]) || s_parse_float(in, fields[o + 2], "z", &v[2]) ||
            s_parse_float(in, fields[o + 3], "t", &v[3]) || s_add(in, id, v))
            rc = -1;
    }
    if (rc == 0 && ferror(f)) {
        in->line = 0;
        rc = s_fail(in, "read error: %s", strerror(errno));
    }
    /* A file cut short mid-row can still parse (a number cut to fewer digits), or fail for a
     * reason that hides the cut (a time step too many): its only sign is the missing newline,
     * which some writers also leave out, so it is said, not refused. */
    const char *hint = "the last row has no newline: is the file cut short?";
    if (rc == 0 && unended) log_warn("%s:%ld: %s", in->path, unended, hint);
    size_t used = strlen(in->err);
    if (rc != 0 && unended && unended == in->line && used + 4 < in->errlen)
        snprintf(in->err + used, in->errlen - used, " (%s)", hint);
    free(line);
    return rc;
}

/* ---- PLY ---- */

typedef enum { P_I8, P_U8, P_I16, P_U16, P_I32, P_U32, P_F32, P_F64 } s_ptype;

static const struct {
    const char *name;
    s_ptype type;
    int size;
} s_ptypes[] = {
    {"char", P_I8, 1},    {"int8", P_I8, 1},     {"uchar", P_U8, 1},   {"uint8", P_U8, 1},
    {"short", P_I16, 2},  {"int16", P_I16, 2},   {"ushort", P_U16, 2}, {"uint16", P_U16, 2},
    {"int", P_I32, 4},    {"int32", P_I32, 4},   {"uint", P_U32, 4},   {"uint32", P_U32, 4},
    {"float", P_F32, 4},  {"float32", P_F32, 4}, {"double", P_F64, 8}, {"float64", P_F64, 8},
};

typedef struct {
    s_ptype type;
    int size, offset;
    int role;                   /* 0..3 = x, y, z, t; 4 = id; -1 = ignored */
} s_prop;

/* 1 when v (read from an ASCII file) is a value the property's type holds: an integer type
 * takes whole numbers in its range only, as a binary file's bytes could hold. */
static int s_ply_holds(s_ptype t, double v)
{
    static const double lo[] = {[P_I8] = -128, [P_U8] = 0, [P_I16] = -32768, [P_U16] = 0,
                                [P_I32] = -2147483648.0, [P_U32] = 0};
    static const double hi[] = {[P_I8] = 127, [P_U8] = 255, [P_I16] = 32767, [P_U16] = 65535,
                                [P_I32] = 2147483647.0, [P_U32] = 4294967295.0};
    if (t == P_F32 || t == P_F64) return 1;
    return v >= lo[t] && v <= hi[t] && v == floor(v);
}

/* Reads a binary little-endian value as a double (exact for every type but none is lost for
 * float: a float widened to double and narrowed back is the same float). */
static double s_ply_value(const unsigned char *p, s_ptype t)
{
    uint64_t u = 0;
    int size = t == P_F64 ? 8 : t == P_I8 || t == P_U8 ? 1 : t == P_I16 || t == P_U16 ? 2 : 4;
    for (int i = 0; i < size; i++) u |= (uint64_t)p[i] << (8 * i);
    switch (t) {
    case P_I8: return (double)(int8_t)u;
    case P_U8: return (double)(uint8_t)u;
    case P_I16: return (double)(int16_t)u;
    case P_U16: return (double)(uint16_t)u;
    case P_I32: return (double)(int32_t)u;
    case P_U32: return (double)(uint32_t)u;
    case P_F32: {
        uint32_t w = (uint32_t)u;
        float f;
        memcpy(&f, &w, 4);
        return (double)f;
    }
    case P_F64: {
        double d;
        memcpy(&d, &u, 8);
        return d;
    }
    }
    return 0;
}

/* Integer properties as ids: a whole number in 0 .. 2^32 - 1. */
static int s_ply_id(s_in *in, double v, uint32_t *id)
{
    if (!(v >= 0 && v <= (double)UINT32_MAX) || v != floor(v))
        return s_fail(in, "id %.17g is not an integer 0..4294967295", v);
    *id = (uint32_t)v;
    return 0;
}

/* Stores one vertex given its property values as doubles. */
static int s_ply_vertex(s_in *in, const s_prop *props, int nprops, const double *vals)
{
    float v[4] = {0, 0, 0, 0};
    uint32_t id = 0;
    for (int k = 0; k < nprops; k++) {
        if (props[k].role == 4) {
            if (s_ply_id(in, vals[k], &id)) return -1;
        } else if (props[k].role >= 0) {
            v[props[k].role] = (float)vals[k];
        }
    }
    return s_add(in, id, v);
}

static int s_read_ply(s_in *in, FILE *f)
{
    char *line = NULL;
    size_t cap = 0;
    s_prop props[S_MAX_PLY_PROPS];
    int nprops = 0, stride = 0, rc = -1, format = -1;  /* format: 0 ascii, 1 binary LE */
    int in_vertex = 0, seen_vertex = 0, found[5] = {0};
    unsigned long long count = 0;
    for (;;) {
        if (getline(&line, &cap, f) < 0) {
            in->line = 0;
            s_fail(in, "no end_header: not a complete PLY header");
            goto out;
        }
        in->line++;
        char *s = s_trim(line);
        if (in->line == 1) {
            if (strcmp(s, "ply")) {
                s_fail(in, "not a PLY file (no 'ply' line)");
                goto out;
            }
            continue;
        }
        char *save, *kw = strtok_r(s, " \t", &save);
        if (!kw || !strcmp(kw, "comment") || !strcmp(kw, "obj_info")) continue;
        if (!strcmp(kw, "end_header")) break;
        if (!strcmp(kw, "format")) {
            char *fmt = strtok_r(NULL, " \t", &save);
            if (format >= 0) {
                s_fail(in, "a second format line");
                goto out;
            }
            if (fmt && !strcmp(fmt, "ascii")) format = 0;
            else if (fmt && !strcmp(fmt, "binary_little_endian")) format = 1;
            else {
                s_fail(in, "format '%s' not supported (ascii or binary_little_endian)", fmt ? fmt : "");
                goto out;
            }
        } else if (!strcmp(kw, "element")) {
            char *name = strtok_r(NULL, " \t", &save), *num = strtok_r(NULL, " \t", &save), *end;
            if (!name || !num) {
                s_fail(in, "malformed element line");
                goto out;
            }
            if (!seen_vertex && strcmp(name, "vertex")) {
                s_fail(in, "element '%s' before 'vertex': the vertex element must come first", name);
                goto out;
            }
            in_vertex = !seen_vertex;
            if (in_vertex) {
                errno = 0;
                count = strtoull(num, &end, 10);
                if (*end || errno || num[0] == '-' || count > UINT32_MAX) {
                    s_fail(in, "vertex count '%s' is not an integer 0..4294967295", num);
                    goto out;
                }
            }
            seen_vertex = 1;
        } else if (!strcmp(kw, "property")) {
            if (!in_vertex) continue;
            char *type = strtok_r(NULL, " \t", &save), *name = strtok_r(NULL, " \t", &save);
            if (type && !strcmp(type, "list")) {
                s_fail(in, "list property in the vertex element is not supported");
                goto out;
            }
            size_t t = 0;
            while (type && t < sizeof s_ptypes / sizeof s_ptypes[0] && strcmp(s_ptypes[t].name, type)) t++;
            if (!type || !name || t == sizeof s_ptypes / sizeof s_ptypes[0]) {
                s_fail(in, "unknown property type '%s'", type ? type : "");
                goto out;
            }
            if (nprops == S_MAX_PLY_PROPS) {
                s_fail(in, "more than %d vertex properties", S_MAX_PLY_PROPS);
                goto out;
            }
            static const char *const roles[5] = {"x", "y", "z", "t", "id"};
            s_prop *p = &props[nprops++];
            p->type = s_ptypes[t].type;
            p->size = s_ptypes[t].size;
            p->offset = stride;
            p->role = -1;
            stride += p->size;
            for (int r = 0; r < 5; r++) {
                if (strcmp(name, roles[r])) continue;
                if (found[r]) {
                    s_fail(in, "property %s given twice", name);
                    goto out;
                }
                found[r] = 1;
                p->role = r;
            }
        } else {
            s_fail(in, "unknown header line '%s'", kw);
            goto out;
        }
    }
    long header_lines = in->line;
    in->line = 0;
    if (format < 0) {
        s_fail(in, "no format line");
        goto out;
    }
    if (!seen_vertex || !found[0] || !found[1] || !found[2] || !found[3]) {
        s_fail(in, "the vertex element needs properties x, y, z and t");
        goto out;
    }
    in->have_id = found[4];
    double vals[S_MAX_PLY_PROPS];
    if (format == 1) {
        in->binary = 1;
        in->line = 0;
        /* The count is checked against the bytes there before anything is allocated. */
        long here = ftell(f);
        if (here < 0 || fseek(f, 0, SEEK_END)) {
            s_fail(in, "cannot seek: %s", strerror(errno));
            goto out;
        }
        long size = ftell(f);
        if (size < 0 || fseek(f, here, SEEK_SET)) {
            s_fail(in, "cannot seek: %s", strerror(errno));
            goto out;
        }
        if (count > (unsigned long long)(size - here) / (unsigned)stride) {
            s_fail(in, "truncated: %llu vertices of %d bytes need %llu bytes, %ld present", count,
                   stride, count * (unsigned)stride, size - here);
            goto out;
        }
        pset_reserve(in->ps, (size_t)count);
        unsigned char rec[S_MAX_PLY_PROPS * 8];
        for (unsigned long long i = 0; i < count; i++) {
            in->line = (long)i;
            if (fread(rec, 1, (size_t)stride, f) != (size_t)stride) {
                s_fail(in, "read error or truncated");
                goto out;
            }
            for (int k = 0; k < nprops; k++) vals[k] = s_ply_value(rec + props[k].offset, props[k].type);
            if (s_ply_vertex(in, props, nprops, vals)) goto out;
        }
    } else {
        in->line = header_lines;
        for (unsigned long long i = 0; i < count; i++) {
            if (getline(&line, &cap, f) < 0) {
                in->line = 0;
                s_fail(in, "truncated: %llu of %llu vertices", i, count);
                goto out;
            }
            in->line++;
            char *save, *tok = strtok_r(line, " \t\r\n", &save);
            int k = 0;
            for (; tok && k < nprops; k++, tok = strtok_r(NULL, " \t\r\n", &save)) {
                char *end;
                vals[k] = strtod(tok, &end);
                if (end == tok || *end) {
                    s_fail(in, "malformed number '%.40s'", tok);
                    goto out;
                }
                if (!s_ply_holds(props[k].type, vals[k])) {
                    s_fail(in, "'%.40s' does not fit the property's integer type", tok);
                    goto out;
                }
            }
            if (k != nprops || tok) {
                s_fail(in, "%s values, expected %d", tok ? "more" : "fewer", nprops);
                goto out;
            }
            if (s_ply_vertex(in, props, nprops, vals)) goto out;
        }
    }
    rc = 0;
out:
    free(line);
    return rc;
}

static int s_has_ext(const char *path, const char *ext)
{
    size_t n = strlen(path), m = strlen(ext);
    return n >= m && strcasecmp(path + n - m, ext) == 0;
}

/* A row in the duplicate id check: its id and its place in the file (from 0). */
typedef struct {
    uint32_t id, row;
} s_idrow;

static int s_idrow_cmp(const void *a, const void *b)
{
    const s_idrow *p = a, *q = b;
    if (p->id != q->id) return p->id < q->id ? -1 : 1;
    return p->row < q->row ? -1 : p->row > q->row;
}

/* No id twice within one time step: gas.history matches a particle's steps by id, and two rows
 * of one id would make that ambiguous. Rows [a, b) are one step (points are grouped by step).
 * Ids in increasing order, as our writer and the exporters give them, need one pass and no
 * memory; others are sorted by (id, row) in scratch, O(n log n). Returns 0, or -1 with
 * "FILE: duplicate particle id N (rows A and B)", rows counted from 1 in file order (a header
 * not counted), the smallest such id of the first step that has one. */
static int s_check_ids(const pset_t *ps, const char *path, char *err, size_t errlen)
{
    s_idrow *scratch = NULL;
    int rc = 0;
    for (size_t a = 0, b; a < ps->n && !rc; a = b) {
        int sorted = 1;
        for (b = a + 1; b < ps->n && ps->t[b] == ps->t[a]; b++)
            sorted = sorted && ps->id[b] > ps->id[b - 1];
        if (sorted) continue;
        if (!scratch && !(scratch = malloc(ps->n * sizeof *scratch))) {
            snprintf(err, errlen, "%s: cannot allocate the duplicate id check of %zu rows", path,
                     ps->n);
            return -1;
        }
        for (size_t i = a; i < b; i++) scratch[i - a] = (s_idrow){ps->id[i], (uint32_t)i};
        qsort(scratch, b - a, sizeof *scratch, s_idrow_cmp);
        for (size_t i = 1; i < b - a; i++)
            if (scratch[i].id == scratch[i - 1].id) {
                snprintf(err, errlen, "%s: duplicate particle id %u (rows %llu and %llu)", path,
                         (unsigned)scratch[i].id, (unsigned long long)scratch[i - 1].row + 1,
                         (unsigned long long)scratch[i].row + 1);
                rc = -1;
                break;
            }
    }
    free(scratch);
    return rc;
}

int pset_io_read(const char *path, int max_steps, pset_t *ps, char *err, size_t errlen)
{
    int ply = s_has_ext(path, ".ply");
    s_in in = {ps, max_steps < PSET_MAX_STEPS ? max_steps : PSET_MAX_STEPS, path, err, errlen, 0, 0, 0};
    pset_clear(ps);
    ps->nsteps = 0;
    int rc;
    if (s_has_ext(path, ".vdb")) {
        rc = vdb_read_points(path, ps, err, errlen);
    } else {
        if (!ply && !s_has_ext(path, ".csv"))
            return s_fail(&in, "particle files must end in .csv, .ply or .vdb");
        FILE *f = fopen(path, ply ? "rb" : "r");
        if (!f) return s_fail(&in, "cannot open: %s", strerror(errno));
        rc = ply ? s_read_ply(&in, f) : s_read_csv(&in, f);
        fclose(f);
        ps->has_id = in.have_id;
    }
    if (!rc && ps->has_id) rc = s_check_ids(ps, path, err, errlen);
    if (rc) {
        pset_clear(ps);
        ps->nsteps = 0;
    }
    return rc;
}

static void s_put_f32(FILE *f, float v)
{
    unsigned char b[4];
    uint32_t u;
    memcpy(&u, &v, 4);
    for (int i = 0; i < 4; i++) b[i] = (unsigned char)(u >> (8 * i));
    fwrite(b, 1, 4, f);
}

static void s_put_u32(FILE *f, uint32_t u)
{
    unsigned char b[4];
    for (int i = 0; i < 4; i++) b[i] = (unsigned char)(u >> (8 * i));
    fwrite(b, 1, 4, f);
}

int pset_io_write(const pset_t *ps, const char *path, char *err, size_t errlen)
{
    int ply = s_has_ext(path, ".ply");
    if (!ply && !s_has_ext(path, ".csv")) {
        snprintf(err, errlen, "%s: particle output must end in .csv or .ply", path);
        return -1;
    }
    FILE *f = fopen(path, ply ? "wb" : "w");
    if (!f) {
        snprintf(err, errlen, "%s: %s", path, strerror(errno));
        return -1;
    }
    if (ply) {
        fprintf(f, "ply\nformat binary_little_endian 1.0\n"
                   "comment spacetime-farm 4D particle set, t in seconds\n"
                   "element vertex %zu\nproperty uint id\nproperty float x\nproperty float y\n"
                   "property float z\nproperty float t\nend_header\n", ps->n);
        for (size_t i = 0; i < ps->n; i++) {
            s_put_u32(f, ps->id[i]);
            s_put_f32(f, ps->x[i]);
            s_put_f32(f, ps->y[i]);
            s_put_f32(f, ps->z[i]);
            s_put_f32(f, ps->t[i]);
        }
    } else {
        fprintf(f, "id,x,y,z,t\n");
        for (size_t i = 0; i < ps->n; i++)
            fprintf(f, "%u,%.9g,%.9g,%.9g,%.9g\n", ps->id[i], ps->x[i], ps->y[i], ps->z[i], ps->t[i]);
    }
    int bad = ferror(f);
    if (fclose(f) != 0) bad = 1;
    if (bad) {
        snprintf(err, errlen, "%s: write failed: %s", path, strerror(errno));
        return -1;
    }
    return 0;
}
