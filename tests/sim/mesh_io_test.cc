// Mesh files: round-trips through every writer and reader, the accepted variants, and errors that name
// the file and line.
#include "sim/mesh_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <string>

#include <unistd.h>

#include "core/mesh.h"

namespace shapeprobe::sim {
namespace {

constexpr double kFloat32Tol = 1e-6;  // [m] float32 rounding of unit-sized coordinates in STL

namespace fs = std::filesystem;

/// A fresh directory per test, removed at the end.
class MeshIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() / ("shapeprobe_mesh_io_" + std::string(info->name()) + "_" +
                                        std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name), std::ios::binary) << text;
    return Path(name);
  }
  fs::path dir_;
};

/// An octahedron with coordinates that do not survive a short decimal print.
TriMesh Octahedron() {
  TriMesh m;
  const double a = 1.0 / 3.0;
  m.vertices = {Vec3(a, 0, 0), Vec3(-a, 0, 0), Vec3(0, a, 0), Vec3(0, -a, 0), Vec3(0, 0, a), Vec3(0, 0, -0.1)};
  m.triangles = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  return m;
}

void ExpectSame(const TriMesh& a, const TriMesh& b) {
  ASSERT_EQ(a.vertices.size(), b.vertices.size());
  ASSERT_EQ(a.triangles.size(), b.triangles.size());
  for (size_t i = 0; i < a.vertices.size(); ++i) EXPECT_EQ(a.vertices[i], b.vertices[i]) << "vertex " << i;
  for (size_t i = 0; i < a.triangles.size(); ++i) EXPECT_EQ(a.triangles[i], b.triangles[i]) << "triangle " << i;
}

