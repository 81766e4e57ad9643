#include "sim/mujoco/run_scene.h"

#include <mujoco/mujoco.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <memory>
#include <sstream>

#include "sim/implicit_shape.h"
#include "sim/mesh_io.h"
#include "sim/tessellate.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;

constexpr double kTessellationBallGrowth = 1.05;  // bounding ball / Omega's circumradius [-]
constexpr double kDistanceBoundFraction = 0.25;   // tessellation distance bound / radius bound [-]
constexpr double kSideBySideGap = 0.25;           // gap between object and reconstruction / their size [-]
constexpr double kSceneSampleRadius = 0.008;      // sample spheres / scene size [-]

struct ModelDeleter {
  void operator()(mjModel* m) const { mj_deleteModel(m); }
};

void PutFloat(std::string* out, float v) {
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((bits >> (8 * i)) & 0xFF));
}

TriMesh TessellateShape(const ShapeSpec& shape_spec, const Vec3& offset, const Scenario& scenario,
                        double resolution, const std::string& what) {
  std::shared_ptr<const ImplicitShape> shape = ImplicitShape::Compile(shape_spec);
  const ProbeOptions& probe = scenario.probe;
  TessellateOptions t;
  t.bounding_center = probe.omega.center - offset;
  t.bounding_radius = kTessellationBallGrowth * probe.omega.CircumRadius();
  t.radius_bound = resolution;
  t.distance_bound = kDistanceBoundFraction * resolution;
  t.max_triangles = 200000;  // the scene's STL files are read by MuJoCo, which takes at most 200000 faces
  std::vector<Vec3> seeds;
  for (const InteriorPoint& ip : probe.interior_points) {
    if (shape->Value(ip.point - offset) <= 0.0) seeds.push_back(ip.point - offset);
  }
  if (seeds.empty()) throw std::invalid_argument(what + ": no interior point lies inside the shape");
  TriMesh mesh = TessellateImplicit([&shape](const Vec3& p) { return shape->Value(p); }, seeds, t).mesh;
  for (Vec3& v : mesh.vertices) v += offset;
  return mesh;
}

void AddMesh(DisplayObjects* d, const std::string& name, TriMesh mesh, const std::string& source) {
  SceneObject s;
  s.name = name;
  s.kind = SceneObject::Kind::kMesh;
  s.mesh_file = "replay_object" + std::to_string(d->objects.size()) + ".stl";
  s.source = source;
  d->files.push_back({s.mesh_file, BinaryStlBytes(mesh)});
  d->objects.push_back(std::move(s));
  d->meshes.push_back(std::move(mesh));
}

std::string F(double v) {
  std::ostringstream s;
  s << std::setprecision(9) << v;
  return s.str();
}

void WriteFile(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
  out.close();
  if (!out) throw std::runtime_error(path.string() + ": cannot write");
}

}  // namespace

std::string BinaryStlBytes(const TriMesh& mesh) {
  std::string out(80, '\0');
  const std::string header = "shapeprobe replay mesh";
  out.replace(0, header.size(), header);
  const uint32_t n = static_cast<uint32_t>(mesh.triangles.size());
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((n >> (8 * i)) & 0xFF));
  for (const auto& t : mesh.triangles) {
    const Vec3& a = mesh.vertices[t[0]];
    const Vec3& b = mesh.vertices[t[1]];
    const Vec3& c = mesh.vertices[t[2]];
    Vec3 normal = (b - a).cross(c - a);
    if (normal.norm() > 0.0) normal.normalize();
    for (int k = 0; k < 3; ++k) PutFloat(&out, static_cast<float>(normal[k]));
    for (const Vec3* v : {&a, &b, &c}) {
      for (int k = 0; k < 3; ++k) PutFloat(&out, static_cast<float>((*v)[k]));
    }
    out.push_back('\0');
    out.push_back('\0');
  }
  return out;
}

