// The end of a tiled run: the tiles' meshes joined vertex for vertex (or written one per
// tile), their grids joined leaf for leaf, the report's figures, the work folder removed.
#include <algorithm>
#include <functional>
#include <optional>
#include <span>
#include <stdexcept>
#include <unordered_map>
#include <unordered_set>

#include <openvdb/tools/SignedFloodFill.h>
#include <nlohmann/json.hpp>

#include "pipeline/Settings.h"
#include "pipeline/VolumeGrids.h"
#include "tiles/TileFiles.h"
#include "tiles/TileRun.h"
#include "vdbrecon/base/AtomicFile.h"
#include "vdbrecon/mesh/GapClosing.h"
#include "vdbrecon/mesh/MeshIo.h"
#include "vdbrecon/mesh/Simplify.h"
#include "vdbrecon/volume/VdbIo.h"

namespace vdbrecon::detail {

namespace {

// A cube edge, by its lower end and direction: how tiles name the vertices they share.
struct EdgeKey {
    std::array<std::int32_t, 3> lower;
    std::uint8_t axis;
    bool operator==(const EdgeKey& o) const { return lower == o.lower && axis == o.axis; }
};

struct EdgeKeyHash {
    std::size_t operator()(const EdgeKey& k) const {
        std::uint64_t h = static_cast<std::uint32_t>(k.lower[0]);
        h = h * 0x9E3779B97F4A7C15ull + static_cast<std::uint32_t>(k.lower[1]);
        h = h * 0x9E3779B97F4A7C15ull + static_cast<std::uint32_t>(k.lower[2]);
        h = h * 0x9E3779B97F4A7C15ull + k.axis;
        return static_cast<std::size_t>(h ^ (h >> 29));
    }
};

// Numbers the merged mesh's vertices as the tiles come: a vertex that tiles share (by its
// edge) gets its number from the first tile that writes it.
class VertexJoiner {
public:
    /// The merged numbers of @p r's vertices, the tiles before it having been numbered.
    const std::vector<std::uint64_t>& number(const TileResult& r) {
        mIndex.resize(r.mesh.vertexCount());
        std::uint64_t next = mCount;
        std::size_t b = 0;
        for (std::size_t v = 0; v < mIndex.size(); ++v) {
            if (b < r.border.size() && r.border[b].vertex == v) {
                const auto [it, fresh] =
                    mShared.try_emplace(EdgeKey{r.border[b].lower, r.border[b].axis}, next);
                mIndex[v] = it->second;
                if (fresh) ++next;
                ++b;
            } else {
                mIndex[v] = next++;
            }
        }
        mCount = next;
        return mIndex;
    }

private:
    std::unordered_map<EdgeKey, std::uint64_t, EdgeKeyHash> mShared;
    std::vector<std::uint64_t> mIndex;
    std::uint64_t mCount = 0;
};

// Pass 1 of gap closing over the tiles' meshes, in merge order (GapCloser): the result is
// that of closeGaps() on the merged mesh, as an untiled run makes it.
void scanGaps(const TilePlan& plan, const std::function<TileResult(const TileIndex&)>& read,
              GapCloser& closer) {
    VertexJoiner joiner;
    std::vector<std::uint32_t> shared;
    for (const PlannedTile& t : plan.tiles) {
        const TileResult r = read(t.index);
        shared.clear();
        for (const BorderVertex& b : r.border) shared.push_back(b.vertex);
        closer.scan(r.mesh, joiner.number(r), shared);
    }
    closer.decide();
}

// The report's entry for one tile: its figures and its box, the column's x, y and the data's
// z widened by the band.
nlohmann::json tileEntry(const TilePlan& plan, const TileIndex& index, const TileResult& r,
                         double bandVoxels) {
    nlohmann::json entry = {{"index", index},
                            {"points", r.ownPoints},
                            {"points_with_halo", r.haloPoints},
                            {"vertices", r.mesh.vertexCount()},
                            {"triangles", r.mesh.triangleCount()},
                            {"active_voxels", r.activeVoxels},
                            {"seconds", r.seconds},
                            {"peak_rss_bytes", r.peakRss}};
    const CubeColumns cubes = plan.cubes(index);
    Vec3d bmin, bmax;
    for (int a = 0; a < 2; ++a) {
        bmin[a] = plan.origin[a] + plan.toLocal(cubes.lo[a], a);
        bmax[a] = plan.origin[a] + plan.toLocal(cubes.hi[a] + 1.0, a);
    }
    const double band = (bandVoxels + 1.0) * plan.voxelSize;
    bmin[2] = plan.origin[2] + plan.lo[2] - band;
    bmax[2] = plan.origin[2] + plan.hi[2] + band;
    entry["bounds"] = {{"min", bmin}, {"max", bmax}};
    return entry;
}

// The tiles' own leaves, disjoint, moved into one grid.
void addLeaves(openvdb::FloatGrid::Ptr& merged, openvdb::FloatGrid::Ptr grid) {
    if (!merged) {
        merged = std::move(grid);
        return;
    }
    std::vector<openvdb::FloatTree::LeafNodeType*> moved;
    grid->tree().stealNodes(moved);
    for (auto* leaf : moved) merged->tree().addLeaf(leaf);
}

// A merged mesh's part: to the writer, or into @p held by the writer's numbering (a vertex
// numbered as many as held has is new, a smaller number one that an earlier part gave).
void append(std::optional<MeshStreamWriter>& writer, std::optional<TriangleMesh>& held,
            const TriangleMesh& part, std::span<const std::uint64_t> index) {
    if (writer) {
        writer->append(part, index);
        return;
    }
    TriangleMesh& m = *held;
    if (part.vertexCount() > 0 && part.origin != m.origin)
        throw std::logic_error("merged mesh: every part must be in the plan's frame");
    for (std::size_t v = 0; v < index.size(); ++v) {
        if (index[v] > m.positions.size())
            throw std::logic_error("merged mesh: vertices must be numbered in order");
        if (index[v] < m.positions.size()) continue;
        m.positions.push_back(part.positions[v]);
        m.normals.push_back(part.normals[v]);
    }
    for (const auto& t : part.triangles) {
        m.triangles.push_back({static_cast<std::uint32_t>(index[t[0]]),
                               static_cast<std::uint32_t>(index[t[1]]),
                               static_cast<std::uint32_t>(index[t[2]])});
    }
}

}  // namespace

std::uint64_t TileRun::mergedVertexCount() const {
    std::uint64_t vertices = 0;
    std::unordered_set<EdgeKey, EdgeKeyHash> seen;
    for (const PlannedTile& t : mPlan.tiles) {
        auto [count, border] = readBorder(resultFile(t.index));
        vertices += count;
        for (const BorderVertex& b : border)
            vertices -= !seen.insert(EdgeKey{b.lower, b.axis}).second;
    }
    return vertices;
}

void TileRun::merge() {
    ScopedStage stage(mReport, "merge");
    mStageStart = std::chrono::steady_clock::now();
    const bool split = mTiles.splitTiles;
    // An empty result is an error, as in an untiled run, and is found before anything is
    // written. Only the border files are read for it when a mesh is asked for.
    const std::uint64_t mergedVertices = mOutputs.mesh.empty() ? 0 : mergedVertexCount();
    if (!mOutputs.allowEmpty) {
        bool empty = !mOutputs.mesh.empty() && mergedVertices == 0;
        if (mOutputs.mesh.empty()) {
            empty = std::all_of(mPlan.tiles.begin(), mPlan.tiles.end(), [&](const auto& t) {
                return readResult(resultFile(t.index)).activeVoxels == 0;
            });
        }
        if (empty) {
            throw EmptyResultError(mInput.string() +
                                   ": the surface is empty in every tile, so nothing was "
                                   "written. No point shaped it: check the normals (zero or "
                                   "invalid ones are left out) and the voxel size; "
                                   "--allow-empty writes the empty result (with --resume, from "
                                   "the finished tiles)");
        }
    }
    std::optional<MeshStreamWriter> writer;
    // Simplification needs the whole mesh: with it, the merged mesh is held (the same vertices
    // and triangles the writer would write, in its numbering) and simplified as an untiled run
    // simplifies its own, then written.
    const bool simplifyMerged = !split && mSettings.simplify.active() && !mOutputs.mesh.empty();
    std::optional<TriangleMesh> held;
    std::optional<GapCloser> closer;
    std::filesystem::path splitDir;
    const std::string ext = mOutputs.mesh.extension().string();
    if (split) {
        const std::filesystem::path main = !mOutputs.mesh.empty() ? mOutputs.mesh : mOutputs.vdb;
        splitDir = main.parent_path() / (main.stem().string() + "_tiles");
        std::error_code ec;
        std::filesystem::create_directories(splitDir, ec);
        if (ec) throw IoError(splitDir, "cannot create the tiles' folder: " + ec.message());
    } else if (!mOutputs.mesh.empty()) {
        if (mSettings.closeGaps) {
            closer.emplace(gapSettingsOf(mSettings, mPlan.voxelSize));
            scanGaps(
                mPlan, [&](const TileIndex& i) { return readResult(resultFile(i)); }, *closer);
        }
        if (simplifyMerged) {
            held.emplace();
            held->origin = mPlan.origin;
        } else {
            // Knowing the vertex count up front, the PLY writer puts every face in place.
            writer.emplace(mOutputs.mesh, mPlan.origin, true,
                           closer ? closer->editedVertexCount(mergedVertices) : mergedVertices);
        }
    }
    openvdb::FloatGrid::Ptr merged;
    VertexJoiner joiner;
    std::vector<std::uint64_t> index;
    nlohmann::json tiles = nlohmann::json::array();
    std::uint64_t vertices = 0, triangles = 0, active = 0, leaves = 0;
    SimplifyStats simplified;
    for (std::size_t t = 0; t < mPlan.tiles.size(); ++t) {
        const TileIndex& ti = mPlan.tiles[t].index;
        const TileResult r = readResult(resultFile(ti));
        active += r.activeVoxels;
        leaves += r.leaves;
        for (const std::string& w : r.warnings) mReport.warn("tile " + tileName(ti) + ": " + w);
        nlohmann::json entry = tileEntry(mPlan, ti, r, mSettings.bandVoxels);
        if (split) {
            TriangleMesh mesh = r.mesh;
            if (mSettings.simplify.active()) {
                // The tile's cut is its open border, which simplification keeps vertex for
                // vertex: the tiles still meet edge to edge.
                const SimplifyStats one =
                    simplifyMesh(mesh, mSettings.simplify.forVoxel(mPlan.voxelSize));
                simplified.trianglesBefore += one.trianglesBefore;
                simplified.error = std::max(simplified.error, one.error);
                entry["triangles_before_simplify"] = one.trianglesBefore;
            }
            if (!mOutputs.mesh.empty()) {
                const std::string name = "tile_" + tileName(ti) + ext;
                writeMesh(mesh, splitDir / name);
                entry["mesh"] = name;
            }
            vertices += mesh.vertexCount();
            triangles += mesh.triangleCount();
        } else if ((writer || held) && closer) {
            TriangleMesh edited;
            const bool changed = closer->edit(t, r.mesh, joiner.number(r), edited, index);
            append(writer, held, changed ? edited : r.mesh, index);
        } else if (writer || held) {
            append(writer, held, r.mesh, joiner.number(r));
        }
        if (!mOutputs.vdb.empty()) {
            const openvdb::GridPtrVec g = readVdbFile(gridFile(ti));
            auto grid = openvdb::GridBase::grid<openvdb::FloatGrid>(g.front());
            if (split) {
                const std::string name = "tile_" + tileName(ti) + ".vdb";
                openvdb::tools::signedFloodFill(grid->tree());
                writeReconstructionVdb({grid}, mInput, mPlan.voxelSize, mSettings, mOutputs,
                                       splitDir / name);
                entry["vdb"] = name;
            } else {
                addLeaves(merged, grid);
            }
        }
        tiles.push_back(entry);
        progress("merge", t + 1, mPlan.tiles.size(), 0);
    }
    if (writer || held) {
        if (closer) {
            const std::uint64_t before = writer ? writer->vertexCount() : held->vertexCount();
            TriangleMesh fills = closer->fills(mPlan.origin, before, index);
            fills.segments.clear();  // a tiled run has no segments
            append(writer, held, fills, index);
            reportGaps(closer->stats(), mReport);
        }
        if (writer) {
            writer->commit();
            vertices = writer->vertexCount();
            triangles = writer->triangleCount();
        } else {
            {
                ScopedStage simplifyStage(mReport, "simplify");
                reportSimplify(simplifyMesh(*held, mSettings.simplify.forVoxel(mPlan.voxelSize)),
                               mReport);
            }
            writeMesh(*held, mOutputs.mesh);
            vertices = held->vertexCount();
            triangles = held->triangleCount();
        }
    }
    if (merged) {
        openvdb::tools::signedFloodFill(merged->tree());
        writeReconstructionVdb({merged}, mInput, mPlan.voxelSize, mSettings, mOutputs,
                               mOutputs.vdb);
    }
    if (split) {
        nlohmann::json manifest = {{"creator", "vdbrecon " VDBRECON_VERSION},
                                   {"input", mInput.filename().string()},
                                   {"origin", mPlan.origin},
                                   {"voxel_size", mPlan.voxelSize},
                                   {"tile_size", mPlan.tileSize},
                                   {"points", mPlan.points},
                                   {"tiles", tiles}};
        AtomicFile file(splitDir / "manifest.json");
        file.stream() << manifest.dump(1) << "\n";
        file.commit();
        mReport.setText("tiles_folder", splitDir.string());
    }
    if (split && mSettings.simplify.active()) reportSimplify(simplified, mReport);
    mReport.setSection("tiles", tiles.dump());
    reportMerged(active, leaves, vertices, triangles);
    clearWorkFolder(mWork, true);
}

void TileRun::reportMerged(std::uint64_t active, std::uint64_t leaves, std::uint64_t vertices,
                           std::uint64_t triangles) {
    mReport.setText("input", mInput.string());
    mReport.setText("input_format", mPlan.format);
    mReport.setCount("points_read", static_cast<std::int64_t>(mPlan.points));
    mReport.setCount("points", static_cast<std::int64_t>(mPlan.points));
    mReport.setCount("points_skipped_invalid", static_cast<std::int64_t>(mPlan.skippedInvalid));
    mReport.setCount("points_skipped_no_return", static_cast<std::int64_t>(mPlan.skippedNoReturn));
    mReport.setValue("voxel_size", mPlan.voxelSize);
    mReport.setValue("band_voxels", mSettings.bandVoxels);
    mReport.setValue("core_voxels", mSettings.coreVoxels);
    mReport.setValue("stretch", mSettings.stretch);
    mReport.setText("vertices", placementName(mSettings.vertices));
    mReport.setText("topology", topologyName(mSettings.topology));
    mReport.setValue("tile_size", mPlan.tileSize);
    mReport.setCount("tiles", static_cast<std::int64_t>(mPlan.tiles.size()));
    mReport.setCount("active_voxels", static_cast<std::int64_t>(active));
    mReport.setCount("leaf_nodes", static_cast<std::int64_t>(leaves));
    mReport.setCount("vertices", static_cast<std::int64_t>(vertices));
    mReport.setCount("triangles", static_cast<std::int64_t>(triangles));
}

}  // namespace vdbrecon::detail