/// Expects `what()` of the MeshIoError thrown by ReadMesh(path) to contain `needle`.
void ExpectReadError(const std::string& path, const std::string& needle) {
  try {
    ReadMesh(path);
    ADD_FAILURE() << "no error reading " << path;
  } catch (const MeshIoError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

TEST_F(MeshIoTest, ObjOffPlyRoundTripExactly) {
  const TriMesh m = Octahedron();
  WriteObj(m, Path("m.obj"));
  WriteOff(m, Path("m.off"));
  WritePly(m, Path("m.PLY"));
  ExpectSame(ReadMesh(Path("m.obj")), m);
  ExpectSame(ReadMesh(Path("m.off")), m);
  ExpectSame(ReadMesh(Path("m.PLY")), m);
}

TEST_F(MeshIoTest, BinaryStlRoundTripMergesVerticesAndKeepsOrientation) {
  const TriMesh m = Octahedron();
  WriteBinaryStl(m, Path("m.stl"));
  EXPECT_EQ(fs::file_size(Path("m.stl")), 84u + 50u * m.triangles.size());
  const TriMesh r = ReadMesh(Path("m.stl"));
  ASSERT_EQ(r.vertices.size(), m.vertices.size());  // shared vertices merged back
  ASSERT_EQ(r.triangles.size(), m.triangles.size());
  for (size_t f = 0; f < m.triangles.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR((r.vertices[r.triangles[f][k]] - m.vertices[m.triangles[f][k]]).norm(), 0.0, kFloat32Tol);
    }
  }
  const MeshTopology t = AnalyzeTopology(r);
  EXPECT_TRUE(t.closed_manifold()) << t.Describe();
  EXPECT_TRUE(t.consistently_oriented());
  EXPECT_GT(SignedVolume(r), 0.0);
}

TEST_F(MeshIoTest, EmptyMeshRoundTrips) {
  for (const std::string name : {"e.obj", "e.off", "e.ply", "e.stl"}) {
    const std::string path = Path(name);
    if (name == "e.obj") WriteObj(TriMesh{}, path);
    if (name == "e.off") WriteOff(TriMesh{}, path);
    if (name == "e.ply") WritePly(TriMesh{}, path);
    if (name == "e.stl") WriteBinaryStl(TriMesh{}, path);
    const TriMesh r = ReadMesh(path);
    EXPECT_TRUE(r.vertices.empty()) << name;
    EXPECT_TRUE(r.triangles.empty()) << name;
  }
}

TEST_F(MeshIoTest, ObjVariants) {
  // Quads are fanned; slashes and negative (relative) indices; other records ignored.
  const std::string path = Write("v.obj",
                                 "# comment\r\nmtllib x.mtl\no thing\n"
                                 "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
                                 "f 1/1/1 2/1/1 3//1 4\n"
                                 "f -4 -2 -1\n");
  const TriMesh m = ReadMesh(path);
  ASSERT_EQ(m.vertices.size(), 4u);
  ASSERT_EQ(m.triangles.size(), 3u);
  EXPECT_EQ(m.triangles[0], (std::array<int, 3>{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (std::array<int, 3>{0, 2, 3}));
  EXPECT_EQ(m.triangles[2], (std::array<int, 3>{0, 2, 3}));
}

TEST_F(MeshIoTest, OffCountsOnHeaderLineAndPolygons) {
  const std::string path = Write("v.off", "OFF 4 1 0\n# corners\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n");
  const TriMesh m = ReadMesh(path);
  EXPECT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.triangles.size(), 2u);
}

TEST_F(MeshIoTest, PlySkipsExtraPropertiesAndElements) {
  const std::string path = Write("v.ply",
                                 "ply\nformat ascii 1.0\ncomment made by hand\n"
                                 "element vertex 3\nproperty float nx\nproperty float x\nproperty float y\n"
                                 "property float z\nproperty list uchar float extra\n"
                                 "element face 1\nproperty uchar flags\nproperty list uchar int vertex_index\n"
                                 "element edge 1\nproperty int a\nproperty int b\nend_header\n"
                                 "9 0 0 0 2 7 7\n9 1 0 0 0\n9 0 1 0 1 5\n"
                                 "3 3 0 1 2\n"
                                 "0 1\n");
  const TriMesh m = ReadMesh(path);
  ASSERT_EQ(m.vertices.size(), 3u);
  EXPECT_EQ(m.vertices[1], Vec3(1, 0, 0));
  EXPECT_EQ(m.vertices[2], Vec3(0, 1, 0));
  ASSERT_EQ(m.triangles.size(), 1u);
  EXPECT_EQ(m.triangles[0], (std::array<int, 3>{0, 1, 2}));
}

TEST_F(MeshIoTest, AsciiStl) {
  const std::string path = Write("a.stl",
                                 "solid t\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n"
                                 "   vertex 0 1 0\n  endloop\n endfacet\n facet normal 0 0 1\n  outer loop\n"
                                 "   vertex 1 0 0\n   vertex 1 1 0\n   vertex 0 1 0\n  endloop\n endfacet\nendsolid t\n");
  const TriMesh m = ReadMesh(path);
  EXPECT_EQ(m.vertices.size(), 4u);
  EXPECT_EQ(m.triangles.size(), 2u);
  EXPECT_EQ(AnalyzeTopology(m).boundary_edges, 4);
}

TEST_F(MeshIoTest, ErrorsNameFileAndLine) {
  ExpectReadError(Write("bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 zero\n"), "bad.obj:3: expected a number for z");
  ExpectReadError(Write("idx.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n"), "idx.obj:4: vertex index 3 out of range");
  ExpectReadError(Write("zero.obj", "v 0 0 0\nf 0 1 2\n"), "zero.obj:2: face vertex index 0");
  ExpectReadError(Write("short.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n"), "short.off:4: file ends after 2 of 3 vertices");
  ExpectReadError(Write("notoff.off", "COFF\n"), "notoff.off:1: expected 'OFF'");
  ExpectReadError(Write("bin.ply", "ply\nformat binary_little_endian 1.0\nend_header\n"),
                  "bin.ply:2: only 'format ascii' PLY is supported");
  ExpectReadError(Write("junk.stl", "not an stl at all, long enough to have a header of eighty-four bytes ......."),
                  "junk.stl: neither a binary STL");
  ExpectReadError(Path("missing.obj"), "missing.obj: cannot open for reading");
  ExpectReadError(Write("m.3ds", ""), "unknown mesh extension '3ds'");
}

TEST_F(MeshIoTest, WritersRejectBadIndicesAndUnwritablePaths) {
  TriMesh m = Octahedron();
  m.triangles.push_back({0, 1, 6});
  EXPECT_THROW(WriteObj(m, Path("x.obj")), MeshIoError);
  EXPECT_THROW(WriteOff(Octahedron(), Path("no/such/dir/x.off")), MeshIoError);
}

}  // namespace
}  // namespace shapeprobe::sim
