// Triangle mesh files: OBJ, binary STL, OFF and ASCII PLY. I/O only; no geometry here.
//
// Writers print coordinates with 17 significant digits, so OBJ/OFF/PLY round-trip doubles exactly; STL
// stores 32-bit floats (and one normal per facet, computed from the vertices). Readers accept what the
// writers produce plus the common variants listed on ReadMesh.
#pragma once

#include <stdexcept>
#include <string>

#include "core/mesh.h"

namespace shapeprobe::sim {

/// Any failure to read or write a mesh file. what() reads "FILE:LINE: what is wrong" (LINE omitted for
/// binary files and for errors about the file as a whole).
class MeshIoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Writes `v x y z` and `f a b c` lines (1-based indices). @throws MeshIoError.
void WriteObj(const TriMesh& mesh, const std::string& path);
/// Writes a binary STL (80-byte header, little-endian float32). @throws MeshIoError.
void WriteBinaryStl(const TriMesh& mesh, const std::string& path);
/// Writes an OFF file. @throws MeshIoError.
void WriteOff(const TriMesh& mesh, const std::string& path);
/// Writes an ASCII PLY with `vertex` (x y z double) and `face` (vertex_indices) elements. @throws MeshIoError.
void WritePly(const TriMesh& mesh, const std::string& path);

/// Reads a mesh; the format comes from the extension (case-insensitive): .obj, .stl (binary or ASCII), .off,
/// .ply (ASCII). Polygons with more than three vertices are fanned into triangles. OBJ: `v`, `f` with
/// `i`, `i/t`, `i//n`, `i/t/n` and negative (relative) indices; other records ignored. STL: vertices with
/// identical coordinates are merged so the mesh is indexed. PLY: extra vertex properties and elements are
/// skipped. @throws MeshIoError naming the file and line.
TriMesh ReadMesh(const std::string& path);

}  // namespace shapeprobe::sim
