#include "sim/mujoco/mujoco_model.h"

#include <mujoco/mujoco.h>

#include <cstring>
#include <mutex>

namespace shapeprobe::sim {
namespace {

thread_local std::vector<std::string> tls_warnings;

void ThrowingError(const char* message) { throw MujocoError(std::string("MuJoCo error: ") + message); }

void CollectingWarning(const char* message) { tls_warnings.emplace_back(message); }

constexpr char kSceneFileName[] = "shapeprobe_scene.xml";
constexpr int kErrorBufferSize = 4096;

struct VfsDeleter {
  void operator()(mjVFS* vfs) const {
    mj_deleteVFS(vfs);
    delete vfs;
  }
};

void AddMemoryFile(mjVFS* vfs, const std::string& name, const std::string& bytes, const std::string& scene) {
  int rc = mj_makeEmptyFileVFS(vfs, name.c_str(), static_cast<int>(bytes.size()));
  if (rc != 0) {
    throw MujocoError(scene + ": cannot add in-memory file '" + name + "' to MuJoCo's VFS (" +
                      (rc == 1 ? "VFS full" : "repeated name") + ")");
  }
  int index = mj_findFileVFS(vfs, name.c_str());
  std::memcpy(vfs->filedata[index], bytes.data(), bytes.size());
}

}  // namespace

void InstallMujocoHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    mju_user_error = ThrowingError;
    mju_user_warning = CollectingWarning;
  });
}

std::vector<std::string> TakeMujocoWarnings() {
  std::vector<std::string> out;
  out.swap(tls_warnings);
  return out;
}

void MujocoModel::ModelDeleter::operator()(mjModel_* m) const { mj_deleteModel(m); }
void MujocoModel::DataDeleter::operator()(mjData_* d) const { mj_deleteData(d); }

MujocoModel::MujocoModel() = default;
MujocoModel::MujocoModel(MujocoModel&&) noexcept = default;
MujocoModel& MujocoModel::operator=(MujocoModel&&) noexcept = default;
MujocoModel::~MujocoModel() = default;

MujocoModel MujocoModel::Load(const std::string& xml, const std::string& scene_name,
                              const std::vector<MemoryFile>& files) {
  InstallMujocoHandlers();
  std::unique_ptr<mjVFS, VfsDeleter> vfs(new mjVFS);  // ~2 MB: never on the stack
  mj_defaultVFS(vfs.get());
  AddMemoryFile(vfs.get(), kSceneFileName, xml, scene_name);
  for (const MemoryFile& file : files) AddMemoryFile(vfs.get(), file.name, file.bytes, scene_name);

  char error[kErrorBufferSize] = "";
  MujocoModel out;
  out.model_.reset(mj_loadXML(kSceneFileName, vfs.get(), error, kErrorBufferSize));
  if (!out.model_) {
    throw MujocoError(scene_name + ": MuJoCo could not load the scene: " + std::string(error));
  }
  if (error[0] != '\0') tls_warnings.push_back(scene_name + ": " + error);  // compiler warning, model loaded
  out.data_.reset(mj_makeData(out.model_.get()));
  if (!out.data_) throw MujocoError(scene_name + ": MuJoCo could not allocate mjData");
  return out;
}

// Declared in mujoco_device.h (the header the app includes); defined here, next to the rest of the C API.
std::string MujocoVersion() {
  const int v = mj_version();  // 100 * major + 10 * minor + patch
  return std::to_string(v / 100) + "." + std::to_string(v / 10 % 10) + "." + std::to_string(v % 10);
}

}  // namespace shapeprobe::sim