DisplayObjects MakeDisplayObjects(const Scenario& scenario) {
  DisplayObjects d;
  const std::string where = scenario.path.empty() ? scenario.name : scenario.path;
  if (scenario.world.type == WorldSpec::Type::kAnalytic) {
    const double resolution = scenario.probe.omega.CircumRadius() / kDisplayTessellationDivisor;
    AddMesh(&d, "object", TessellateShape(scenario.world.shape, Vec3::Zero(), scenario, resolution, where + ": world.shape"),
            where + ": world.shape (tessellated for display)");
    return d;
  }
  const auto& objects = scenario.world.mujoco.objects;
  for (size_t i = 0; i < objects.size(); ++i) {
    const MujocoObjectSpec& o = objects[i];
    const std::string source = where + ": world.mujoco.objects[" + std::to_string(i) + "] '" + o.name + "'";
    if (o.type == "sphere" || o.type == "ellipsoid" || o.type == "capsule") {
      SceneObject s;
      s.name = o.name;
      s.kind = o.type == "sphere" ? SceneObject::Kind::kSphere
               : o.type == "ellipsoid" ? SceneObject::Kind::kEllipsoid
                                       : SceneObject::Kind::kCapsule;
      s.size = o.size;
      s.pos = o.pos;
      s.source = source;
      d.objects.push_back(std::move(s));
      d.meshes.emplace_back();
    } else if (o.type == "mesh") {
      TriMesh mesh = ReadMesh(o.file);
      for (Vec3& v : mesh.vertices) v = o.scale * v + o.pos;
      AddMesh(&d, o.name, std::move(mesh), source + " (file " + o.file + ")");
    } else if (o.type == "tessellate") {
      AddMesh(&d, o.name, TessellateShape(o.shape, o.pos, scenario, o.resolution, source), source);
    } else {
      throw std::invalid_argument(source + ": unknown object type '" + o.type + "'");
    }
  }
  return d;
}

std::string WriteRunScene(const std::string& run_dir) { return WriteRunScene(LoadRunDirectory(run_dir)); }

