// sim/mujoco/replay_renderer.h headless (EGL surfaceless, else OSMesa; Mesa llvmpipe on CI): a real probing run
// of the unit sphere is written as a run directory, replayed and rendered, and the pixels are checked where
// the camera projects the object, the beam, the samples and the reconstruction. Also: PNG round trip, the
// run's scene.xml compiles.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>

#include "core/prober.h"
#include "mujoco_fixture.h"
#include "sim/analytic_device.h"
#include "sim/image.h"
#include "sim/implicit_shape.h"
#include "sim/mujoco/gl_context.h"
#include "sim/mujoco/replay_renderer.h"
#include "sim/mujoco/run_scene.h"
#include "sim/replay.h"
#include "sim/run_writer.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 320;
constexpr int kHeight = 240;
constexpr int kColourTolerance = 40;     // [0..255] per channel: shading and blending of the same colour
constexpr int kSearchRadius = 3;         // [px] around a projected point
constexpr double kMinBeamCoverage = 0.8; // [-] fraction of points along the beam that must show its colour
constexpr int kBackgroundDifference = 30;  // [0..255] sum over channels: a pixel "differs" from another
constexpr int kViewerFrames = 3;           // frames the windowed viewer plays

constexpr const char* kScenario = R"(name: render_sphere
world: {type: analytic, shape: {expr: "x^2+y^2+z^2-1"}, reach: 1.0}
omega: {ball: {center: [0, 0, 0], radius: 1.5}}
standoff: 0.1
interior_points: [{name: sphere, point: [0, 0, 0]}]
epsilon: 0.5
epsilon_s: 1.0
)";

int Difference(const uint8_t* a, const uint8_t* b) {
  return std::abs(a[0] - b[0]) + std::abs(a[1] - b[1]) + std::abs(a[2] - b[2]);
}

// Whether some pixel within kSearchRadius of (column, row) satisfies `is`.
bool Near(const Image& image, double column, double row, const std::function<bool(const uint8_t*)>& is) {
  for (int dy = -kSearchRadius; dy <= kSearchRadius; ++dy) {
    for (int dx = -kSearchRadius; dx <= kSearchRadius; ++dx) {
      const int x = static_cast<int>(std::lround(column)) + dx, y = static_cast<int>(std::lround(row)) + dy;
      if (x >= 0 && y >= 0 && x < image.width && y < image.height && is(image.at(x, y))) return true;
    }
  }
  return false;
}

// The beam's yellow (kBeamRgba) after shading: bright, red and green alike, little blue. The background is a
// blue-grey gradient, the object grey, the facets red, the samples blue: none of them passes.
bool BeamColoured(const uint8_t* p) {
  return p[0] > 140 && p[1] > 0.6 * p[0] && p[1] < p[0] + kColourTolerance && p[2] < 0.5 * p[0];
}
// The active Voronoi graph's blue (kVoronoiRgba) on lines: bright blue, green about half of it, red lower.
// Neither the background (grey-blue: green and red close to blue) nor the object, facets, beam or paths pass.
bool VoronoiColoured(const uint8_t* p) {
  return p[2] > 150 && p[1] > 0.3 * p[2] && p[1] < 0.65 * p[2] && p[0] < 0.45 * p[2];
}
bool RedDominant(const uint8_t* p) { return p[0] > p[1] + 50 && p[0] > p[2] + 50; }
bool BlueDominant(const uint8_t* p) { return p[2] > p[0] + 50 && p[2] > p[1] + 30; }

Layers Only(std::initializer_list<Layer> on) {
  Layers layers;
  for (int i = 0; i < kLayerCount; ++i) layers.Set(static_cast<Layer>(i), false);
  for (Layer l : on) layers.Set(l, true);
  return layers;
}

