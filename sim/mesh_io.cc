#include "sim/mesh_io.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

namespace shapeprobe::sim {
namespace {

static_assert(std::endian::native == std::endian::little, "binary STL I/O assumes a little-endian host");

[[noreturn]] void Fail(const std::string& path, int line, const std::string& what) {
  throw MeshIoError(line > 0 ? path + ":" + std::to_string(line) + ": " + what : path + ": " + what);
}

std::ofstream OpenForWrite(const std::string& path, bool binary) {
  std::ofstream out(path, binary ? std::ios::binary | std::ios::trunc : std::ios::trunc);
  if (!out) Fail(path, 0, "cannot open for writing");
  if (!binary) out.precision(17);
  return out;
}

void FinishWrite(std::ofstream& out, const std::string& path) {
  out.flush();
  if (!out) Fail(path, 0, "write failed");
}

void CheckMesh(const TriMesh& mesh, const std::string& path) {
  const int nv = static_cast<int>(mesh.vertices.size());
  for (size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (int v : mesh.triangles[f]) {
      if (v < 0 || v >= nv) {
        Fail(path, 0, "not written: triangle " + std::to_string(f) + " has vertex index " + std::to_string(v) +
                          " (allowed 0.." + std::to_string(nv - 1) + ")");
      }
    }
  }
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

/// Lines of a text file with their 1-based numbers; '\r' stripped.
class LineReader {
 public:
  explicit LineReader(const std::string& path) : path_(path), in_(path) {
    if (!in_) Fail(path, 0, "cannot open for reading");
  }
  /// Next line that is neither blank nor (when `comment` is non-zero) a comment; false at end of file.
  bool Next(std::string* line, char comment = 0) {
    while (std::getline(in_, *line)) {
      ++number_;
      if (!line->empty() && line->back() == '\r') line->pop_back();
      const size_t first = line->find_first_not_of(" \t");
      if (first == std::string::npos) continue;
      if (comment && (*line)[first] == comment) continue;
      return true;
    }
    return false;
  }
  int number() const { return number_; }
  [[noreturn]] void Error(const std::string& what) const { Fail(path_, number_, what); }

 private:
  std::string path_;
  std::ifstream in_;
  int number_ = 0;
};

double ParseDouble(const std::string& token, const LineReader& reader, const char* what) {
  try {
    size_t used = 0;
    const double value = std::stod(token, &used);
    if (used != token.size()) throw std::invalid_argument(token);
    if (!std::isfinite(value)) reader.Error(std::string(what) + " '" + token + "' is not finite");
    return value;
  } catch (const std::logic_error&) {
    reader.Error(std::string("expected a number for ") + what + ", found '" + token + "'");
  }
}

long long ParseInt(const std::string& token, const LineReader& reader, const char* what) {
  try {
    size_t used = 0;
    const long long value = std::stoll(token, &used);
    if (used != token.size()) throw std::invalid_argument(token);
    return value;
  } catch (const std::logic_error&) {
    reader.Error(std::string("expected an integer for ") + what + ", found '" + token + "'");
  }
}

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> tokens;
  for (std::string t; in >> t;) tokens.push_back(t);
  return tokens;
}

/// Appends the fan triangulation of polygon `poly` after checking its indices against `nv`.
void AddPolygon(const std::vector<long long>& poly, size_t nv, const LineReader& reader, TriMesh* mesh) {
  if (poly.size() < 3) reader.Error("face with " + std::to_string(poly.size()) + " vertices (need >= 3)");
  for (long long v : poly) {
    if (v < 0 || v >= static_cast<long long>(nv)) {
      reader.Error("vertex index " + std::to_string(v) + " out of range (0-based, " + std::to_string(nv) +
                   " vertices so far)");
    }
  }
  for (size_t k = 1; k + 1 < poly.size(); ++k) {
    mesh->triangles.push_back({static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1])});
  }
}

