/* vdb_openvdb.cpp: the OpenVDB shim behind vdb.h, built as the module bin/stf-vdb.so that
 * common/vdb.c loads on first use. It reads the points of every PointDataGrid: P through the
 * grid's transform, and an optional int32 or int64 id. Every entry point catches all exceptions
 * and reports them as -1 + "FILE: message". */
extern "C" {
#include "common/pset.h"
}
#include "common/vdb_module.h"

#include <openvdb/openvdb.h>
#include <openvdb/points/PointDataGrid.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace {

/* "path: why" as one line (OpenVDB's messages can hold newlines). */
int s_fail(char *err, size_t errlen, const char *path, const std::string &why)
{
    std::string msg = std::string(path) + ": " + why;
    std::replace(msg.begin(), msg.end(), '\n', ' ');
    std::snprintf(err, errlen, "%s", msg.c_str());
    return -1;
}

/* OpenVDB 10.0 leaks one leaf buffer (about 270 kB) when a grid's data ends early, as in a
 * truncated file: the exception unwinds past a raw new inside its reader. That is not ours to
 * free, so under LeakSanitizer (weak symbols: absent otherwise) the allocations made while
 * OpenVDB reads the grids are not tracked; everything this shim allocates is outside. */
extern "C" void __lsan_disable(void) __attribute__((weak));
extern "C" void __lsan_enable(void) __attribute__((weak));
struct s_untracked {
    s_untracked() { if (__lsan_disable) __lsan_disable(); }
    ~s_untracked() { if (__lsan_enable) __lsan_enable(); }
};

using openvdb::points::PointDataGrid;
using openvdb::points::AttributeSet;

/* The id's attribute type: 0 none, 32 or 64; -1 another type (named in *type). */
int s_id_kind(const AttributeSet::Descriptor &desc, size_t *pos, std::string *type)
{
    *pos = desc.find("id");
    if (*pos == AttributeSet::INVALID_POS) return 0;
    *type = desc.type(*pos).first;
    if (*type == openvdb::typeNameAsString<int32_t>()) return 32;
    if (*type == openvdb::typeNameAsString<int64_t>()) return 64;
    return -1;
}

/* Appends grid's points to ps; ids go to ids (as int64) when want_id. */
template <typename PT>
void s_read_leaf_points(const PointDataGrid::TreeType::LeafNodeType &leaf, size_t ppos,
                        const openvdb::math::Transform &xf, pset_t *ps, size_t *at)
{
    openvdb::points::AttributeHandle<PT> ph(leaf.constAttributeArray(ppos));
    for (auto it = leaf.beginIndexAll(); it; ++it) {
        openvdb::Vec3d voxel = it.getCoord().asVec3d();
        openvdb::Vec3d w = xf.indexToWorld(voxel + openvdb::Vec3d(ph.get(*it)));
        size_t i = (*at)++;
        ps->x[i] = (float)w.x();
        ps->y[i] = (float)w.y();
        ps->z[i] = (float)w.z();
    }
}

template <typename IT>
int s_read_leaf_ids(const PointDataGrid::TreeType::LeafNodeType &leaf, size_t ipos, pset_t *ps,
                    size_t *at, long long *bad)
{
    openvdb::points::AttributeHandle<IT> ih(leaf.constAttributeArray(ipos));
    for (auto it = leaf.beginIndexAll(); it; ++it) {
        IT v = ih.get(*it);
        if (v < 0 || (uint64_t)v > UINT32_MAX) {
            *bad = (long long)v;
            return -1;
        }
        ps->id[(*at)++] = (uint32_t)v;
    }
    return 0;
}

