/* vdb_write.cpp: the tests' VDB points tool, written on OpenVDB's own C++ API (not on our
 * reader), as Houdini writes them by default: one PointDataGrid "points", P as vec3s relative
 * to its voxel (voxel size from OpenVDB's computeVoxelSize, 8 points a voxel), Blosc unless told
 * otherwise; and in the other layouts a reader meets.
 *
 *   vdb_write write IN.csv OUT.vdb [--compress blosc|none] [--id int32|int64|none] [--nan I]
 *                 [--p vec3s|vec3d|trnc|fxpt16|fxpt8] [--grids K] [--empty] [--xform affine]
 *       IN is id,x,y,z,t or x,y,z,t (a header is skipped, t ignored; 4 columns number the rows);
 *       --id picks the id attribute's type (or none); --nan I makes row I's P not a number;
 *       --p stores P as vec3d, or as vec3s through a codec: trnc (half floats, Houdini's
 *       16-bit truncation), fxpt16 / fxpt8 (fixed point in the voxel, Houdini's position
 *       compression); --grids K deals the rows to K grids points0..points(K-1) (row i to grid
 *       i mod K), each its own voxel size; --empty writes first a point grid with no points
 *       (--grids 0 --empty: that grid alone);
 *       --xform affine gives every grid a non-uniform, rotated, translated transform (scales
 *       1, 2.5 and 0.4 times the voxel size, as a grid transformed in Houdini has). It prints
 *       the points and grids written and "reach R": the most a world coordinate moves for an
 *       error of 1 in each index coordinate (its voxel size, for a plain transform).
 *       --claim N sets the last offset of the first leaf of the first grid with points to N: its voxels then
 *       claim N points while its attribute arrays hold what they held (a crafted file).
 *   vdb_write read IN.vdb OUT.csv T
 *       every point grid's points as OpenVDB reads them back (index + P through the transform),
 *       as id,x,y,z,t rows with t = T (ids as stored, else the read order)
 *   vdb_write gen N SEED OUT.vdb    N points uniform in a 10-unit cube, int32 ids, Blosc
 *   vdb_write float OUT.vdb         a file whose only grid is a FloatGrid (no points)
 * Exit 0, or 1 with a message. */
#include <openvdb/openvdb.h>
#include <openvdb/points/PointAttribute.h>
#include <openvdb/points/PointConversion.h>
#include <openvdb/points/PointDataGrid.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

using namespace openvdb;

static int usage()
{
    std::fprintf(stderr, "usage: vdb_write write IN.csv OUT.vdb [--compress blosc|none] "
                         "[--id int32|int64|none] [--nan I] [--p vec3s|vec3d|trnc|fxpt16|fxpt8] "
                         "[--grids K] [--empty] [--xform affine] [--claim N] | read IN.vdb OUT.csv T | "
                         "gen N SEED OUT.vdb | float OUT.vdb\n");
    return 1;
}

struct s_opts {
    bool blosc = true;
    std::string idtype = "int32";
    std::string ptype = "vec3s";
    long nan_at = -1;       /* in input order */
    long grids = 1;
    bool empty = false;
    bool affine = false;
    long long claim = -1;
};

template <typename IdT>
static void s_add_ids(points::PointDataGrid &g, const tools::PointIndexGrid &idx,
                      const std::vector<int64_t> &ids)
{
    std::vector<IdT> v(ids.begin(), ids.end());
    points::appendAttribute<IdT>(g.tree(), "id");
    points::PointAttributeVector<IdT> w(v);
    points::populateAttribute<points::PointDataTree, tools::PointIndexTree,
                              points::PointAttributeVector<IdT>>(g.tree(), idx.tree(), "id", w);
}

/* Stores P again as V through Codec, each point's offset in its voxel computed in double from
 * its input position (the index grid maps each stored point to its input), point nan_at (in
 * this grid's input order; -1 none) not a number. */
