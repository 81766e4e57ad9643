// Topology of indexed triangle meshes, measured combinatorially (no geometry except SignedVolume).
//
// Conventions (shared by AnalyzeTopology and SplitComponents):
//  - A face's edges are its distinct unordered vertex pairs, so a degenerate face (a repeated index) has one
//    edge or none. Degenerate faces count in `faces`, `edges` and connectivity, but not in the incidence
//    measures (boundary, non-manifold, orientation, umbrellas), which they would only confuse.
//  - Components are connected through shared edges. Two closed surfaces touching at one vertex are two
//    components (and that vertex is non-manifold).
#include "core/mesh.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <sstream>
#include <stdexcept>
#include <string>
#include <unordered_map>
#include <utility>

namespace shapeprobe {
namespace {

/// Union-find over [0, n) with path halving.
class DisjointSets {
 public:
  explicit DisjointSets(int n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int Find(int x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void Union(int a, int b) {
    a = Find(a);
    b = Find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

uint64_t EdgeKey(int a, int b) {
  if (a > b) std::swap(a, b);
  return (static_cast<uint64_t>(static_cast<uint32_t>(a)) << 32) | static_cast<uint32_t>(b);
}

bool IsDegenerate(const std::array<int, 3>& t) { return t[0] == t[1] || t[1] == t[2] || t[0] == t[2]; }

/// One directed use of an undirected edge by a face: the face traverses it from `from` to the other end.
struct EdgeUse {
  int face;
  int from;
};

/// Per undirected edge (sorted by key): the non-degenerate faces using it, and every face (degenerate
/// included) touching it, each in face order. Flat arrays: edge e's faces are faces[face_begin[e] ..
/// face_begin[e + 1]), its uses uses[use_begin[e] .. use_begin[e + 1]).
struct EdgeTable {
  std::vector<uint64_t> keys;
  std::vector<int> face_begin, faces;  ///< all faces, for connectivity
  std::vector<int> use_begin;
  std::vector<EdgeUse> uses;           ///< non-degenerate faces only
  int size() const { return static_cast<int>(keys.size()); }
  int FaceCount(int e) const { return face_begin[e + 1] - face_begin[e]; }
  int UseCount(int e) const { return use_begin[e + 1] - use_begin[e]; }
  const EdgeUse& Use(int e, int k) const { return uses[use_begin[e] + k]; }
};

EdgeTable BuildEdges(const TriMesh& mesh) {
  struct Entry {
    uint64_t key;
    int face;
    int from;
    bool degenerate;
  };
  std::vector<Entry> entries;
  entries.reserve(3 * mesh.triangles.size());
  for (int f = 0; f < static_cast<int>(mesh.triangles.size()); ++f) {
    const auto& t = mesh.triangles[f];
    const bool degenerate = IsDegenerate(t);
    for (int k = 0; k < 3; ++k) {
      const int a = t[k];
      const int b = t[(k + 1) % 3];
      if (a != b) entries.push_back({EdgeKey(a, b), f, a, degenerate});
    }
  }
  // Stable: an edge's entries stay in face order.
  std::stable_sort(entries.begin(), entries.end(), [](const Entry& x, const Entry& y) { return x.key < y.key; });
  EdgeTable table;
  table.faces.reserve(entries.size());
  table.uses.reserve(entries.size());
  for (size_t k = 0; k < entries.size(); ++k) {
    const Entry& x = entries[k];
    if (k == 0 || x.key != entries[k - 1].key) {
      table.keys.push_back(x.key);
      table.face_begin.push_back(static_cast<int>(table.faces.size()));
      table.use_begin.push_back(static_cast<int>(table.uses.size()));
    }
    if (table.faces.size() == static_cast<size_t>(table.face_begin.back()) || table.faces.back() != x.face)
      table.faces.push_back(x.face);
    if (!x.degenerate) table.uses.push_back({x.face, x.from});
  }
  table.face_begin.push_back(static_cast<int>(table.faces.size()));
  table.use_begin.push_back(static_cast<int>(table.uses.size()));
  return table;
}

/// Component id (0-based, in order of first face) of every face, through shared edges.
std::vector<int> FaceComponents(const TriMesh& mesh, const EdgeTable& edges, int* count) {
  const int nf = static_cast<int>(mesh.triangles.size());
  DisjointSets sets(nf);
  for (int e = 0; e < edges.size(); ++e) {
    const int* fs = &edges.faces[edges.face_begin[e]];
    for (int i = 1; i < edges.FaceCount(e); ++i) sets.Union(fs[0], fs[i]);
  }
  // A root is its set's smallest face (Union keeps the smaller): ids in order of first face.
  std::vector<int> comp(nf, -1);
  int ids = 0;
  for (int f = 0; f < nf; ++f) {
    const int root = sets.Find(f);
    comp[f] = root == f ? ids++ : comp[root];
  }
  *count = ids;
  return comp;
}

void CheckIndices(const TriMesh& mesh) {
  const int nv = static_cast<int>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int v : mesh.triangles[f]) {
      if (v < 0 || v >= nv) {
        throw std::invalid_argument("TriMesh: triangle " + std::to_string(f) + " has vertex index " +
                                    std::to_string(v) + " (allowed 0.." + std::to_string(nv - 1) + ")");
      }
    }
  }
}

/// Whether each vertex is non-manifold: the non-degenerate faces around it that share an edge (v, w) form
/// more than one group (umbrella). A manifold vertex (interior or on the boundary) has exactly one; more means
/// the surface pinches there.
std::vector<char> PinchedVertices(const TriMesh& mesh) {
  const int nf = static_cast<int>(mesh.triangles.size());
  const int nv = static_cast<int>(mesh.vertices.size());
  std::vector<char> pinched(nv, 0);
  // The non-degenerate faces at each vertex, flat: vertex v's are at_vertex[vertex_begin[v] ..
  // vertex_begin[v + 1]), in face order.
  std::vector<int> vertex_begin(nv + 1, 0);
  for (int f = 0; f < nf; ++f) {
    if (IsDegenerate(mesh.triangles[f])) continue;
    for (int v : mesh.triangles[f]) ++vertex_begin[v + 1];
  }
  std::partial_sum(vertex_begin.begin(), vertex_begin.end(), vertex_begin.begin());
  std::vector<int> at_vertex(vertex_begin[nv]);
  {
    std::vector<int> fill(vertex_begin.begin(), vertex_begin.end() - 1);
    for (int f = 0; f < nf; ++f) {
      if (IsDegenerate(mesh.triangles[f])) continue;
      for (int v : mesh.triangles[f]) at_vertex[fill[v]++] = f;
    }
  }
  std::vector<std::pair<int, int>> first_face_at_w;  // (w, first face index at v with an edge v-w)
  for (int v = 0; v < nv; ++v) {
    const int* fs = at_vertex.data() + vertex_begin[v];
    const int n = vertex_begin[v + 1] - vertex_begin[v];
    if (n < 2) continue;
    // Local union-find over the faces at v, joined through the other endpoint w of their edges at v.
    first_face_at_w.clear();
    DisjointSets sets(n);
    for (int i = 0; i < n; ++i) {
      for (int w : mesh.triangles[fs[i]]) {
        if (w == v) continue;
        const auto it = std::find_if(first_face_at_w.begin(), first_face_at_w.end(),
                                     [w](const std::pair<int, int>& x) { return x.first == w; });
        if (it == first_face_at_w.end()) first_face_at_w.emplace_back(w, i);
        else sets.Union(it->second, i);
      }
    }
    int groups = 0;
    for (int i = 0; i < n; ++i) groups += sets.Find(i) == i;
    pinched[v] = groups > 1;
  }
  return pinched;
}

}  // namespace

std::string MeshTopology::Describe() const {
  std::ostringstream out;
  out << "V=" << vertices << " E=" << edges << " F=" << faces << " components=" << components << " genus=[";
  for (size_t i = 0; i < genus.size(); ++i) out << (i ? "," : "") << genus[i];
  out << "] boundary_edges=" << boundary_edges << " nonmanifold_edges=" << nonmanifold_edges
      << " nonmanifold_vertices=" << nonmanifold_vertices << " inconsistent_edges=" << inconsistent_edges
      << " degenerate_faces=" << degenerate_faces << (closed_manifold() ? " closed_manifold" : " not_closed_manifold")
      << (consistently_oriented() ? " oriented" : " not_oriented");
  return out.str();
}

MeshTopology AnalyzeTopology(const TriMesh& mesh) {
  CheckIndices(mesh);
  MeshTopology topo;
  const int nf = static_cast<int>(mesh.triangles.size());
  const int nv = static_cast<int>(mesh.vertices.size());
  topo.faces = nf;

  std::vector<char> referenced(nv, 0);
  for (const auto& t : mesh.triangles) {
    for (int v : t) referenced[v] = 1;
    if (IsDegenerate(t)) ++topo.degenerate_faces;
  }
  topo.vertices = static_cast<int>(std::count(referenced.begin(), referenced.end(), 1));

  const EdgeTable edges = BuildEdges(mesh);
  topo.edges = edges.size();
  for (int e = 0; e < edges.size(); ++e) {
    const int n = edges.UseCount(e);
    if (n == 1) ++topo.boundary_edges;
    if (n > 2) ++topo.nonmanifold_edges;
    if (n == 2 && edges.Use(e, 0).from == edges.Use(e, 1).from) ++topo.inconsistent_edges;
  }

  const std::vector<char> pinched = PinchedVertices(mesh);
  topo.nonmanifold_vertices = static_cast<int>(std::count(pinched.begin(), pinched.end(), 1));

  // Genus per component from chi = V - E + F = 2 - 2g - b, b the number of boundary loops (connected
  // pieces of the boundary-edge graph). Meaningful for orientable manifold components; -1 when chi
  // does not give a non-negative integer.
  std::vector<int> comp = FaceComponents(mesh, edges, &topo.components);
  std::vector<int64_t> comp_v(topo.components, 0), comp_e(topo.components, 0), comp_f(topo.components, 0);
  for (int f = 0; f < nf; ++f) ++comp_f[comp[f]];
  for (int e = 0; e < edges.size(); ++e) ++comp_e[comp[edges.faces[edges.face_begin[e]]]];
  // Each vertex counts once in every component it belongs to: (vertex, component) pairs, deduplicated.
  std::vector<std::pair<int, int>> vertex_comps;
  vertex_comps.reserve(3 * static_cast<size_t>(nf));
  for (int f = 0; f < nf; ++f) {
    for (int v : mesh.triangles[f]) vertex_comps.emplace_back(v, comp[f]);
  }
  std::sort(vertex_comps.begin(), vertex_comps.end());
  vertex_comps.erase(std::unique(vertex_comps.begin(), vertex_comps.end()), vertex_comps.end());
  for (const auto& vc : vertex_comps) ++comp_v[vc.second];
  // Boundary loops: union the endpoints of boundary edges, count sets per component.
  DisjointSets boundary(nv);
  for (int e = 0; e < edges.size(); ++e) {
    if (edges.UseCount(e) != 1) continue;
    const uint64_t key = edges.keys[e];
    boundary.Union(static_cast<int>(key >> 32), static_cast<int>(key & 0xffffffffu));
  }
  std::vector<int64_t> comp_loops(topo.components, 0);
  std::vector<char> loop_counted(nv, 0);  // by the loop's root vertex
  for (int e = 0; e < edges.size(); ++e) {
    if (edges.UseCount(e) != 1) continue;
    const int root = boundary.Find(static_cast<int>(edges.keys[e] >> 32));
    if (!loop_counted[root]) loop_counted[root] = 1, ++comp_loops[comp[edges.Use(e, 0).face]];
  }
  topo.genus.resize(topo.components);
  for (int c = 0; c < topo.components; ++c) {
    const int64_t twice_genus = 2 - (comp_v[c] - comp_e[c] + comp_f[c]) - comp_loops[c];
    topo.genus[c] = (twice_genus >= 0 && twice_genus % 2 == 0) ? static_cast<int>(twice_genus / 2) : -1;
  }
  return topo;
}

std::vector<int> DefectFaces(const TriMesh& mesh) {
  CheckIndices(mesh);
  const int nf = static_cast<int>(mesh.triangles.size());
  std::vector<char> defect(nf, 0);
  const EdgeTable edges = BuildEdges(mesh);
  for (int e = 0; e < edges.size(); ++e) {
    const int n = edges.UseCount(e);
    if (n == 2) continue;
    for (int k = 0; k < n; ++k) defect[edges.Use(e, k).face] = 1;
  }
  const std::vector<char> pinched = PinchedVertices(mesh);
  for (int f = 0; f < nf; ++f) {
    const auto& t = mesh.triangles[f];
    if (IsDegenerate(t) || pinched[t[0]] || pinched[t[1]] || pinched[t[2]]) defect[f] = 1;
  }
  std::vector<int> out;
  for (int f = 0; f < nf; ++f)
    if (defect[f]) out.push_back(f);
  return out;
}

double SignedVolume(const TriMesh& mesh) {
  CheckIndices(mesh);
  if (mesh.triangles.empty()) return 0.0;
  // Divergence theorem with the apex at a vertex of the mesh: same value for a closed mesh, smaller
  // cancellation error than the origin when the mesh is far from it.
  const Vec3 apex = mesh.vertices[mesh.triangles[0][0]];
  double six_volume = 0.0;
  for (const auto& t : mesh.triangles) {
    const Vec3 a = mesh.vertices[t[0]] - apex;
    const Vec3 b = mesh.vertices[t[1]] - apex;
    const Vec3 c = mesh.vertices[t[2]] - apex;
    six_volume += a.dot(b.cross(c));
  }
  return six_volume / 6.0;
}

std::vector<TriMesh> SplitComponents(const TriMesh& mesh) {
  CheckIndices(mesh);
  const EdgeTable edges = BuildEdges(mesh);
  int count = 0;
  const std::vector<int> comp = FaceComponents(mesh, edges, &count);
  std::vector<TriMesh> parts(count);
  std::vector<std::unordered_map<int, int>> remap(count);
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    TriMesh& part = parts[comp[f]];
    auto& map = remap[comp[f]];
    std::array<int, 3> t;
    for (int k = 0; k < 3; ++k) {
      const int v = mesh.triangles[f][k];
      auto [it, inserted] = map.emplace(v, static_cast<int>(part.vertices.size()));
      if (inserted) part.vertices.push_back(mesh.vertices[v]);
      t[k] = it->second;
    }
    part.triangles.push_back(t);
  }
  return parts;
}

double PointTriangleDistance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Closest point on a triangle (Ericson, Real-Time Collision Detection, 5.1.5).
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return ap.norm();
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return bp.norm();
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return (p - (a + d1 / (d1 - d3) * ab)).norm();
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return cp.norm();
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return (p - (a + d2 / (d2 - d6) * ac)).norm();
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    return (p - (b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b))).norm();
  }
  const double denom = 1.0 / (va + vb + vc);
  return (p - (a + ab * (vb * denom) + ac * (vc * denom))).norm();
}

}  // namespace shapeprobe
