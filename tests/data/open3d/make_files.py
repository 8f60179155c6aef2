#!/usr/bin/env python3
"""Writes the files of this folder with Open3D's own writers (Debian's python3-open3d 0.16),
so that vdbrecon's readers are tested on files that neither they nor the project's writers
produced. The contents are exact in float: tests/engine/io/OtherToolsTest.cpp rebuilds them
with the same formulas and compares value for value.

Run from this folder: OMP_WAIT_POLICY=passive /usr/bin/python3 make_files.py
"""
import numpy as np
import open3d as o3d

AXES = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


def lattice_cloud():
    # 64 points: x, y, z on a 4 x 4 x 4 lattice of steps 0.5, 0.25, 0.125 around (10, 20, 30);
    # normals along the six axes in turn; colours k/255 for integer k.
    pts, nrm, col = [], [], []
    for i in range(64):
        pts.append((10 + 0.5 * (i % 4), 20 + 0.25 * (i // 4 % 4), 30 + 0.125 * (i // 16)))
        nrm.append(AXES[i % 6])
        col.append(((i * 4) % 256 / 255, (255 - i * 3) / 255, (i * 7) % 256 / 255))
    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.array(pts, dtype=np.float64))
    pc.normals = o3d.utility.Vector3dVector(np.array(nrm, dtype=np.float64))
    pc.colors = o3d.utility.Vector3dVector(np.array(col, dtype=np.float64))
    return pc


def unit_cube():
    mesh = o3d.geometry.TriangleMesh.create_box(1.0, 1.0, 1.0)
    mesh.compute_vertex_normals()
    return mesh


pc = lattice_cloud()
o3d.io.write_point_cloud("lattice_binary.ply", pc, write_ascii=False)
o3d.io.write_point_cloud("lattice_ascii.ply", pc, write_ascii=True)
o3d.io.write_point_cloud("lattice_ascii.pcd", pc, write_ascii=True)
o3d.io.write_point_cloud("lattice_binary.pcd", pc, write_ascii=False, compressed=False)
o3d.io.write_point_cloud("lattice_compressed.pcd", pc, write_ascii=False, compressed=True)
o3d.io.write_point_cloud("lattice.xyz", pc)
o3d.io.write_point_cloud("lattice.xyzn", pc)
o3d.io.write_point_cloud("lattice.pts", pc)

cube = unit_cube()
o3d.io.write_triangle_mesh("cube_binary.ply", cube, write_ascii=False)
o3d.io.write_triangle_mesh("cube_ascii.ply", cube, write_ascii=True)
o3d.io.write_triangle_mesh("cube.obj", cube)
o3d.io.write_triangle_mesh("cube.stl", cube)