TriMesh ReadObj(const std::string& path) {
  LineReader reader(path);
  TriMesh mesh;
  for (std::string line; reader.Next(&line, '#');) {
    const std::vector<std::string> t = Tokens(line);
    if (t[0] == "v") {
      if (t.size() < 4) reader.Error("vertex needs 3 coordinates");
      mesh.vertices.emplace_back(ParseDouble(t[1], reader, "x"), ParseDouble(t[2], reader, "y"),
                                 ParseDouble(t[3], reader, "z"));
    } else if (t[0] == "f") {
      std::vector<long long> poly;
      for (size_t k = 1; k < t.size(); ++k) {
        const long long i = ParseInt(t[k].substr(0, t[k].find('/')), reader, "face vertex index");
        if (i == 0) reader.Error("face vertex index 0 (OBJ indices start at 1)");
        poly.push_back(i > 0 ? i - 1 : static_cast<long long>(mesh.vertices.size()) + i);
      }
      AddPolygon(poly, mesh.vertices.size(), reader, &mesh);
    }
  }
  return mesh;
}

TriMesh ReadOff(const std::string& path) {
  LineReader reader(path);
  std::string line;
  if (!reader.Next(&line, '#')) reader.Error("empty file (expected 'OFF')");
  std::vector<std::string> t = Tokens(line);
  if (t[0] != "OFF") reader.Error("expected 'OFF', found '" + t[0] + "'");
  t.erase(t.begin());
  if (t.empty()) {
    if (!reader.Next(&line, '#')) reader.Error("missing vertex and face counts");
    t = Tokens(line);
  }
  if (t.size() < 2) reader.Error("expected 'nv nf [ne]'");
  const long long nv = ParseInt(t[0], reader, "vertex count");
  const long long nf = ParseInt(t[1], reader, "face count");
  if (nv < 0 || nf < 0) reader.Error("negative counts");
  TriMesh mesh;
  mesh.vertices.reserve(nv);
  for (long long i = 0; i < nv; ++i) {
    if (!reader.Next(&line, '#')) reader.Error("file ends after " + std::to_string(i) + " of " + std::to_string(nv) + " vertices");
    t = Tokens(line);
    if (t.size() < 3) reader.Error("vertex needs 3 coordinates");
    mesh.vertices.emplace_back(ParseDouble(t[0], reader, "x"), ParseDouble(t[1], reader, "y"),
                               ParseDouble(t[2], reader, "z"));
  }
  for (long long i = 0; i < nf; ++i) {
    if (!reader.Next(&line, '#')) reader.Error("file ends after " + std::to_string(i) + " of " + std::to_string(nf) + " faces");
    t = Tokens(line);
    const long long n = ParseInt(t[0], reader, "face vertex count");
    if (n < 0 || static_cast<long long>(t.size()) < n + 1) reader.Error("face lists fewer indices than its count");
    std::vector<long long> poly;
    for (long long k = 0; k < n; ++k) poly.push_back(ParseInt(t[k + 1], reader, "face vertex index"));
    AddPolygon(poly, mesh.vertices.size(), reader, &mesh);
  }
  return mesh;
}