class RenderTest : public testing::MujocoTest {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("shapeprobe_render_test_" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const fs::path yaml = *dir_ / "scenario.yaml";
    std::ofstream(yaml) << kScenario << "output: {dir: " << (*dir_ / "run").string() << "}\n";
    const Scenario scenario = LoadScenario(yaml.string());
    AnalyticDeviceOptions options;
    options.max_range = 2.0 * scenario.probe.omega.Inflated(scenario.probe.standoff).CircumRadius();
    options.feature_size = scenario.probe.epsilon_s;
    AnalyticDevice device(ImplicitShape::Compile(scenario.world.shape), options);
    const ProbeResult result = Probe(device, scenario.probe);
    ASSERT_EQ(result.status, RunStatus::kConverged);
    WriteRunDirectory((*dir_ / "run").string(), scenario, result);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  void SetUp() override {
    testing::MujocoTest::SetUp();
    replay_ = std::make_unique<Replay>(LoadRunDirectory((*dir_ / "run").string()));
    gl_ = std::make_unique<OffscreenGlContext>(kWidth, kHeight);
    renderer_ = std::make_unique<ReplayRenderer>(*replay_);
    renderer_->CreateGl(kWidth, kHeight);
  }
  void TearDown() override {
    renderer_.reset();
    gl_.reset();
    testing::MujocoTest::TearDown();
  }

  Image Render(int64_t position, const Layers& layers) {
    return renderer_->RenderImage(replay_->StateAt(position), layers, kWidth, kHeight, false);
  }

  static fs::path* dir_;
  std::unique_ptr<Replay> replay_;
  std::unique_ptr<OffscreenGlContext> gl_;
  std::unique_ptr<ReplayRenderer> renderer_;
};
fs::path* RenderTest::dir_ = nullptr;

TEST_F(RenderTest, ObjectCoversItsProjectedCentreAndNotTheCorners) {
  EXPECT_TRUE(renderer_->has_object()) << renderer_->notes();
  const Image with = Render(0, Only({Layer::kObject}));
  const Image without = Render(0, Only({}));
  double cx = 0, cy = 0;
  ASSERT_TRUE(renderer_->Project(Vec3::Zero(), &cx, &cy));
  ASSERT_GT(cx, 0.25 * kWidth);
  ASSERT_LT(cx, 0.75 * kWidth);
  const int x = static_cast<int>(cx), y = static_cast<int>(cy);
  EXPECT_GT(Difference(with.at(x, y), without.at(x, y)), kBackgroundDifference)
      << "object centre pixel equals the background";
  // A point on the sphere's silhouette side, half a radius from the centre, is covered too.
  double sx = 0, sy = 0;
  ASSERT_TRUE(renderer_->Project(Vec3(0, 0, 0.5), &sx, &sy));
  EXPECT_GT(Difference(with.at(int(sx), int(sy)), without.at(int(sx), int(sy))), kBackgroundDifference);
  // Far outside the object (Omega has radius 1.5, the sphere 1): the corners are background in both.
  EXPECT_LE(Difference(with.at(2, kHeight - 3), without.at(2, kHeight - 3)), 3);
  EXPECT_LE(Difference(with.at(kWidth - 3, 2), without.at(kWidth - 3, 2)), 3);
}

TEST_F(RenderTest, BeamIsDrawnAlongItsProjectedSegment) {
  // The first position whose last event is a probe that hit.
  int64_t position = -1;
  for (int64_t p = 1; p <= replay_->size(); ++p) {
    const EventView e = replay_->run().events[p - 1];
    if (e.kind == TrajectoryEvent::Kind::kProbe && e.result.hit && e.result.distance > 0.3) {
      position = p;
      break;
    }
  }
  ASSERT_GT(position, 0);
  const ReplayState state = replay_->StateAt(position);
  ASSERT_TRUE(state.beam.has_value());
  const Image beam = Render(position, Only({Layer::kBeam}));
  const Image none = Render(position, Only({}));
  int covered = 0, inside = 0, coincidental = 0;
  for (int i = 1; i < 20; ++i) {
    const Vec3 p = state.beam->origin + (i / 20.0) * (state.beam->end - state.beam->origin);
    double c = 0, r = 0;
    ASSERT_TRUE(renderer_->Project(p, &c, &r));
    if (c < 0 || r < 0 || c >= kWidth || r >= kHeight) continue;
    ++inside;
    if (Near(beam, c, r, BeamColoured)) ++covered;
    if (Near(none, c, r, BeamColoured)) ++coincidental;
  }
  ASSERT_GE(inside, 10) << "the beam is mostly out of view";
  EXPECT_GE(covered, kMinBeamCoverage * inside) << covered << " of " << inside << " points show the beam colour";
  EXPECT_EQ(coincidental, 0) << "the background has the beam colour";
}

TEST_F(RenderTest, ReconstructionAndSamplesAreVisibleAtTheEnd) {
  const int64_t end = replay_->size();
  const ReplayState state = replay_->StateAt(end);
  ASSERT_EQ(state.facets.size(), replay_->run().mesh.triangles.size());
  ASSERT_GT(state.facets.size(), 20u);
  EXPECT_EQ(state.bad_facets, 0);  // converged: every final facet is good (red)

  const Image facets = Render(end, Only({Layer::kFacets}));
  const Image none = Render(end, Only({}));
  double cx = 0, cy = 0;
  ASSERT_TRUE(renderer_->Project(Vec3::Zero(), &cx, &cy));
  EXPECT_TRUE(RedDominant(facets.at(int(cx), int(cy))));
  EXPECT_FALSE(RedDominant(none.at(int(cx), int(cy))));
  int red = 0;
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) red += RedDominant(facets.at(x, y)) ? 1 : 0;
  }
  // The reconstruction of the unit sphere covers a disc around the centre: a good part of the frame.
  EXPECT_GT(red, kWidth * kHeight / 20);

  // At the start no facet is shown.
  const Image start = Render(0, Only({Layer::kFacets}));
  EXPECT_FALSE(RedDominant(start.at(int(cx), int(cy))));

  // Samples: blue spheres at the projected samples facing the camera (those on the near half).
  const Image samples = Render(end, Only({Layer::kSamples}));
  int shown = 0, tested = 0;
  for (const Vec3& p : replay_->run().samples) {
    double c = 0, r = 0;
    if (!renderer_->Project(p, &c, &r) || c < 0 || r < 0 || c >= kWidth || r >= kHeight) continue;
    ++tested;
    if (Near(samples, c, r, BlueDominant)) ++shown;
  }
  ASSERT_GT(tested, 10);
  // Samples on the far side are hidden by the near ones only where they overlap: most are visible.
  EXPECT_GE(shown, tested * 3 / 4) << shown << " of " << tested;
}