int s_read(const char *path, pset_t *ps, char *err, size_t errlen)
{
    openvdb::initialize();
    openvdb::GridPtrVecPtr grids;
    {
        s_untracked openvdb_reads;
        openvdb::io::File file(path);
        /* Whole grids now: delayed loading would map the file and read leaves later, where a
         * truncated file fails outside this function's catch. */
        file.open(false);
        grids = file.getGrids();
        file.close();
    }
    std::vector<PointDataGrid::ConstPtr> pts;
    std::string others;
    for (const openvdb::GridBase::Ptr &g : *grids) {
        if (auto p = openvdb::gridConstPtrCast<PointDataGrid>(g)) pts.push_back(p);
        else others += (others.empty() ? "" : ", ") + g->getName() + " (" + g->valueType() + ")";
    }
    if (pts.empty())
        return s_fail(err, errlen, path, "no point grid (PointDataGrid) in the file" +
                      (others.empty() ? std::string(": it holds no grids") : ": it holds " + others));
    /* Counts first, to allocate once; ids only when every grid that has points has one. */
    uint64_t total = 0;
    bool all_ids = true;
    for (const auto &g : pts) {
        auto leaf = g->tree().cbeginLeaf();
        if (!leaf) continue;
        /* Every point a leaf stores, in active voxels or not (as the read below takes them).
         * Its count is its last voxel offset, which a crafted file can set to billions over
         * attribute arrays of a few points: the offsets must rise and end at the length of
         * the arrays OpenVDB read (validateOffsets), or the count is not a real one. */
        for (auto l = g->tree().cbeginLeaf(); l; ++l) {
            try {
                l->validateOffsets();
            } catch (const openvdb::Exception &e) {
                return s_fail(err, errlen, path, "grid '" + g->getName() + "': a leaf's point "
                              "offsets (" + std::to_string(l->pointCount()) + " points) do not "
                              "match its attribute arrays: " + e.what());
            }
            total += l->pointCount();
        }
        size_t ipos;
        std::string type;
        int kind = s_id_kind(leaf->attributeSet().descriptor(), &ipos, &type);
        if (kind < 0)
            return s_fail(err, errlen, path, "grid '" + g->getName() + "': attribute id is " + type +
                          ", expected int32 or int64");
        if (kind == 0) all_ids = false;
    }
    /* The arrays can still be uniform (one stored value for any length), so the count is
     * held to what this machine can take before anything is allocated, and then allocated
     * without aborting. */
    const size_t max = pset_points_max();
    if (total > max)
        return s_fail(err, errlen, path, std::to_string(total) + " points, more than the " +
                      std::to_string(max) + " a file may hold here (4294967295, or half this "
                      "machine's memory at " + std::to_string(PSET_POINT_BYTES) + " bytes a point)");
    if (pset_try_reserve(ps, (size_t)total))
        return s_fail(err, errlen, path, "cannot allocate " + std::to_string(total) + " points");
    size_t at = 0, at_id = 0;
    for (const auto &g : pts) {
        const openvdb::math::Transform &xf = g->transform();
        for (auto leaf = g->tree().cbeginLeaf(); leaf; ++leaf) {
            const AttributeSet::Descriptor &desc = leaf->attributeSet().descriptor();
            size_t ppos = desc.find("P");
            if (ppos == AttributeSet::INVALID_POS)
                return s_fail(err, errlen, path, "grid '" + g->getName() + "' has no attribute P");
            const std::string ptype = desc.type(ppos).first;
            if (at + leaf->pointCount() > total)
                return s_fail(err, errlen, path, "grid '" + g->getName() + "': more points in its "
                              "leaves than its count");
            if (ptype == openvdb::typeNameAsString<openvdb::Vec3f>())
                s_read_leaf_points<openvdb::Vec3f>(*leaf, ppos, xf, ps, &at);
            else if (ptype == openvdb::typeNameAsString<openvdb::Vec3d>())
                s_read_leaf_points<openvdb::Vec3d>(*leaf, ppos, xf, ps, &at);
            else
                return s_fail(err, errlen, path, "grid '" + g->getName() + "': P is " + ptype +
                              ", expected vec3s or vec3d");
            if (!all_ids) continue;
            size_t ipos;
            std::string type;
            int kind = s_id_kind(desc, &ipos, &type);
            long long bad = 0;
            int rc = kind == 32 ? s_read_leaf_ids<int32_t>(*leaf, ipos, ps, &at_id, &bad)
                     : kind == 64 ? s_read_leaf_ids<int64_t>(*leaf, ipos, ps, &at_id, &bad)
                                  : (bad = 0, -2);
            if (rc == -1)
                return s_fail(err, errlen, path, "grid '" + g->getName() + "': id " +
                              std::to_string(bad) + " is outside 0..4294967295");
            if (rc == -2)
                return s_fail(err, errlen, path, "grid '" + g->getName() + "': a leaf without id");
        }
    }
    if (at != total)
        return s_fail(err, errlen, path, "the leaves hold " + std::to_string(at) + " points, the "
                      "grids count " + std::to_string(total));
    if (!all_ids)
        for (size_t i = 0; i < at; i++) ps->id[i] = (uint32_t)i;
    ps->n = at;
    for (size_t i = 0; i < at; i++) ps->t[i] = 0;
    ps->nsteps = 1;
    ps->step_t[0] = 0;
    ps->has_id = all_ids;
    return 0;
}

int s_read_points(const char *path, pset_t *ps, char *err, size_t errlen)
{
    try {
        return s_read(path, ps, err, errlen);
    } catch (const std::exception &e) {
        return s_fail(err, errlen, path, std::string("not a readable VDB file: ") + e.what());
    } catch (...) {
        return s_fail(err, errlen, path, "not a readable VDB file (unknown exception)");
    }
}

} // namespace

extern "C" __attribute__((visibility("default"))) const vdb_module_t vdb_module_v1 = {
    s_read_points,
};
