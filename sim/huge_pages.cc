#include "sim/huge_pages.h"

#include <sys/stat.h>
#include <unistd.h>

#include <climits>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

namespace shapeprobe::sim {
namespace {

// The kernel's transparent huge pages are not off (`always` or `madvise`; glibc's tunable madvises them).
bool KernelOffersHugePages() {
  std::ifstream mode("/sys/kernel/mm/transparent_hugepage/enabled");
  std::string line;
  return std::getline(mode, line) && line.find("[never]") == std::string::npos;
}

}  // namespace

void UseHugePagesForHeap(char** argv) {
#if defined(__linux__) && defined(__GLIBC__)
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  if (tunables != nullptr && std::strstr(tunables, "glibc.malloc.hugetlb") != nullptr) return;
  const char* wanted = std::getenv("SHAPEPROBE_HUGE_PAGES");
  if (wanted != nullptr && std::strcmp(wanted, "0") == 0) return;
  const char* preload = std::getenv("LD_PRELOAD");
  if (preload != nullptr && std::strstr(preload, "vgpreload") != nullptr) return;  // under Valgrind
  if (!KernelOffersHugePages()) return;
  const bool had = tunables != nullptr;
  const std::string before = had ? tunables : "";  // setenv may free the string getenv pointed to
  const std::string value = (before.empty() ? "" : before + ":") + "glibc.malloc.hugetlb=1";
  if (setenv("GLIBC_TUNABLES", value.c_str(), 1) != 0) return;
  // The program's own path, not /proc/self/exe: the kernel names a process (comm: ps, top, pgrep) after the
  // file it execs, and the re-executed shapeprobe showed as `exe`. argv[0] stays as the caller gave it. The
  // path is used only while it is still this very file (a rebuild may have replaced or removed it).
  char self[PATH_MAX];
  const ssize_t length = readlink("/proc/self/exe", self, sizeof(self) - 1);
  struct stat running {}, named {};
  if (length > 0 && stat("/proc/self/exe", &running) == 0) {
    self[length] = '\0';
    if (stat(self, &named) == 0 && named.st_dev == running.st_dev && named.st_ino == running.st_ino)
      execv(self, argv);
  }
  execv("/proc/self/exe", argv);
  // The image could not be replaced: go on with small pages, the environment as it was.
  if (had) setenv("GLIBC_TUNABLES", before.c_str(), 1);
  else unsetenv("GLIBC_TUNABLES");
#else
  (void)argv;
#endif
}

bool HeapUsesHugePages() {
  const char* tunables = std::getenv("GLIBC_TUNABLES");
  return tunables != nullptr && std::strstr(tunables, "glibc.malloc.hugetlb=1") != nullptr && KernelOffersHugePages();
}

}  // namespace shapeprobe::sim
