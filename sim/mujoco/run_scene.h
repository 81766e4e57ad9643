// What the replay shows of a run's world, and the MJCF scene of a run directory (issue 7).
//
// DisplayObjects: the scenario's objects as MuJoCo geoms: MuJoCo primitives as they are, every other object as
// a world-frame triangle mesh (mesh files read with sim/mesh_io.h, `tessellate` objects and analytic worlds
// tessellated with sim/tessellate.h at a display resolution).
//
// WriteRunScene: `RUN_DIR/scene.xml` for `mujoco-simulate`, the object on the left and the reconstruction
// (mesh.off, red, with its samples) beside it on the right, plus `RUN_DIR/scene_object<i>.stl` and
// `RUN_DIR/scene_reconstruction.stl` that it references by relative path.
#pragma once

#include <string>
#include <vector>

#include "core/mesh.h"
#include "sim/mujoco/mujoco_world.h"
#include "sim/replay.h"
#include "sim/scenario.h"

namespace shapeprobe::sim {

/// The objects of a scenario for display. Mesh objects carry their file name in `files` (binary STL bytes,
/// in world coordinates, object pos zero).
struct DisplayObjects {
  std::vector<SceneObject> objects;
  std::vector<MemoryFile> files;
  std::vector<TriMesh> meshes;  ///< (objects) world-frame triangles of mesh objects; empty for primitives
};

/// Tessellation radius bound for analytic shapes shown in the replay: Omega's circumradius / this [-].
inline constexpr double kDisplayTessellationDivisor = 48.0;

/// Builds the display objects of `scenario` (analytic world: its shape; MuJoCo world: its object list).
/// @throws std::invalid_argument, MeshIoError naming the object or file that cannot be shown.
DisplayObjects MakeDisplayObjects(const Scenario& scenario);

/// Binary STL bytes of `mesh` (little-endian float32, one normal per facet).
std::string BinaryStlBytes(const TriMesh& mesh);

/// Writes RUN_DIR/scene.xml (and the STL files it references) for the run in `run_dir`, then compiles it
/// with MuJoCo to check that mujoco-simulate will open it. Returns the scene's path.
/// @throws RunDirectoryError (sim/replay.h) for an unusable run directory; std::runtime_error naming a file
///         that cannot be written; MujocoError when the scene does not compile.
std::string WriteRunScene(const std::string& run_dir);
/// The same for a run already loaded (writes into run.dir).
std::string WriteRunScene(const RunData& run);

}  // namespace shapeprobe::sim