TEST_F(RenderTest, VoronoiGraphIsDrawnWhenOnAndVanishesWhenOff) {
  const int64_t middle = replay_->size() / 2;
  const ReplayState state = replay_->StateAt(middle);
  ASSERT_TRUE(state.core_exact) << replay_->core_note();
  ASSERT_GT(state.voronoi.size(), 20u);
  Layers layers = Only({Layer::kVoronoi});
  const Image on = Render(middle, layers);
  layers.Toggle(Layer::kVoronoi);
  const Image off = Render(middle, layers);
  const auto count = [](const Image& image) {
    int n = 0;
    for (int y = 0; y < kHeight; ++y)
      for (int x = 0; x < kWidth; ++x) n += VoronoiColoured(image.at(x, y)) ? 1 : 0;
    return n;
  };
  EXPECT_GT(count(on), kWidth * kHeight / 200) << "too few pixels in the Voronoi colour";
  EXPECT_EQ(count(off), 0) << "the Voronoi colour without the layer";
  // The colour sits where the edges project: near the midpoints of the longer edges in view.
  int inside = 0, covered = 0;
  for (const ShownEdge& e : state.voronoi) {
    double c0 = 0, r0 = 0, c1 = 0, r1 = 0, c = 0, r = 0;
    if (!renderer_->Project(e.a, &c0, &r0) || !renderer_->Project(e.b, &c1, &r1)) continue;
    if (std::hypot(c1 - c0, r1 - r0) < 4 * kSearchRadius) continue;
    if (!renderer_->Project(0.5 * (e.a + e.b), &c, &r) || c < 0 || r < 0 || c >= kWidth || r >= kHeight) continue;
    ++inside;
    covered += Near(on, c, r, VoronoiColoured) ? 1 : 0;
  }
  ASSERT_GT(inside, 10);
  EXPECT_GE(covered, kMinBeamCoverage * inside) << covered << " of " << inside << " edge midpoints show the colour";
  // With every layer on, turning the graph off removes its pixels too.
  Layers all;
  const int with = count(Render(middle, all));
  all.Toggle(Layer::kVoronoi);
  const int without = count(Render(middle, all));
  EXPECT_GT(with, 3 * without + 50) << with << " vs " << without;
}

TEST_F(RenderTest, LayersAndTextChangeTheImage) {
  const int64_t end = replay_->size();
  const Image all = Render(end, Layers());
  const Image no_gantry = Render(end, [] {
    Layers l;
    l.Set(Layer::kGantry, false);
    return l;
  }());
  int changed = 0;
  for (size_t i = 0; i < all.rgb.size(); i += 3) changed += Difference(&all.rgb[i], &no_gantry.rgb[i]) > 0;
  EXPECT_GT(changed, 100) << "the gantry layer draws nothing";
  const Image text = renderer_->RenderImage(replay_->StateAt(end), Layers(), kWidth, kHeight, true);
  int text_changed = 0;
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 100; ++x) text_changed += Difference(text.at(x, y), all.at(x, y)) > kBackgroundDifference;
  }
  EXPECT_GT(text_changed, 50) << "no overlay text in the top-left corner";
}

