// vdbrecon check MESH [--ref REF]: topology of a mesh and, with a reference, its distance.
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "Commands.h"
#include "vdbrecon/mesh/MeshCheck.h"
#include "vdbrecon/mesh/MeshIo.h"

namespace vdbrecon::cli {

namespace {
// Exit code of a successful check whose mesh is not closed or not manifold (main.cpp lists every
// exit code; the README documents them).
constexpr int kExitOpenOrNonManifold = 6;
}  // namespace

Command addCheckCommand(CLI::App& app) {
    struct Options {
        std::string input, reference;
        double threshold = 0.0;
        std::size_t samples = 200'000;
        bool json = false;
    };
    auto o = std::make_shared<Options>();
    CLI::App* sub = app.add_subcommand(
        "check",
        "Check a mesh: boundary and non-manifold edges and vertices, orientation, "
        "components, Euler characteristic, degenerate triangles; with --ref, Chamfer "
        "and Hausdorff distances and F-score. Exit code 0 when closed and manifold, 6 "
        "when not");
    sub->add_option("mesh", o->input, "Mesh to check (.ply, .obj or .stl)")->required();
    sub->add_option("--ref", o->reference, "Reference mesh to measure distances against");
    sub->add_option("--threshold", o->threshold,
                    "F-score distance, world units (default: 1% of the reference's diagonal)");
    sub->add_option("--samples", o->samples,
                    "Points inside each mesh's triangles, weighted by area, measured besides "
                    "its vertices (default 200000; raise it for meshes of millions of "
                    "triangles)")
        ->check(CLI::PositiveNumber);
    sub->add_flag("--json", o->json, "Print JSON instead of text");
    return {sub, [o] {
                const TriangleMesh mesh = readMesh(o->input);
                const MeshCheck c = checkMesh(mesh);
                nlohmann::ordered_json j;
                j["file"] = o->input;
                j["vertices"] = c.vertices;
                j["unreferenced_vertices"] = c.unreferencedVertices;
                j["edges"] = c.edges;
                j["triangles"] = c.triangles;
                j["boundary_edges"] = c.boundaryEdges;
                j["non_manifold_edges"] = c.nonManifoldEdges;
                j["non_manifold_vertices"] = c.nonManifoldVertices;
                j["misoriented_edges"] = c.misorientedEdges;
                j["degenerate_triangles"] = c.degenerateTriangles;
                j["duplicate_triangles"] = c.duplicateTriangles;
                j["coincident_vertices"] = c.coincidentVertices;
                j["components"] = c.components;
                j["euler_characteristic"] = c.eulerCharacteristic;
                j["area"] = c.area;
                j["closed"] = c.closed();
                j["manifold"] = c.manifold();
                j["oriented"] = c.oriented();
                if (!o->reference.empty()) {
                    const MeshDistance d =
                        compareMeshes(mesh, readMesh(o->reference), o->threshold, o->samples);
                    j["reference"] = o->reference;
                    j["chamfer"] = d.chamfer;
                    j["hausdorff"] = d.hausdorff;
                    j["mesh_to_reference"] = d.meshToReference;
                    j["reference_to_mesh"] = d.referenceToMesh;
                    j["threshold"] = d.threshold;
                    j["samples"] = o->samples;
                    j["precision"] = d.precision;
                    j["recall"] = d.recall;
                    j["f_score"] = d.fScore;
                }
                if (o->json) {
                    std::cout << j.dump(2) << "\n";
                } else {
                    for (const auto& [k, v] : j.items()) {
                        std::string key = k + ":";
                        key.resize(std::max<std::size_t>(key.size() + 1, 24), ' ');
                        std::cout << key << (v.is_string() ? v.get<std::string>() : v.dump())
                                  << "\n";
                    }
                }
                return c.closed() && c.manifold() ? 0 : kExitOpenOrNonManifold;
            }};
}

}  // namespace vdbrecon::cli
