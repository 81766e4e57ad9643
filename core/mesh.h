// A triangle mesh as the core outputs it (vertices are samples of S) and the topological checks that the
// tests and metrics rely on.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/geometry.h"

namespace shapeprobe {

/// Indexed triangle mesh. Invariant: every index in `triangles` is < vertices.size().
/// Orientation: counter-clockwise seen from outside (normals point out of the object).
struct TriMesh {
  std::vector<Vec3> vertices;
  std::vector<std::array<int, 3>> triangles;
};

/// Topology of a triangle mesh, measured (not assumed).
struct MeshTopology {
  int vertices = 0;          ///< referenced vertices
  int edges = 0;
  int faces = 0;
  int components = 0;        ///< connected components (through shared edges)
  int boundary_edges = 0;    ///< edges with one incident face
  int nonmanifold_edges = 0; ///< edges with more than two incident faces
  int nonmanifold_vertices = 0;  ///< vertices whose link is not a single cycle (more than one umbrella)
  int inconsistent_edges = 0;    ///< interior edges traversed in the same direction by both faces
  int degenerate_faces = 0;      ///< faces with a repeated vertex index
  std::vector<int> genus;        ///< per component, from the Euler characteristic (valid when closed)
  bool closed_manifold() const {
    return faces > 0 && boundary_edges == 0 && nonmanifold_edges == 0 && nonmanifold_vertices == 0 &&
           degenerate_faces == 0;
  }
  bool consistently_oriented() const { return inconsistent_edges == 0; }
  std::string Describe() const;
};

/// Measures the topology of `mesh`.
MeshTopology AnalyzeTopology(const TriMesh& mesh);

/// The faces that keep `mesh` from being a closed 2-manifold, in increasing order: those on a boundary edge
/// (one face) or a non-manifold edge (more than two), those at a non-manifold vertex (more than one
/// umbrella), and degenerate ones. Empty exactly when the mesh is a closed 2-manifold or has no face.
std::vector<int> DefectFaces(const TriMesh& mesh);

/// Signed volume enclosed by a closed mesh (positive when oriented outward) [m^3].
double SignedVolume(const TriMesh& mesh);

/// Distance from p to the closed triangle (a, b, c) [m]; degenerate triangles allowed.
double PointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

/// Splits a mesh into its connected components (by shared edges), vertices re-indexed.
std::vector<TriMesh> SplitComponents(const TriMesh& mesh);

}  // namespace shapeprobe