template <typename V, typename Codec>
static void s_set_p(points::PointDataGrid &g, const tools::PointIndexGrid &idx,
                    const std::vector<Vec3R> &pos, long nan_at)
{
    const bool fresh = !std::is_same<V, Vec3f>::value || !std::is_same<Codec, points::NullCodec>::value;
    if (fresh) {
        points::renameAttribute(g.tree(), "P", "P_in");
        points::appendAttribute<V, Codec>(g.tree(), "P");
    }
    for (auto leaf = g.tree().beginLeaf(); leaf; ++leaf) {
        const tools::PointIndexTree::LeafNodeType *il = idx.tree().probeConstLeaf(leaf->origin());
        points::AttributeWriteHandle<V> ph(leaf->attributeArray("P"));
        for (auto it = leaf->beginIndexAll(); it; ++it) {
            if (!il) continue;      /* the data tree is a copy of the index tree's topology */
            const long j = (long)il->indices()[*it];
            Vec3d off = g.transform().worldToIndex(pos[(size_t)j]) - it.getCoord().asVec3d();
            if (j == nan_at) off = Vec3d(std::nan(""), 0, 0);
            if (fresh || j == nan_at) ph.set(*it, V(off));
        }
    }
    if (fresh) points::dropAttribute(g.tree(), "P_in");
}

/* One grid of the points pos (ids alongside), named name. */
static points::PointDataGrid::Ptr s_grid(const std::vector<Vec3R> &pos, const std::vector<int64_t> &ids,
                                         const s_opts &o, long nan_at, const std::string &name)
{
    points::PointAttributeVector<Vec3R> pw(pos);
    float vs = points::computeVoxelSize(pw, 8);
    math::Transform::Ptr xf = math::Transform::createLinearTransform(vs);
    if (o.affine) {
        math::Mat4d m = math::Mat4d::identity();
        m.preScale(Vec3d(vs, 2.5 * vs, 0.4 * vs));
        m.postRotate(math::X_AXIS, 0.3);
        m.postRotate(math::Y_AXIS, -0.5);
        m.postRotate(math::Z_AXIS, 0.2);
        m.postTranslate(Vec3d(0.7, -1.2, 2.5));
        xf = math::Transform::createLinearTransform(m);
    }
    tools::PointIndexGrid::Ptr idx = tools::createPointIndexGrid<tools::PointIndexGrid>(pw, *xf);
    points::PointDataGrid::Ptr g =
        points::createPointDataGrid<points::NullCodec, points::PointDataGrid>(*idx, pw, *xf);
    g->setName(name);
    if (o.idtype == "int32") s_add_ids<int32_t>(*g, *idx, ids);
    else if (o.idtype == "int64") s_add_ids<int64_t>(*g, *idx, ids);
    if (o.ptype == "vec3d") s_set_p<Vec3d, points::NullCodec>(*g, *idx, pos, nan_at);
    else if (o.ptype == "trnc") s_set_p<Vec3f, points::TruncateCodec>(*g, *idx, pos, nan_at);
    else if (o.ptype == "fxpt16")
        s_set_p<Vec3f, points::FixedPointCodec<false, points::PositionRange>>(*g, *idx, pos, nan_at);
    else if (o.ptype == "fxpt8")
        s_set_p<Vec3f, points::FixedPointCodec<true, points::PositionRange>>(*g, *idx, pos, nan_at);
    else if (nan_at >= 0) s_set_p<Vec3f, points::NullCodec>(*g, *idx, pos, nan_at);
    return g;
}

