#pragma once
/// @file VertexPlacement.h
/// @brief How marching cubes places its vertices and meshes ambiguous cubes
/// (MarchingCubesSettings), apart from the extractor so that settings can name them without
/// OpenVDB's headers.

namespace vdbrecon {

/// Where a vertex lies on its cube edge.
enum class VertexPlacement {
    /// The linear interpolation of the edge's two values crosses the isovalue there
    /// (Lorensen and Cline; the default).
    Linear,
    /// For signed-distance level sets with cubic voxels: the crossing of the cubic through the
    /// four values along the edge's line (linear where one is outside the band), then a move
    /// along the normal by the mean curvature so the facets straddle a curved surface instead of
    /// lying on its concave side. Other grids are meshed as Linear.
    Fitted,
};

/// "linear" or "fitted": the name options, reports and fingerprints use.
inline const char* placementName(VertexPlacement p) {
    return p == VertexPlacement::Fitted ? "fitted" : "linear";
}

/// How a cube whose surface the labels of its corners leave ambiguous is meshed.
enum class MeshTopology {
    /// As the trilinear interpolant of the cube's values is (the default): faces by the
    /// asymptotic decider, the interior by an exact test, with up to three vertices inside a
    /// cube where its surface needs them (MarchingCubesTable.h).
    Exact,
    /// By one rule on the labels alone (each ambiguous face separates its corners at or above
    /// the isovalue): closed meshes, but the topology may differ from the samples'.
    Fast,
};

/// "exact" or "fast": the name options, reports and fingerprints use.
inline const char* topologyName(MeshTopology t) {
    return t == MeshTopology::Fast ? "fast" : "exact";
}

}  // namespace vdbrecon
