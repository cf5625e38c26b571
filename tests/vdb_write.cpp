/* vdb_write.cpp: the tests' VDB points tool, written on OpenVDB's own C++ API (not on our
 * reader), as Houdini writes them: one PointDataGrid "points", P as vec3s relative to its voxel
 * (voxel size from OpenVDB's computeVoxelSize, 8 points a voxel), Blosc unless told otherwise.
 *
 *   vdb_write write IN.csv OUT.vdb [--compress blosc|none] [--id int32|int64|none] [--nan I]
 *       IN is id,x,y,z,t or x,y,z,t (a header is skipped, t ignored; 4 columns number the rows);
 *       --id picks the id attribute's type (or none); --nan I makes row I's P not a number.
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

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

using namespace openvdb;

static int usage()
{
    std::fprintf(stderr, "usage: vdb_write write IN.csv OUT.vdb [--compress blosc|none] "
                         "[--id int32|int64|none] [--nan I] | read IN.vdb OUT.csv T | "
                         "gen N SEED OUT.vdb | float OUT.vdb\n");
    return 1;
}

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

static int s_write(const std::vector<Vec3R> &pos, const std::vector<int64_t> &ids,
                   const char *out, bool blosc, const std::string &idtype, long nan_at)
{
    points::PointAttributeVector<Vec3R> pw(pos);
    float vs = points::computeVoxelSize(pw, 8);
    math::Transform::Ptr xf = math::Transform::createLinearTransform(vs);
    tools::PointIndexGrid::Ptr idx = tools::createPointIndexGrid<tools::PointIndexGrid>(pw, *xf);
    points::PointDataGrid::Ptr g =
        points::createPointDataGrid<points::NullCodec, points::PointDataGrid>(*idx, pw, *xf);
    g->setName("points");
    if (idtype == "int32") s_add_ids<int32_t>(*g, *idx, ids);
    else if (idtype == "int64") s_add_ids<int64_t>(*g, *idx, ids);
    if (nan_at >= 0) {
        /* Point nan_at in input order: the index grid maps each stored point to its input. */
        bool done = false;
        for (auto leaf = g->tree().beginLeaf(); leaf && !done; ++leaf) {
            const tools::PointIndexTree::LeafNodeType *il = idx->tree().probeConstLeaf(leaf->origin());
            points::AttributeWriteHandle<Vec3f> ph(leaf->attributeArray("P"));
            for (auto it = leaf->beginIndexAll(); it; ++it) {
                const Index pos_in_leaf = *it;
                if (il && (long)il->indices()[pos_in_leaf] == nan_at) {
                    ph.set(pos_in_leaf, Vec3f(std::nanf(""), 0, 0));
                    done = true;
                    break;
                }
            }
        }
        if (!done) {
            std::fprintf(stderr, "vdb_write: no point %ld\n", nan_at);
            return 1;
        }
    }
    io::File file(out);
    file.setCompression(blosc ? (io::COMPRESS_BLOSC | io::COMPRESS_ACTIVE_MASK) : io::COMPRESS_ACTIVE_MASK);
    GridPtrVec grids;
    grids.push_back(g);
    file.write(grids);
    file.close();
    std::printf("%zu points, voxel %g, %s, id %s\n", pos.size(), vs, blosc ? "blosc" : "uncompressed",
                idtype.c_str());
    return 0;
}

static int s_cmd_write(int argc, char **argv)
{
    if (argc < 4) return usage();
    bool blosc = true;
    std::string idtype = "int32";
    long nan_at = -1;
    for (int i = 4; i < argc; i++) {
        if (!std::strcmp(argv[i], "--compress") && i + 1 < argc) blosc = std::strcmp(argv[++i], "none") != 0;
        else if (!std::strcmp(argv[i], "--id") && i + 1 < argc) idtype = argv[++i];
        else if (!std::strcmp(argv[i], "--nan") && i + 1 < argc) nan_at = std::atol(argv[++i]);
        else return usage();
    }
    if (idtype != "int32" && idtype != "int64" && idtype != "none") return usage();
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
    return s_write(pos, ids, argv[3], blosc, idtype, nan_at);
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
            points::AttributeHandle<Vec3f> ph(leaf->constAttributeArray("P"));
            size_t ipos = leaf->attributeSet().find("id");
            std::string type = ipos == points::AttributeSet::INVALID_POS ? "" : leaf->attributeSet().descriptor().type(ipos).first;
            for (auto it = leaf->beginIndexAll(); it; ++it) {
                Vec3d w = g->transform().indexToWorld(it.getCoord().asVec3d() + Vec3d(ph.get(*it)));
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
    return s_write(pos, ids, argv[4], true, "int32", -1);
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
