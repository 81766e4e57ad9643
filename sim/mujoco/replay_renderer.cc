#include "sim/mujoco/replay_renderer.h"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iomanip>
#include <numbers>
#include <sstream>

#include "sim/mujoco/mujoco_model.h"
#include "sim/mujoco/mujoco_world.h"
#include "sim/mujoco/run_scene.h"

namespace shapeprobe::sim {
namespace {

constexpr double kDisplayHeadRadius = 0.02;   // head radius / scene scale when the run's head is a point [-]
constexpr double kSampleRadius = 0.011;       // sample spheres / scene scale [-]
constexpr double kBeamRadius = 0.006;         // beam capsule / scene scale [-]
constexpr double kMarkerRadius = 0.015;       // device marker / scene scale [-]
constexpr int kMaxPathSegments = 1500;        // older path segments drawn; longer histories are thinned
constexpr float kObjectAlpha = 0.35f;         // object translucency, so the facets inside it show
constexpr float kObjectGrey = 0.78f;          // object colour (neutral, so that red and green facets read)
constexpr float kPathWidth = 1.0f;            // [px] paths before the last sample
constexpr float kRecentPathWidth = 2.0f;      // [px] paths since the last sample
constexpr float kCurrentPathWidth = 4.0f;     // [px]
constexpr int kExtraGeoms = 64;
constexpr int kMaxVoronoiSegments = 8000;     // Voronoi edges drawn; larger graphs are thinned evenly
constexpr float kVoronoiWidth = 1.5f;         // [px]
constexpr float kVoronoiEmission = 0.0f;      // [-] the scene lights lines about twice over already
constexpr const char* kGoodMesh = "replay_facets_good";
constexpr const char* kBadMesh = "replay_facets_bad";
constexpr const char* kSamplesMesh = "replay_samples";

// `tetrahedra` disjoint unit tetrahedra as an MJCF mesh: a placeholder of 4 t vertices and 4 t faces whose
// data is overwritten after compilation (a closed mesh with positive volume, so the compiler accepts it).
std::string PlaceholderMesh(const char* name, int tetrahedra) {
  std::string v, f;
  v.reserve(static_cast<size_t>(tetrahedra) * 40);
  for (int t = 0; t < tetrahedra; ++t) {
    const std::string x = std::to_string(2 * t);
    v += x + " 0 0 " + std::to_string(2 * t + 1) + " 0 0 " + x + " 1 0 " + x + " 0 1 ";
    const int b = 4 * t;
    f += std::to_string(b) + " " + std::to_string(b + 2) + " " + std::to_string(b + 1) + " ";
    f += std::to_string(b) + " " + std::to_string(b + 1) + " " + std::to_string(b + 3) + " ";
    f += std::to_string(b) + " " + std::to_string(b + 3) + " " + std::to_string(b + 2) + " ";
    f += std::to_string(b + 1) + " " + std::to_string(b + 2) + " " + std::to_string(b + 3) + " ";
  }
  return std::string("    <mesh name=\"") + name + "\" vertex=\"" + v + "\" face=\"" + f + "\"/>\n";
}

// The unit icosahedron: 12 vertices, 20 faces oriented outward. A sample is drawn as one, with the vertices'
// directions as normals (smooth shading), all of them in one mesh: 67 000 MuJoCo spheres (12 x 8 facets each,
// one draw call each) made every still of the chair at 0.05 take ~6 s of software rendering and llvmpipe's
// threads ~300 MB more each frame.
struct Icosahedron {
  std::array<Vec3, 12> vertex;
  std::array<std::array<int, 3>, 20> face;
  Icosahedron() {
    const double phi = 0.5 * (1.0 + std::sqrt(5.0));
    int n = 0;
    for (int a : {-1, 1})
      for (int b : {-1, 1}) {
        vertex[n++] = Vec3(0, a, b * phi).normalized();
        vertex[n++] = Vec3(a, b * phi, 0).normalized();
        vertex[n++] = Vec3(b * phi, 0, a).normalized();
      }
    const double edge = (Vec3(0, -1, phi) - Vec3(0, 1, phi)).norm() / Vec3(0, 1, phi).norm();
    const auto adjacent = [&](int i, int j) { return std::abs((vertex[i] - vertex[j]).norm() - edge) < 1e-9; };
    int f = 0;
    for (int i = 0; i < 12; ++i)
      for (int j = i + 1; j < 12; ++j)
        for (int k = j + 1; k < 12; ++k) {
          if (!adjacent(i, j) || !adjacent(j, k) || !adjacent(i, k)) continue;
          const Vec3 normal = (vertex[j] - vertex[i]).cross(vertex[k] - vertex[i]);
          face[f++] = normal.dot(vertex[i] + vertex[j] + vertex[k]) > 0.0 ? std::array<int, 3>{i, j, k}
                                                                           : std::array<int, 3>{i, k, j};
        }
    if (f != 20) throw std::logic_error("Icosahedron: " + std::to_string(f) + " faces");
  }
};
const Icosahedron& UnitIcosahedron() {
  static const Icosahedron ico;
  return ico;
}

std::string ReplayAssets(int facets, int samples) {
  const int tetrahedra = std::max(1, (3 * facets + 3) / 4);
  // 5 tetrahedra (20 vertices and faces) hold an icosahedron's 12 vertices and 20 faces.
  return "    <texture name=\"replay_sky\" type=\"skybox\" builtin=\"gradient\" rgb1=\"0.42 0.5 0.6\" "
         "rgb2=\"0.04 0.04 0.07\" width=\"64\" height=\"384\"/>\n" +
         PlaceholderMesh(kGoodMesh, tetrahedra) + PlaceholderMesh(kBadMesh, tetrahedra) +
         PlaceholderMesh(kSamplesMesh, std::max(1, 5 * samples));
}

// A scene without the world: the placeholders only.
std::string BareMjcf(int facets, int samples) {
  return "<mujoco model=\"shapeprobe_replay\">\n  <visual><global offwidth=\"1920\" offheight=\"1080\"/></visual>\n"
         "  <asset>\n" +
         ReplayAssets(facets, samples) + "  </asset>\n  <worldbody/>\n</mujoco>\n";
}

// Inserts the replay's assets into a generated gantry scene.
std::string WithReplayAssets(std::string xml, int facets, int samples) {
  const size_t at = xml.find("  </asset>\n");
  if (at != std::string::npos) return xml.insert(at, ReplayAssets(facets, samples));
  const size_t world = xml.find("  <worldbody>");
  if (world == std::string::npos) throw MujocoError("replay: the generated scene has no <worldbody>");
  return xml.insert(world, "  <asset>\n" + ReplayAssets(facets, samples) + "  </asset>\n");
}

struct SceneDeleter {
  void operator()(mjvScene* s) const {
    mjv_freeScene(s);
    delete s;
  }
};
struct ContextDeleter {
  void operator()(mjrContext* c) const {
    mjr_freeContext(c);
    delete c;
  }
};

void SetVec(float* out, const Vec3& v) {
  out[0] = static_cast<float>(v.x());
  out[1] = static_cast<float>(v.y());
  out[2] = static_cast<float>(v.z());
}

std::string Fixed(double v, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

struct ReplayRenderer::Impl {
  MujocoModel scene;
  std::unique_ptr<mjvScene, SceneDeleter> scn;
  std::unique_ptr<mjrContext, ContextDeleter> con;
  mjvOption option;
  mjvCamera cam;
  bool has_gantry = false;
  bool has_object = false;
  Vec3 gantry_center = Vec3::Zero();
  std::array<int, 5> qpos{-1, -1, -1, -1, -1};  // x, y, z, pan, tilt
  std::array<std::array<double, 2>, 5> range{};
  int good_mesh = -1, bad_mesh = -1, samples_mesh = -1;
  int64_t uploaded_position = -1, uploaded_samples = -1;
  int good_count = 0, bad_count = 0;
  mjvGLCamera last_camera{};
  double last_aspect = 1.0;
  int last_w = 0, last_h = 0;

  mjvGeom* NewGeom() {
    if (scn->ngeom >= scn->maxgeom) return nullptr;
    mjvGeom* g = scn->geoms + scn->ngeom++;
    return g;
  }

  void InitGeom(mjvGeom* g, int type, double size, const Vec3& pos, const float rgba[4]) {
    const mjtNum s[3] = {size, size, size};
    const mjtNum p[3] = {pos.x(), pos.y(), pos.z()};
    mjv_initGeom(g, type, s, p, nullptr, rgba);
    g->category = mjCAT_DECOR;
    g->objtype = mjOBJ_UNKNOWN;
    g->segid = -1;
  }

  void Connector(int type, double width, const Vec3& a, const Vec3& b, const float rgba[4], float emission) {
    mjvGeom* g = NewGeom();
    if (g == nullptr) return;
    InitGeom(g, type, width, a, rgba);
    mjv_makeConnector(g, type, width, a.x(), a.y(), a.z(), b.x(), b.y(), b.z());
    g->emission = emission;
  }

  // Rewrites placeholder mesh `mesh` with the given facets (un-shared vertices, flat normals); facets beyond
  // the placeholder's capacity are not drawn.
  int FillMesh(int mesh, const std::vector<Vec3>& samples, const std::vector<const ShownFacet*>& facets) {
    mjModel* m = scene.model();
    const int vadr = m->mesh_vertadr[mesh], fadr = m->mesh_faceadr[mesh];
    const int slots = std::min(m->mesh_facenum[mesh], m->mesh_vertnum[mesh] / 3);
    const int n = std::min<int>(slots, static_cast<int>(facets.size()));
    for (int j = 0; j < n; ++j) {
      const auto& t = facets[j]->samples;
      const Vec3& a = samples[t[0]];
      const Vec3& b = samples[t[1]];
      const Vec3& c = samples[t[2]];
      Vec3 normal = (b - a).cross(c - a);
      if (normal.norm() > 0.0) normal.normalize();
      const Vec3* corner[3] = {&a, &b, &c};
      for (int k = 0; k < 3; ++k) {
        SetVec(m->mesh_vert + 3 * (vadr + 3 * j + k), *corner[k]);
        SetVec(m->mesh_normal + 3 * (vadr + 3 * j + k), normal);
        m->mesh_face[3 * (fadr + j) + k] = 3 * j + k;
      }
    }
    for (int j = n; j < m->mesh_facenum[mesh]; ++j) {
      for (int k = 0; k < 3; ++k) m->mesh_face[3 * (fadr + j) + k] = 0;  // degenerate: draws nothing
    }
    mjr_uploadMesh(m, con.get(), mesh);
    return n;
  }

  // Rewrites the samples' placeholder with an icosahedron of radius r around each of the first `count` samples.
  void FillSamples(const std::vector<Vec3>& samples, int64_t count, double r) {
    mjModel* m = scene.model();
    const int mesh = samples_mesh;
    const int vadr = m->mesh_vertadr[mesh], fadr = m->mesh_faceadr[mesh];
    const Icosahedron& ico = UnitIcosahedron();
    const int64_t n = std::min<int64_t>({count, static_cast<int64_t>(samples.size()), m->mesh_vertnum[mesh] / 12,
                                         m->mesh_facenum[mesh] / 20});
    for (int64_t k = 0; k < n; ++k) {
      for (int j = 0; j < 12; ++j) {
        SetVec(m->mesh_vert + 3 * (vadr + 12 * k + j), samples[k] + r * ico.vertex[j]);
        SetVec(m->mesh_normal + 3 * (vadr + 12 * k + j), ico.vertex[j]);
      }
      for (int f = 0; f < 20; ++f)
        for (int c = 0; c < 3; ++c) m->mesh_face[3 * (fadr + 20 * k + f) + c] = static_cast<int>(12 * k) + ico.face[f][c];
    }
    for (int64_t f = 20 * n; f < m->mesh_facenum[mesh]; ++f)
      for (int c = 0; c < 3; ++c) m->mesh_face[3 * (fadr + f) + c] = 0;  // degenerate: draws nothing
    mjr_uploadMesh(m, con.get(), mesh);
  }
};

ReplayRenderer::ReplayRenderer(const Replay& replay) : replay_(replay), impl_(std::make_unique<Impl>()) {
  InstallMujocoHandlers();
  const RunData& run = replay.run();
  // Placeholder capacity: the final mesh, or what an intermediate Del^v of the same samples plausibly holds
  // (a closed surface has about 2 facets per sample).
  const int facets = static_cast<int>(
      std::max<size_t>(run.mesh.triangles.size(), replay.history() ? 2 * run.samples.size() + 64 : 0));
  const int samples = static_cast<int>(run.samples.size());

  // Scale and centre: Omega when the scenario is known, else the extent of everything the run touched.
  if (run.scenario) {
    center_ = run.scenario->probe.omega.center;
    scale_ = run.scenario->probe.omega.CircumRadius() + run.scenario->probe.standoff;
  } else {
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    auto extend = [&](const Vec3& p) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    };
    for (const Vec3& p : run.samples) extend(p);
    for (const EventView e : run.events) {
      for (const Vec3& p : e.path) extend(p);
      if (e.kind == TrajectoryEvent::Kind::kProbe) extend(e.origin);
    }
    if (lo.x() <= hi.x()) {
      center_ = 0.5 * (lo + hi);
      scale_ = std::max(0.5 * (hi - lo).norm(), 1e-3);
    }
  }

  std::string xml;
  std::vector<MemoryFile> files;
  if (run.scenario) {
    const Scenario& sc = *run.scenario;
    SceneSpec spec;
    spec.name = run.dir + " (replay)";
    spec.gantry.omega = sc.probe.omega;
    spec.gantry.standoff = sc.probe.standoff;
    spec.gantry.head_radius = sc.device.head_radius > 0.0 ? sc.device.head_radius : kDisplayHeadRadius * scale_;
    try {
      DisplayObjects objects = MakeDisplayObjects(sc);
      spec.objects = std::move(objects.objects);
      spec.files = std::move(objects.files);
    } catch (const std::exception& e) {
      notes_ = std::string("object not shown: ") + e.what();
    }
    try {
      xml = WithReplayAssets(GantryMjcf(spec), facets, samples);
      files = spec.files;
      impl_->scene = MujocoModel::Load(xml, spec.name, files);
      impl_->has_gantry = true;
      impl_->has_object = !spec.objects.empty();
      impl_->gantry_center = MakeGantryLayout(spec.gantry).center;
    } catch (const std::exception& e) {
      notes_ += std::string(notes_.empty() ? "" : "; ") + "gantry and object not shown: " + e.what();
    }
  } else {
    notes_ = run.scenario_problem;
  }
  if (impl_->scene.model() == nullptr)
    impl_->scene = MujocoModel::Load(BareMjcf(facets, samples), run.dir + " (replay)");

  mjModel* m = impl_->scene.model();
  m->vis.headlight.ambient[0] = m->vis.headlight.ambient[1] = m->vis.headlight.ambient[2] = 0.35f;
  m->vis.headlight.diffuse[0] = m->vis.headlight.diffuse[1] = m->vis.headlight.diffuse[2] = 0.6f;
  for (int g = 0; g < m->ngeom; ++g) {
    if (m->geom_group[g] != 1) continue;
    m->geom_rgba[4 * g + 0] = m->geom_rgba[4 * g + 1] = kObjectGrey;
    m->geom_rgba[4 * g + 2] = kObjectGrey + 0.05f;
    m->geom_rgba[4 * g + 3] = kObjectAlpha;
  }
  if (impl_->has_gantry) {
    const char* joints[5] = {"x", "y", "z", "pan", "tilt"};
    for (int j = 0; j < 5; ++j) {
      const int id = mj_name2id(m, mjOBJ_JOINT, joints[j]);
      if (id < 0) {
        impl_->has_gantry = false;
        break;
      }
      impl_->qpos[j] = m->jnt_qposadr[id];
      impl_->range[j] = {m->jnt_range[2 * id], m->jnt_range[2 * id + 1]};
    }
  }
  impl_->good_mesh = mj_name2id(m, mjOBJ_MESH, kGoodMesh);
  impl_->bad_mesh = mj_name2id(m, mjOBJ_MESH, kBadMesh);
  impl_->samples_mesh = mj_name2id(m, mjOBJ_MESH, kSamplesMesh);
  if (impl_->samples_mesh < 0 || m->mesh_vertnum[impl_->samples_mesh] < 12 * samples ||
      m->mesh_facenum[impl_->samples_mesh] < 20 * samples) {
    throw MujocoError("replay: placeholder mesh for " + std::to_string(samples) + " samples did not compile as expected");
  }
  for (int mesh : {impl_->good_mesh, impl_->bad_mesh}) {
    if (mesh < 0 || m->mesh_facenum[mesh] < facets || m->mesh_vertnum[mesh] < 3 * facets) {
      throw MujocoError("replay: placeholder mesh of " + std::to_string(facets) + " facets did not compile as expected");
    }
  }

  mjv_defaultOption(&impl_->option);
  mjv_defaultFreeCamera(m, &impl_->cam);
  const int64_t move_segments = [&] {
    int64_t n = 0;
    for (size_t i = 0; i < run.events.size(); ++i)
      n += std::max<int64_t>(0, static_cast<int64_t>(run.events.path(i).size()) - 1);
    return n;
  }();
  const int64_t extra = std::min<int64_t>(move_segments, kMaxPathSegments) +
                        kMaxPathSegments + kExtraGeoms + (replay.history() ? kMaxVoronoiSegments : 0);
  impl_->scn.reset(new mjvScene);
  mjv_defaultScene(impl_->scn.get());
  mjv_makeScene(m, impl_->scn.get(), static_cast<int>(m->ngeom + extra));
}

ReplayRenderer::~ReplayRenderer() = default;

bool ReplayRenderer::has_gantry() const { return impl_->has_gantry; }
bool ReplayRenderer::has_object() const { return impl_->has_object; }

void ReplayRenderer::CreateGl(int offscreen_width, int offscreen_height) {
  mjModel* m = impl_->scene.model();
  m->vis.global.offwidth = std::max(offscreen_width, 1);
  m->vis.global.offheight = std::max(offscreen_height, 1);
  m->vis.quality.offsamples = 4;
  // Spheres and capsules (the device marker, the beam, the head) with 12 x 8 facets instead of MuJoCo's 28 x 16:
  // they look the same at these sizes (the samples were such spheres until they became one mesh).
  m->vis.quality.numslices = 12;
  m->vis.quality.numstacks = 8;
  impl_->con.reset(new mjrContext);
  mjr_defaultContext(impl_->con.get());
  mjr_makeContext(m, impl_->con.get(), mjFONTSCALE_100);
  if (impl_->con->offWidth < offscreen_width || impl_->con->offHeight < offscreen_height) {
    throw MujocoError("replay: MuJoCo's offscreen buffer is " + std::to_string(impl_->con->offWidth) + " x " +
                      std::to_string(impl_->con->offHeight) + " px, smaller than the " +
                      std::to_string(offscreen_width) + " x " + std::to_string(offscreen_height) + " px asked for");
  }
  impl_->uploaded_position = -1;
  impl_->uploaded_samples = -1;
}

void ReplayRenderer::OverlayText(const Replay& replay, const ReplayState& s, std::string* names,
                                 std::string* values, std::string* footer) {
  const RunData& run = replay.run();
  *names = "run\nevent\nsamples\nprobes\ndisplacement\nfacets shown\nvoronoi edges\nlast event";
  std::string last = "-";
  if (s.position > 0) {
    const EventView e = run.events[s.position - 1];
    last = e.kind == TrajectoryEvent::Kind::kSample ? "sample"
           : e.kind == TrajectoryEvent::Kind::kProbe ? (e.result.hit ? "probe (hit)" : "probe (miss)")
           : e.motion == TrajectoryEvent::Motion::kDetection ? "move (detection)"
           : e.motion == TrajectoryEvent::Motion::kInitialization ? "move (initialization)"
                                                                   : "move (positioning)";
  }
  *values = run.name + " (" + run.status + (run.partial ? ", partial" : "") + ")\n" + std::to_string(s.position) +
            " / " + std::to_string(s.event_count) + "\n" + std::to_string(s.samples) + " / " +
            std::to_string(run.samples.size()) + "\n" + std::to_string(s.probes) + "\n" + Fixed(s.displacement, 3) +
            " m\n" + std::to_string(s.facets.size()) + " (" + std::to_string(s.bad_facets) + " bad)\n" +
            (s.core_exact ? std::to_string(s.voronoi.size()) + " active" : std::string("-")) + "\n" + last;
  if (s.core_exact) {
    *footer = s.core_position < 0
                  ? std::string("Del^v: the core is initializing (its first state is complete after initialization)")
                  : "Del^v and active Voronoi graph (blue): the core after event " +
                        std::to_string(s.core_position) + " (re-run from the log)";
  } else {
    *footer = "facets: final-mesh facets whose vertices are all inserted (approximates Del^v at this event)";
    const std::string why = replay.core_note();
    if (!why.empty()) *footer += "\n" + why.substr(0, 160);
  }
  *footer += "\nred: good ball, green: bad (ball radius, else circumradius, > epsilon " + Fixed(run.epsilon, 4) + ")";
}

void ReplayRenderer::Draw(const ReplayState& s, const Layers& layers, int x, int y, int w, int h, bool window,
                          bool text, const std::string& extra_help, const std::string& caption) {
  if (!impl_->con) throw MujocoError("ReplayRenderer::Draw before CreateGl");
  Impl& I = *impl_;
  mjModel* m = I.scene.model();
  mjData* d = I.scene.data();
  const RunData& run = replay_.run();

  // Facet meshes follow the position.
  if (I.uploaded_position != s.position) {
    std::vector<const ShownFacet*> good, bad;
    for (const ShownFacet& f : s.facets) (f.bad ? bad : good).push_back(&f);
    I.good_count = I.FillMesh(I.good_mesh, run.samples, good);
    I.bad_count = I.FillMesh(I.bad_mesh, run.samples, bad);
    I.uploaded_position = s.position;
  }

  // Gantry pose: the laser origin at the device, aimed along the last beam.
  if (I.has_gantry) {
    const Vec3 joint = (s.has_device ? s.device : I.gantry_center + Vec3(0, 0, scale_)) - I.gantry_center;
    for (int j = 0; j < 3; ++j) d->qpos[I.qpos[j]] = std::clamp(joint[j], I.range[j][0], I.range[j][1]);
    if (s.beam) {
      const Vec3 dir = (s.beam->end - s.beam->origin).normalized();
      d->qpos[I.qpos[3]] = std::atan2(dir.y(), dir.x());
      d->qpos[I.qpos[4]] = -std::asin(std::clamp(dir.z(), -1.0, 1.0));
    }
    mj_kinematics(m, d);
  }

  const bool gantry = layers.on(Layer::kGantry) && I.has_gantry;
  I.option.geomgroup[1] = layers.on(Layer::kObject);
  I.option.geomgroup[2] = gantry;
  I.option.geomgroup[3] = gantry;
  I.option.geomgroup[4] = 0;
  I.option.sitegroup[0] = gantry;
  I.cam.type = mjCAMERA_FREE;
  for (int k = 0; k < 3; ++k) I.cam.lookat[k] = center_[k];
  I.cam.azimuth = camera_.azimuth;
  I.cam.elevation = camera_.elevation;
  I.cam.distance = camera_.distance > 0.0 ? camera_.distance : ReplayCamera::kDistanceFactor * scale_;
  mjv_updateScene(m, d, &I.option, nullptr, &I.cam, mjCAT_ALL, I.scn.get());

  if (layers.on(Layer::kFacets)) {
    const mjtNum identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    const struct {
      int mesh;
      int count;
      const float* rgba;
    } meshes[2] = {{I.good_mesh, I.good_count, kGoodFacetRgba}, {I.bad_mesh, I.bad_count, kBadFacetRgba}};
    for (const auto& mesh : meshes) {
      if (mesh.count == 0) continue;
      mjvGeom* g = I.NewGeom();
      if (g == nullptr) break;
      I.InitGeom(g, mjGEOM_MESH, 1.0, Vec3::Zero(), mesh.rgba);
      for (int k = 0; k < 9; ++k) g->mat[k] = static_cast<float>(identity[k]);
      g->dataid = 2 * mesh.mesh;
    }
  }
  // Beam, samples and marker before the paths: a full scene drops paths, never those.
  if (layers.on(Layer::kSamples) && s.samples > 0) {
    if (I.uploaded_samples != s.samples) {
      I.FillSamples(run.samples, s.samples, kSampleRadius * scale_);
      I.uploaded_samples = s.samples;
    }
    mjvGeom* g = I.NewGeom();
    if (g != nullptr) {
      const mjtNum identity[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
      I.InitGeom(g, mjGEOM_MESH, 1.0, Vec3::Zero(), kSampleRgba);
      for (int k = 0; k < 9; ++k) g->mat[k] = static_cast<float>(identity[k]);
      g->dataid = 2 * I.samples_mesh;
    }
  }
  if (layers.on(Layer::kBeam) && s.beam) {
    I.Connector(mjGEOM_CAPSULE, kBeamRadius * scale_, s.beam->origin, s.beam->end,
                s.beam->hit ? kBeamRgba : kMissBeamRgba, 0.8f);
  }
  if (layers.on(Layer::kVoronoi)) {
    // The active part of the Voronoi graph in blue, as in the paper's figures (Section 7).
    const size_t n = s.voronoi.size();
    const size_t stride = std::max<size_t>(1, (n + kMaxVoronoiSegments - 1) / kMaxVoronoiSegments);
    for (size_t k = 0; k < n; k += stride) {
      const int before = I.scn->ngeom;
      I.Connector(mjGEOM_LINE, kVoronoiWidth, s.voronoi[k].a, s.voronoi[k].b, kVoronoiRgba, kVoronoiEmission);
      if (I.scn->ngeom > before) I.scn->geoms[before].specular = 0.0f;  // no white sheen: the blue stays blue
    }
  }
  if (s.has_device && !gantry) {
    static constexpr float kMarker[4] = {1.0f, 1.0f, 1.0f, 1.0f};
    mjvGeom* g = I.NewGeom();
    if (g != nullptr) I.InitGeom(g, mjGEOM_SPHERE, kMarkerRadius * scale_, s.device, kMarker);
  }

  if (layers.on(Layer::kPaths)) {
    int64_t segments = 0;
    for (int64_t i = 0; i < s.position; ++i) {
      segments += std::max<int64_t>(0, static_cast<int64_t>(run.events.path(i).size()) - 1);
    }
    const int64_t stride = std::max<int64_t>(1, (segments + kMaxPathSegments - 1) / kMaxPathSegments);
    // Paths since the last sample insertion are drawn bright, older ones faint.
    int64_t recent = 0;
    for (int64_t i = s.position - 1; i >= 0; --i) {
      if (run.events.kind(i) == TrajectoryEvent::Kind::kSample) {
        recent = i + 1;
        break;
      }
    }
    static constexpr float kPositioning[2][4] = {{0.2f, 0.8f, 0.9f, 0.08f}, {0.2f, 0.8f, 0.9f, 0.95f}};
    static constexpr float kDetection[2][4] = {{0.85f, 0.3f, 0.9f, 0.08f}, {0.85f, 0.3f, 0.9f, 0.95f}};
    static constexpr float kInitialization[2][4] = {{1.0f, 1.0f, 1.0f, 0.2f}, {1.0f, 1.0f, 1.0f, 0.95f}};
    for (int64_t i = 0; i < s.position; ++i) {
      if (run.events.kind(i) != TrajectoryEvent::Kind::kMove) continue;
      const EventView e = run.events[i];
      if (e.path.size() < 2) continue;
      const int bright = i >= recent ? 1 : 0;
      const float* rgba = e.motion == TrajectoryEvent::Motion::kDetection        ? kDetection[bright]
                          : e.motion == TrajectoryEvent::Motion::kInitialization ? kInitialization[bright]
                                                                                 : kPositioning[bright];
      const int64_t step = bright ? 1 : stride;
      for (size_t k = 0; k + 1 < e.path.size(); k += step) {
        const size_t next = std::min<size_t>(e.path.size() - 1, k + step);
        I.Connector(mjGEOM_LINE, bright ? kRecentPathWidth : kPathWidth, e.path[k], e.path[next], rgba, 0.0f);
      }
    }
    static constexpr float kCurrent[4] = {1.0f, 1.0f, 1.0f, 1.0f};
    for (size_t k = 0; k + 1 < s.current_path.size(); ++k) {
      I.Connector(mjGEOM_LINE, kCurrentPathWidth, s.current_path[k], s.current_path[k + 1], kCurrent, 0.0f);
    }
  }
  mjr_setBuffer(window ? mjFB_WINDOW : mjFB_OFFSCREEN, I.con.get());
  const mjrRect viewport = {x, y, w, h};
  mjr_render(viewport, I.scn.get(), I.con.get());
  I.last_camera = I.scn->camera[0];
  I.last_aspect = static_cast<double>(w) / std::max(h, 1);
  I.last_w = w;
  I.last_h = h;
  if (text) {
    std::string names, values, footer;
    OverlayText(replay_, s, &names, &values, &footer);
    if (!notes_.empty()) footer += "\n" + notes_.substr(0, 160);
    if (!extra_help.empty()) footer += "\n" + extra_help;
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, names.c_str(), values.c_str(), I.con.get());
    mjr_overlay(mjFONT_NORMAL, mjGRID_BOTTOMLEFT, viewport, footer.c_str(), nullptr, I.con.get());
  } else if (!caption.empty()) {
    mjr_overlay(mjFONT_NORMAL, mjGRID_TOPLEFT, viewport, caption.c_str(), nullptr, I.con.get());
  }
}

Image ReplayRenderer::RenderImage(const ReplayState& state, const Layers& layers, int w, int h, bool text,
                                  const std::string& caption) {
  if (!impl_->con) throw MujocoError("ReplayRenderer::RenderImage before CreateGl");
  if (w > impl_->con->offWidth || h > impl_->con->offHeight || w < 1 || h < 1) {
    throw MujocoError("replay: frame of " + std::to_string(w) + " x " + std::to_string(h) +
                      " px does not fit the offscreen buffer of " + std::to_string(impl_->con->offWidth) + " x " +
                      std::to_string(impl_->con->offHeight) + " px");
  }
  Draw(state, layers, 0, 0, w, h, false, text, "", caption);
  return ReadPixels(w, h);
}

Image ReplayRenderer::ReadPixels(int w, int h) const {
  if (!impl_->con) throw MujocoError("ReplayRenderer::ReadPixels before CreateGl");
  std::vector<unsigned char> bottom_up(3 * static_cast<size_t>(w) * h);
  mjr_readPixels(bottom_up.data(), nullptr, {0, 0, w, h}, impl_->con.get());
  Image image(w, h);
  const size_t row = 3 * static_cast<size_t>(w);
  for (int r = 0; r < h; ++r) std::memcpy(image.at(0, r), &bottom_up[(h - 1 - r) * row], row);
  return image;
}

bool ReplayRenderer::Project(const Vec3& p, double* column, double* row) const {
  const mjvGLCamera& c = impl_->last_camera;
  const Vec3 pos(c.pos[0], c.pos[1], c.pos[2]);
  const Vec3 forward = Vec3(c.forward[0], c.forward[1], c.forward[2]).normalized();
  const Vec3 up = Vec3(c.up[0], c.up[1], c.up[2]).normalized();
  const Vec3 right = forward.cross(up);
  const Vec3 v = p - pos;
  const double z = v.dot(forward);
  if (!(z > 0.0)) return false;
  const double xs = c.frustum_near * v.dot(right) / z;  // on the near plane
  const double ys = c.frustum_near * v.dot(up) / z;
  const double half_width = 0.5 * impl_->last_aspect * (c.frustum_top - c.frustum_bottom);
  const double u = (xs - (c.frustum_center - half_width)) / (2.0 * half_width);
  const double t = (ys - c.frustum_bottom) / (c.frustum_top - c.frustum_bottom);
  *column = u * impl_->last_w;
  *row = (1.0 - t) * impl_->last_h;
  return true;
}

}  // namespace shapeprobe::sim