static int s_write(const std::vector<Vec3R> &pos, const std::vector<int64_t> &ids, const char *out,
                   const s_opts &o)
{
    GridPtrVec grids;
    if (o.empty) {
        points::PointDataGrid::Ptr e = points::PointDataGrid::create();
        e->setName("empty");
        grids.push_back(e);
    }
    for (long k = 0; k < o.grids; k++) {
        std::vector<Vec3R> p;
        std::vector<int64_t> id;
        long nan_at = -1;
        for (size_t i = (size_t)k; i < pos.size(); i += (size_t)o.grids) {
            if ((long)i == o.nan_at) nan_at = (long)p.size();
            p.push_back(pos[i]);
            id.push_back(ids[i]);
        }
        if (p.empty()) {
            std::fprintf(stderr, "vdb_write: grid %ld would be empty (fewer rows than --grids)\n", k);
            return 1;
        }
        grids.push_back(s_grid(p, id, o, nan_at,
                               o.grids == 1 ? std::string("points") : "points" + std::to_string(k)));
    }
    /* reach: the most a world coordinate moves for an error of 1 in each index coordinate of
     * a point (the largest sum of a column of abs(M), M the point grids' index-to-world maps). */
    double reach = 0;
    for (const GridBase::Ptr &g : grids) {
        if (g->empty()) continue;
        const math::Mat4d m = g->transform().baseMap()->getAffineMap()->getMat4();
        for (int j = 0; j < 3; j++)
            reach = std::max(reach, std::fabs(m(0, j)) + std::fabs(m(1, j)) + std::fabs(m(2, j)));
    }
    for (const GridBase::Ptr &b : grids) {
        auto leaf = gridPtrCast<points::PointDataGrid>(b)->tree().beginLeaf();
        if (o.claim < 0 || !leaf) continue;
        leaf->setOffsetOnly(points::PointDataTree::LeafNodeType::SIZE - 1, (PointDataIndex32)o.claim);
        break;
    }
    io::File file(out);
    file.setCompression(o.blosc ? (io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK) : io::COMPRESS_ACTIVE_MASK);
    file.write(grids);
    file.close();
    std::printf("%zu points in %ld grid(s)%s, P %s%s, %s, id %s, reach %.9g\n",
                o.grids ? pos.size() : 0, o.grids, o.empty ? " and an empty one" : "", o.ptype.c_str(),
                o.affine ? ", affine" : "", o.blosc ? "blosc" : "uncompressed", o.idtype.c_str(), reach);
    return 0;
}

static int s_cmd_write(int argc, char **argv)
{
    if (argc < 4) return usage();
    s_opts o;
    for (int i = 4; i < argc; i++) {
        if (!std::strcmp(argv[i], "--compress") && i + 1 < argc) o.blosc = std::strcmp(argv[++i], "none") != 0;
        else if (!std::strcmp(argv[i], "--id") && i + 1 < argc) o.idtype = argv[++i];
        else if (!std::strcmp(argv[i], "--nan") && i + 1 < argc) o.nan_at = std::atol(argv[++i]);
        else if (!std::strcmp(argv[i], "--p") && i + 1 < argc) o.ptype = argv[++i];
        else if (!std::strcmp(argv[i], "--grids") && i + 1 < argc) o.grids = std::atol(argv[++i]);
        else if (!std::strcmp(argv[i], "--empty")) o.empty = true;
        else if (!std::strcmp(argv[i], "--claim") && i + 1 < argc) o.claim = std::atoll(argv[++i]);
        else if (!std::strcmp(argv[i], "--xform") && i + 1 < argc && !std::strcmp(argv[i + 1], "affine")) {
            o.affine = true;
            i++;
        } else return usage();
    }
    if (o.idtype != "int32" && o.idtype != "int64" && o.idtype != "none") return usage();
    if (o.ptype != "vec3s" && o.ptype != "vec3d" && o.ptype != "trnc" && o.ptype != "fxpt16" &&
        o.ptype != "fxpt8")
        return usage();
    if (o.grids < (o.empty ? 0 : 1) || o.grids > 64 || o.claim > UINT32_MAX) return usage();
    std::ifstream in(argv[2]);
    if (!in) {
        std::fprintf(stderr, "vdb_write: cannot open %s\n", argv[2]);
        return 1;
    }
    std::string line;
    std::vector<Vec3R> pos;
    std::vector<int64_t> ids;
    while (std::getline(in, line)) {
        if (line.empty() || !(std::isdigit((unsigned char)line[0]) || line[0] == '-' || line[0] == '.'))
            continue;
        std::vector<double> v;
        std::stringstream ss(line);
        std::string f;
        while (std::getline(ss, f, ',')) v.push_back(std::stod(f));
        if (v.size() == 5) {
            ids.push_back((int64_t)v[0]);
            pos.emplace_back(v[1], v[2], v[3]);
        } else if (v.size() == 4) {
            ids.push_back((int64_t)ids.size());
            pos.emplace_back(v[0], v[1], v[2]);
        } else {
            std::fprintf(stderr, "vdb_write: %s: a row of %zu columns\n", argv[2], v.size());
            return 1;
        }
    }
    if (pos.empty()) {
        std::fprintf(stderr, "vdb_write: no rows in %s\n", argv[2]);
        return 1;
    }
    if (o.nan_at >= (long)pos.size()) {
        std::fprintf(stderr, "vdb_write: no point %ld\n", o.nan_at);
        return 1;
    }
    return s_write(pos, ids, argv[3], o);
}