std::string WriteRunScene(const RunData& run) {
  InstallMujocoHandlers();
  const fs::path dir(run.dir);
  DisplayObjects objects;
  std::string object_note;
  if (run.scenario) {
    try {
      objects = MakeDisplayObjects(*run.scenario);
    } catch (const std::exception& e) {
      object_note = std::string("the object cannot be shown: ") + e.what();
    }
  } else {
    object_note = run.scenario_problem;
  }
  // Extent along x of everything on the left, to place the reconstruction beside it.
  double lo = INFINITY, hi = -INFINITY, size = 0.0;
  auto extend = [&](const Vec3& p) {
    lo = std::min(lo, p.x());
    hi = std::max(hi, p.x());
  };
  for (const Vec3& p : run.samples) extend(p);
  for (const TriMesh& m : objects.meshes) {
    for (const Vec3& p : m.vertices) extend(p);
  }
  for (const SceneObject& o : objects.objects) {
    if (o.kind == SceneObject::Kind::kMesh) continue;
    double r = 0.0;
    for (double s : o.size) r = std::max(r, s);
    if (o.kind == SceneObject::Kind::kCapsule) r = o.size[0] + o.size[1];
    extend(o.pos - Vec3::Constant(r));
    extend(o.pos + Vec3::Constant(r));
  }
  if (!(hi > lo)) {
    lo = -1.0;
    hi = 1.0;
  }
  size = hi - lo;
  const double offset = size * (1.0 + kSideBySideGap);

  std::ostringstream x;
  x << "<mujoco model=\"shapeprobe run " << run.name << "\">\n"
    << "  <!-- Written by shapeprobe (sim/mujoco/run_scene.cc): the object (left) and the reconstruction\n"
    << "       mesh.off with its samples (right, shifted by " << F(offset) << " m along x). Status: " << run.status
    << ". -->\n";
  if (!object_note.empty()) {
    std::string note = object_note;
    for (size_t at = note.find("--"); at != std::string::npos; at = note.find("--")) note.replace(at, 2, "- -");
    x << "  <!-- " << note << " -->\n";
  }
  x << "  <compiler angle=\"radian\"/>\n"
    << "  <visual><global offwidth=\"1920\" offheight=\"1080\"/>"
    << "<headlight ambient=\"0.35 0.35 0.35\" diffuse=\"0.6 0.6 0.6\"/></visual>\n"
    << "  <statistic center=\"" << F(0.5 * (lo + hi + offset)) << " 0 0\" extent=\"" << F(size + offset) << "\"/>\n"
    << "  <asset>\n"
    << "    <texture name=\"sky\" type=\"skybox\" builtin=\"gradient\" rgb1=\"0.4 0.5 0.6\" rgb2=\"0.05 0.05 0.08\" "
       "width=\"64\" height=\"384\"/>\n";
  for (size_t i = 0; i < objects.objects.size(); ++i) {
    if (objects.objects[i].kind != SceneObject::Kind::kMesh) continue;
    const std::string file = "scene_object" + std::to_string(i) + ".stl";
    WriteFile(dir / file, BinaryStlBytes(objects.meshes[i]));
    x << "    <mesh name=\"object" << i << "\" file=\"" << file << "\"/>\n";
  }
  const bool has_mesh = !run.mesh.triangles.empty();
  if (has_mesh) {
    WriteFile(dir / "scene_reconstruction.stl", BinaryStlBytes(run.mesh));
    x << "    <mesh name=\"reconstruction\" file=\"scene_reconstruction.stl\"/>\n";
  }
  x << "  </asset>\n  <worldbody>\n"
    << "    <light directional=\"true\" pos=\"0 0 10\" dir=\"0 0 -1\" diffuse=\"0.5 0.5 0.5\"/>\n";
  for (size_t i = 0; i < objects.objects.size(); ++i) {
    const SceneObject& o = objects.objects[i];
    x << "    <geom name=\"object" << i << "\" contype=\"0\" conaffinity=\"0\" rgba=\"0.85 0.65 0.45 1\" ";
    if (o.kind == SceneObject::Kind::kMesh) {
      x << "type=\"mesh\" mesh=\"object" << i << "\"/>\n";
      continue;
    }
    x << "type=\""
      << (o.kind == SceneObject::Kind::kSphere ? "sphere" : o.kind == SceneObject::Kind::kEllipsoid ? "ellipsoid" : "capsule")
      << "\" size=\"";
    for (size_t k = 0; k < o.size.size(); ++k) x << (k ? " " : "") << F(o.size[k]);
    x << "\" pos=\"" << F(o.pos.x()) << ' ' << F(o.pos.y()) << ' ' << F(o.pos.z()) << "\"/>\n";
  }
  if (has_mesh) {
    x << "    <geom name=\"reconstruction\" type=\"mesh\" mesh=\"reconstruction\" pos=\"" << F(offset)
      << " 0 0\" contype=\"0\" conaffinity=\"0\" rgba=\"0.85 0.15 0.15 1\"/>\n";
  }
  const double r = kSceneSampleRadius * (size + offset);
  for (size_t i = 0; i < run.samples.size(); ++i) {
    const Vec3& p = run.samples[i];
    x << "    <site name=\"sample" << i << "\" pos=\"" << F(p.x() + offset) << ' ' << F(p.y()) << ' ' << F(p.z())
      << "\" size=\"" << F(r) << "\" rgba=\"0.15 0.35 1 1\"/>\n";
  }
  x << "  </worldbody>\n</mujoco>\n";
  const fs::path scene = dir / "scene.xml";
  WriteFile(scene, x.str());

  char error[1024] = "";
  std::unique_ptr<mjModel, ModelDeleter> model(mj_loadXML(scene.string().c_str(), nullptr, error, sizeof error));
  if (!model) throw MujocoError(scene.string() + ": MuJoCo cannot load the scene it was given: " + error);
  return scene.string();
}

}  // namespace shapeprobe::sim