TriMesh ReadPly(const std::string& path) {
  LineReader reader(path);
  std::string line;
  if (!reader.Next(&line) || Tokens(line)[0] != "ply") reader.Error("expected 'ply' on the first line");
  struct Element {
    std::string name;
    long long count = 0;
    std::vector<std::string> properties;  // names; list properties prefixed with "list:"
  };
  std::vector<Element> elements;
  bool ascii = false;
  for (;;) {
    if (!reader.Next(&line)) reader.Error("file ends inside the header (no 'end_header')");
    const std::vector<std::string> t = Tokens(line);
    if (t[0] == "end_header") break;
    if (t[0] == "comment" || t[0] == "obj_info") continue;
    if (t[0] == "format") {
      if (t.size() < 2 || t[1] != "ascii") reader.Error("only 'format ascii' PLY is supported");
      ascii = true;
    } else if (t[0] == "element") {
      if (t.size() != 3) reader.Error("expected 'element NAME COUNT'");
      elements.push_back({t[1], ParseInt(t[2], reader, "element count"), {}});
      if (elements.back().count < 0) reader.Error("negative element count");
    } else if (t[0] == "property") {
      if (elements.empty()) reader.Error("property before any element");
      if (t.size() >= 5 && t[1] == "list") {
        elements.back().properties.push_back("list:" + t[4]);
      } else if (t.size() == 3) {
        elements.back().properties.push_back(t[2]);
      } else {
        reader.Error("expected 'property TYPE NAME' or 'property list TYPE TYPE NAME'");
      }
    } else {
      reader.Error("unknown header line '" + t[0] + "'");
    }
  }
  if (!ascii) reader.Error("missing 'format ascii 1.0'");
  TriMesh mesh;
  for (const Element& e : elements) {
    std::array<int, 3> xyz = {-1, -1, -1};
    int list_index = -1;
    for (int p = 0; p < static_cast<int>(e.properties.size()); ++p) {
      if (e.properties[p] == "x") xyz[0] = p;
      if (e.properties[p] == "y") xyz[1] = p;
      if (e.properties[p] == "z") xyz[2] = p;
      if (e.properties[p] == "list:vertex_indices" || e.properties[p] == "list:vertex_index") list_index = p;
    }
    if (e.name == "vertex" && (xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0)) {
      reader.Error("element vertex lacks x, y or z");
    }
    if (e.name == "face" && list_index < 0) reader.Error("element face lacks a vertex_indices list");
    for (long long i = 0; i < e.count; ++i) {
      if (!reader.Next(&line)) {
        reader.Error("file ends after " + std::to_string(i) + " of " + std::to_string(e.count) + " " + e.name + " lines");
      }
      const std::vector<std::string> t = Tokens(line);
      size_t pos = 0;
      std::array<double, 3> coords{};
      std::vector<long long> poly;
      for (int p = 0; p < static_cast<int>(e.properties.size()); ++p) {
        if (pos >= t.size()) reader.Error("too few values on this " + e.name + " line");
        if (e.properties[p].rfind("list:", 0) == 0) {
          const long long n = ParseInt(t[pos++], reader, "list length");
          if (n < 0 || pos + n > t.size()) reader.Error("list longer than the line");
          for (long long k = 0; k < n; ++k) {
            const std::string& token = t[pos++];
            if (p == list_index) poly.push_back(ParseInt(token, reader, "face vertex index"));
          }
        } else {
          const std::string& token = t[pos++];
          for (int c = 0; c < 3; ++c) {
            if (e.name == "vertex" && p == xyz[c]) coords[c] = ParseDouble(token, reader, "coordinate");
          }
        }
      }
      if (e.name == "vertex") mesh.vertices.emplace_back(coords[0], coords[1], coords[2]);
      if (e.name == "face") AddPolygon(poly, mesh.vertices.size(), reader, &mesh);
    }
  }
  return mesh;
}

/// Index of `p` in mesh->vertices, adding it when no vertex has exactly these coordinates.
int MergedVertex(const Vec3& p, std::map<std::array<double, 3>, int>* index, TriMesh* mesh) {
  auto [it, inserted] = index->emplace(std::array<double, 3>{p.x(), p.y(), p.z()}, static_cast<int>(mesh->vertices.size()));
  if (inserted) mesh->vertices.push_back(p);
  return it->second;
}

TriMesh ReadAsciiStl(const std::string& path) {
  LineReader reader(path);
  TriMesh mesh;
  std::map<std::array<double, 3>, int> index;
  std::vector<long long> poly;
  for (std::string line; reader.Next(&line);) {
    const std::vector<std::string> t = Tokens(line);
    const std::string key = Lower(t[0]);
    if (key == "vertex") {
      if (t.size() != 4) reader.Error("vertex needs 3 coordinates");
      const Vec3 p(ParseDouble(t[1], reader, "x"), ParseDouble(t[2], reader, "y"), ParseDouble(t[3], reader, "z"));
      poly.push_back(MergedVertex(p, &index, &mesh));
    } else if (key == "endloop") {
      AddPolygon(poly, mesh.vertices.size(), reader, &mesh);
      poly.clear();
    } else if (key != "solid" && key != "facet" && key != "outer" && key != "endfacet" && key != "endsolid") {
      reader.Error("unexpected '" + t[0] + "' in ASCII STL");
    }
  }
  return mesh;
}