static int s_cmd_read(int argc, char **argv)
{
    if (argc != 5) return usage();
    io::File file(argv[2]);
    file.open(false);
    GridPtrVecPtr grids = file.getGrids();
    file.close();
    FILE *out = std::fopen(argv[3], "w");
    if (!out) {
        std::fprintf(stderr, "vdb_write: cannot write %s\n", argv[3]);
        return 1;
    }
    std::fprintf(out, "id,x,y,z,t\n");
    uint64_t n = 0;
    for (const GridBase::Ptr &base : *grids) {
        points::PointDataGrid::Ptr g = gridPtrCast<points::PointDataGrid>(base);
        if (!g) continue;
        for (auto leaf = g->tree().cbeginLeaf(); leaf; ++leaf) {
            size_t ppos = leaf->attributeSet().find("P");
            bool dbl = leaf->attributeSet().descriptor().type(ppos).first == "vec3d";
            size_t ipos = leaf->attributeSet().find("id");
            std::string type = ipos == points::AttributeSet::INVALID_POS ? "" : leaf->attributeSet().descriptor().type(ipos).first;
            for (auto it = leaf->beginIndexAll(); it; ++it) {
                Vec3d p = dbl ? points::AttributeHandle<Vec3d>(leaf->constAttributeArray(ppos)).get(*it)
                              : Vec3d(points::AttributeHandle<Vec3f>(leaf->constAttributeArray(ppos)).get(*it));
                Vec3d w = g->transform().indexToWorld(it.getCoord().asVec3d() + p);
                int64_t id = (int64_t)n;
                if (type == "int32") id = points::AttributeHandle<int32_t>(leaf->constAttributeArray(ipos)).get(*it);
                else if (type == "int64") id = points::AttributeHandle<int64_t>(leaf->constAttributeArray(ipos)).get(*it);
                std::fprintf(out, "%" PRId64 ",%.9g,%.9g,%.9g,%s\n", id, (double)(float)w.x(),
                             (double)(float)w.y(), (double)(float)w.z(), argv[4]);
                n++;
            }
        }
    }
    if (std::fclose(out) != 0) {
        std::fprintf(stderr, "vdb_write: write failed: %s\n", argv[3]);
        return 1;
    }
    return 0;
}

static int s_cmd_gen(int argc, char **argv)
{
    if (argc != 5) return usage();
    long n = std::atol(argv[2]);
    std::mt19937_64 rng(std::strtoull(argv[3], nullptr, 10));
    std::uniform_real_distribution<double> u(-5.0, 5.0);
    std::vector<Vec3R> pos((size_t)n);
    std::vector<int64_t> ids((size_t)n);
    for (long i = 0; i < n; i++) {
        pos[(size_t)i] = Vec3R(u(rng), u(rng), u(rng));
        ids[(size_t)i] = i;
    }
    return s_write(pos, ids, argv[4], s_opts());
}

static int s_cmd_float(int argc, char **argv)
{
    if (argc != 3) return usage();
    FloatGrid::Ptr g = FloatGrid::create(0.0f);
    g->tree().setValue(Coord(1, 2, 3), 1.0f);
    g->setName("density");
    io::File file(argv[2]);
    GridPtrVec grids;
    grids.push_back(g);
    file.write(grids);
    file.close();
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) return usage();
    initialize();
    try {
        if (!std::strcmp(argv[1], "write")) return s_cmd_write(argc, argv);
        if (!std::strcmp(argv[1], "read")) return s_cmd_read(argc, argv);
        if (!std::strcmp(argv[1], "gen")) return s_cmd_gen(argc, argv);
        if (!std::strcmp(argv[1], "float")) return s_cmd_float(argc, argv);
    } catch (const std::exception &e) {
        std::fprintf(stderr, "vdb_write: %s\n", e.what());
        return 1;
    }
    return usage();
}
