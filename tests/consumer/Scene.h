#pragma once
#include "vdbrecon/mesh/TriangleMesh.h"

/// A unit tetrahedron, outward-facing.
vdbrecon::TriangleMesh tetrahedron();