TriMesh ReadStl(const std::string& path) {
  std::ifstream in(path, std::ios::binary | std::ios::ate);
  if (!in) Fail(path, 0, "cannot open for reading");
  const std::streamoff size = in.tellg();
  in.seekg(0);
  std::array<char, 84> header{};
  if (size >= 84) in.read(header.data(), 84);
  uint32_t count = 0;
  std::memcpy(&count, header.data() + 80, 4);
  if (size >= 84 && size == 84 + 50 * static_cast<std::streamoff>(count)) {
    TriMesh mesh;
    std::map<std::array<double, 3>, int> index;
    std::array<char, 50> record;
    for (uint32_t i = 0; i < count; ++i) {
      if (!in.read(record.data(), 50)) Fail(path, 0, "read failed at facet " + std::to_string(i));
      std::array<int, 3> tri;
      for (int k = 0; k < 3; ++k) {
        float xyz[3];
        std::memcpy(xyz, record.data() + 12 + 12 * k, 12);
        if (!std::isfinite(xyz[0]) || !std::isfinite(xyz[1]) || !std::isfinite(xyz[2])) {
          Fail(path, 0, "facet " + std::to_string(i) + " has a non-finite coordinate");
        }
        tri[k] = MergedVertex(Vec3(xyz[0], xyz[1], xyz[2]), &index, &mesh);
      }
      mesh.triangles.push_back(tri);
    }
    return mesh;
  }
  if (size >= 5 && Lower(std::string(header.data(), 5)) == "solid") return ReadAsciiStl(path);
  Fail(path, 0, "neither a binary STL (size " + std::to_string(size) + " != 84 + 50 * " + std::to_string(count) +
                    ") nor an ASCII STL (no leading 'solid')");
}

}  // namespace

void WriteObj(const TriMesh& mesh, const std::string& path) {
  CheckMesh(mesh, path);
  std::ofstream out = OpenForWrite(path, false);
  for (const Vec3& p : mesh.vertices) out << "v " << p.x() << " " << p.y() << " " << p.z() << "\n";
  for (const auto& t : mesh.triangles) out << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  FinishWrite(out, path);
}

void WriteBinaryStl(const TriMesh& mesh, const std::string& path) {
  CheckMesh(mesh, path);
  std::ofstream out = OpenForWrite(path, true);
  std::array<char, 80> header{};
  const std::string title = "shapeprobe binary STL";
  std::copy(title.begin(), title.end(), header.begin());
  out.write(header.data(), header.size());
  const uint32_t count = static_cast<uint32_t>(mesh.triangles.size());
  out.write(reinterpret_cast<const char*>(&count), 4);
  for (const auto& t : mesh.triangles) {
    const Vec3& a = mesh.vertices[t[0]];
    const Vec3& b = mesh.vertices[t[1]];
    const Vec3& c = mesh.vertices[t[2]];
    Vec3 n = (b - a).cross(c - a);
    if (n.norm() > 0.0) n.normalize();
    float record[12];
    for (int k = 0; k < 3; ++k) {
      record[k] = static_cast<float>(n[k]);
      record[3 + k] = static_cast<float>(a[k]);
      record[6 + k] = static_cast<float>(b[k]);
      record[9 + k] = static_cast<float>(c[k]);
    }
    out.write(reinterpret_cast<const char*>(record), sizeof(record));
    const uint16_t attributes = 0;
    out.write(reinterpret_cast<const char*>(&attributes), 2);
  }
  FinishWrite(out, path);
}

void WriteOff(const TriMesh& mesh, const std::string& path) {
  CheckMesh(mesh, path);
  std::ofstream out = OpenForWrite(path, false);
  out << "OFF\n" << mesh.vertices.size() << " " << mesh.triangles.size() << " 0\n";
  for (const Vec3& p : mesh.vertices) out << p.x() << " " << p.y() << " " << p.z() << "\n";
  for (const auto& t : mesh.triangles) out << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  FinishWrite(out, path);
}

void WritePly(const TriMesh& mesh, const std::string& path) {
  CheckMesh(mesh, path);
  std::ofstream out = OpenForWrite(path, false);
  out << "ply\nformat ascii 1.0\ncomment shapeprobe\n"
      << "element vertex " << mesh.vertices.size() << "\nproperty double x\nproperty double y\nproperty double z\n"
      << "element face " << mesh.triangles.size() << "\nproperty list uchar int vertex_indices\nend_header\n";
  for (const Vec3& p : mesh.vertices) out << p.x() << " " << p.y() << " " << p.z() << "\n";
  for (const auto& t : mesh.triangles) out << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  FinishWrite(out, path);
}

TriMesh ReadMesh(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  const std::string ext = dot == std::string::npos ? "" : Lower(path.substr(dot + 1));
  if (ext == "obj") return ReadObj(path);
  if (ext == "stl") return ReadStl(path);
  if (ext == "off") return ReadOff(path);
  if (ext == "ply") return ReadPly(path);
  Fail(path, 0, "unknown mesh extension '" + ext + "' (allowed: obj, stl, off, ply)");
}

}  // namespace shapeprobe::sim
