#!/usr/bin/env python3
"""Open3D's Screened Poisson on a point file with normals, as docs/benchmarks.md's quality
benchmark runs it (shared/docs/evaluation.md): nothing trimmed. Usage:
    OMP_WAIT_POLICY=passive scripts/poisson.py POINTS.ply DEPTH OUT.ply"""
import sys

import open3d as o3d

points, depth, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
pcd = o3d.io.read_point_cloud(points)
if not pcd.has_normals():
    sys.exit(f"{points}: no normals")
mesh, _ = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
o3d.io.write_triangle_mesh(out, mesh)