TEST_F(RenderTest, PngRoundTripAndContactSheet) {
  const Image frame = Render(replay_->size(), Layers());
  const std::string path = (*dir_ / "frame.png").string();
  WritePng(frame, path);
  const Image back = ReadStoredPng(path);
  EXPECT_EQ(back.width, kWidth);
  EXPECT_EQ(back.height, kHeight);
  EXPECT_EQ(back.rgb, frame.rgb);
  const Image sheet = ContactSheet({frame, frame, frame}, 2, 4, 0);
  EXPECT_EQ(sheet.width, 4 + 2 * (kWidth + 4));
  EXPECT_EQ(sheet.height, 4 + 2 * (kHeight + 4));
  EXPECT_EQ(Difference(sheet.at(4 + kWidth + 4 + 10, 4 + 10), frame.at(10, 10)), 0);
  EXPECT_EQ(Difference(sheet.at(4 + kWidth + 4 + 10, 4 + kHeight + 4 + 10), std::array<uint8_t, 3>{0, 0, 0}.data()),
            0);  // the empty fourth cell is background
}

// The GLFW window itself, on a virtual display: `shapeprobe view --frames` plays the run and exits 0, and its
// screenshot of the last frame shows the reconstruction. xvfb-run comes with scripts/install_deps.sh.
TEST_F(RenderTest, ViewerWindowUnderXvfbPlaysTheRunAndExits) {
  ASSERT_EQ(std::system("command -v xvfb-run > /dev/null 2>&1"), 0)
      << "xvfb-run is missing: scripts/install_deps.sh installs it (Debian package xvfb)";
  const std::string shapeprobe = std::string(SHAPEPROBE_BINARY_DIR) + "/apps/shapeprobe";
  ASSERT_TRUE(fs::exists(shapeprobe)) << shapeprobe << ": build the shapeprobe target first";
  const fs::path shot = *dir_ / "view_last.png", log = *dir_ / "view.log";
  const std::string command = "xvfb-run -a -s '-screen 0 1280x1024x24' " + shapeprobe + " view " +
                              (*dir_ / "run").string() + " --frames " + std::to_string(kViewerFrames) +
                              " --screenshot " + shot.string() + " > " + log.string() + " 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(log);
  const std::string output((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_TRUE(WIFEXITED(status)) << output;
  ASSERT_EQ(WEXITSTATUS(status), 0) << output;
  EXPECT_NE(output.find("drew " + std::to_string(kViewerFrames) + " frames"), std::string::npos) << output;
  EXPECT_NE(output.find("ended at event " + std::to_string(replay_->size())), std::string::npos) << output;

  const Image image = ReadStoredPng(shot.string());
  ASSERT_GT(image.width, 200);
  ASSERT_GT(image.height, 200);
  // At the end the reconstruction (red facets) covers the middle of the window, where the object is.
  int red = 0;
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x) red += RedDominant(image.at(x, y)) ? 1 : 0;
  EXPECT_GT(red, image.width * image.height / 50) << "no reconstruction in the window's last frame";
  const uint8_t* middle = image.at(image.width / 2, image.height / 2);
  const uint8_t* edge = image.at(image.width - 3, image.height / 2);
  EXPECT_GT(Difference(middle, edge), kBackgroundDifference) << "the middle of the window is background";
}

TEST_F(RenderTest, RunSceneCompiles) {
  const std::string scene = WriteRunScene((*dir_ / "run").string());
  EXPECT_TRUE(fs::exists(scene));
  EXPECT_TRUE(fs::exists(*dir_ / "run" / "scene_reconstruction.stl"));
  EXPECT_TRUE(fs::exists(*dir_ / "run" / "scene_object0.stl"));
  std::ifstream in(scene);
  const std::string xml((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(xml.find("<geom name=\"reconstruction\""), std::string::npos);
  EXPECT_NE(xml.find("<site name=\"sample0\""), std::string::npos);
}

}  // namespace
}  // namespace shapeprobe::sim
