// Ownership of MuJoCo's model and data, loading MJCF from memory, and MuJoCo's error and warning channels.
//
// MuJoCo 2.2.2's default error handler prints "Press Enter to exit" and waits on stdin; without handlers it
// appends to MUJOCO_LOG.TXT in the working directory (shared/notes/mujoco-2.2.2.md, "Errors"). Every entry
// point of sim/mujoco calls InstallMujocoHandlers() first: errors then throw MujocoError and warnings are
// collected for the caller to inspect (TakeMujocoWarnings). No MuJoCo header is included here: mjModel and
// mjData are forward-declared, so only sim/mujoco/*.cc see MuJoCo.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

struct mjModel_;
struct mjData_;

namespace shapeprobe::sim {

/// A MuJoCo failure: a model that does not load (the message names the file or the scene), or mju_error.
class MujocoError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Installs the throwing error handler and the collecting warning handler (idempotent, thread-safe).
void InstallMujocoHandlers();

/// Returns and clears the MuJoCo warnings issued so far (in order) by this thread.
std::vector<std::string> TakeMujocoWarnings();

/// A file handed to MuJoCo from memory (MuJoCo's VFS looks files up by name without directory).
struct MemoryFile {
  std::string name;   ///< unique, no directory part
  std::string bytes;  ///< file contents (binary allowed)
};

/// An mjModel and one mjData, owned together. Move-only.
class MujocoModel {
 public:
  /// Compiles `xml` (MJCF text). `scene_name` is what error messages call it (e.g. the scenario file);
  /// `files` are extra in-memory files the MJCF refers to by name (meshes converted from OFF/PLY, ...).
  /// Files on disk are referenced by absolute path inside the MJCF.
  /// @throws MujocoError "SCENE_NAME: MuJoCo could not load the scene: <MuJoCo's message>".
  static MujocoModel Load(const std::string& xml, const std::string& scene_name,
                          const std::vector<MemoryFile>& files = {});

  /// Empty: model() and data() are null.
  MujocoModel();
  MujocoModel(MujocoModel&&) noexcept;
  MujocoModel& operator=(MujocoModel&&) noexcept;
  ~MujocoModel();

  mjModel_* model() const { return model_.get(); }
  mjData_* data() const { return data_.get(); }

 private:
  struct ModelDeleter {
    void operator()(mjModel_* m) const;
  };
  struct DataDeleter {
    void operator()(mjData_* d) const;
  };
  std::unique_ptr<mjModel_, ModelDeleter> model_;
  std::unique_ptr<mjData_, DataDeleter> data_;
};

}  // namespace shapeprobe::sim
