#pragma once
/// @file GapClosing.h
/// @brief Closing a reconstruction's small gaps: components too small to be surface are
/// removed, and holes no wider than the splat's support are filled. A mesh given whole and the
/// same mesh given in parts (a tiled run's tiles, joined vertex for vertex) get the same result.
///
/// The rules, in order:
/// 1. A connected component (triangles joined through shared vertices) of at most
///    GapSettings::fragmentTriangles triangles, or whose bounding box's diagonal is at most
///    GapSettings::fragmentSize long, is removed with its vertices, closed or open.
/// 2. Each boundary loop (directed boundary edges joined end to start) of what is left is
///    filled when it is simple (no vertex of it starts or ends a second boundary edge), at most
///    GapSettings::holePerimeter long, and its component has at least
///    GapSettings::trianglesPerHoleEdge triangles per edge of the loop, and its fan has an
///    area everywhere (no slit whose rim lies on one line with the centre). The fill is a fan of
///    triangles around one new vertex: the mean of the loop's vertices, with the normalized mean
///    of their normals, moved along that normal onto the sphere that the rim's normals describe
///    (exact to second order; the move at most half the rim's mean radius).
/// The last condition keeps open pieces open: a small island's outline is its only boundary,
/// about as long as the island is wide, and capping it would give it a second wall.

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "vdbrecon/mesh/TriangleMesh.h"

namespace vdbrecon {

struct GapSettings {
    /// Components of this many triangles or fewer go: 16 is a patch of about 3 x 3 cubes.
    std::uint32_t fragmentTriangles = 16;
    /// Components whose bounding box's diagonal is at most this long (world units) go too,
    /// however many triangles they have: reconstruct sets it to the splat's support radius,
    /// below which a piece is no surface the samples can tell (where a cube's surface needs
    /// vertices inside it, a piece of a few cubes has many triangles). 0: none.
    double fragmentSize = 0.0;
    double holePerimeter = 0.0;  ///< world units; loops up to this long are filled
    std::uint32_t trianglesPerHoleEdge = 8;
};

/// What closing the gaps did.
struct GapStats {
    std::uint64_t fragments = 0;          ///< components removed
    std::uint64_t fragmentTriangles = 0;  ///< their triangles
    std::uint64_t holesFilled = 0;
    std::uint64_t fillTriangles = 0;  ///< triangles added (one per edge of a filled loop)
    std::uint64_t loopsLeft = 0;      ///< boundary loops left open
    std::uint64_t boundaryEdgesLeft = 0;

    /// Adds @p o's counts (meshes closed one by one, e.g. one per segment).
    GapStats& operator+=(const GapStats& o) {
        fragments += o.fragments;
        fragmentTriangles += o.fragmentTriangles;
        holesFilled += o.holesFilled;
        fillTriangles += o.fillTriangles;
        loopsLeft += o.loopsLeft;
        boundaryEdgesLeft += o.boundaryEdgesLeft;
        return *this;
    }
};

/// @brief Closes the gaps of @p mesh in place (the rules above). Vertices keep their order,
/// less the removed ones; the fill vertices and triangles come last. A fill triangle takes the
/// segment id (when the mesh has them) of the triangle across its loop edge.
GapStats closeGaps(TriangleMesh& mesh, const GapSettings& settings);

/// @brief closeGaps() for a mesh given in parts, in two passes over the same parts in the same
/// order. The parts' vertices are numbered in the whole mesh as MeshStreamWriter::append()
/// takes them (a part's new vertices get the next numbers, the vertices it shares with an
/// earlier part that part's numbers).
///
/// Pass 1: scan() every part; then decide(). Pass 2: edit() every part and write what it
/// gives; then write fills() last. The result is the mesh closeGaps() makes of the whole.
class GapCloser {
public:
    explicit GapCloser(const GapSettings& settings);
    ~GapCloser();
    GapCloser(const GapCloser&) = delete;
    GapCloser& operator=(const GapCloser&) = delete;

    /// @brief Pass 1 for the next part. @p index: each vertex's number in the whole mesh
    /// (empty: its own index);
    /// @p shared: the local indices of the vertices that other parts may share (ascending), the
    /// only ones through which a component can continue into another part.
    void scan(const TriangleMesh& part, std::span<const std::uint64_t> index,
              std::span<const std::uint32_t> shared);

    /// @brief Ends pass 1: finds the fragments and the holes to fill.
    void decide();

    /// @brief Pass 2 for part @p p (counted from 0, as scanned). @p outIndex gets the numbers
    /// of the vertices in the edited whole mesh (removed vertices leave no gap in the
    /// numbering). When the part loses triangles or vertices, @p out gets what is left and
    /// true is returned (@p outIndex then numbers @p out's vertices); otherwise the part stays
    /// as it is.
    bool edit(std::size_t p, const TriangleMesh& part, std::span<const std::uint64_t> index,
              TriangleMesh& out, std::vector<std::uint64_t>& outIndex) const;

    /// @brief The fills, as a last part in @p origin's frame: the loops' vertices (their
    /// numbers from earlier parts) and the new ones, numbered from @p firstNew, the edited
    /// mesh's vertex count before them.
    TriangleMesh fills(const Vec3d& origin, std::uint64_t firstNew,
                       std::vector<std::uint64_t>& index) const;

    /// @brief The edited mesh's vertices, fills included (after decide()), given the whole
    /// mesh's count before editing.
    std::uint64_t editedVertexCount(std::uint64_t vertices) const;

    const GapStats& stats() const;

private:
    friend GapStats closeGaps(TriangleMesh& mesh, const GapSettings& settings);
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

}  // namespace vdbrecon
