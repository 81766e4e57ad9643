// Transparent huge pages for the heap. The core's state is a few large pointer-linked structures (CGAL's
// cells and vertices, the roadmap's nodes, the side records; 30 MB on the torus at 0.05, 4 GB on the chair at
// 0.025), read in no order a cache could follow: with 4 KB pages every first touch is a page fault and the
// reads find their page in the TLB far less often than with 2 MB pages. glibc's malloc puts its arenas on
// 2 MB pages when the tunable glibc.malloc.hugetlb=1 is set (glibc >= 2.35; Debian 12 ships 2.36), which it
// reads only when a process starts.
// Measured (bench/README.md, "Huge pages for the heap"): the core's time per sample -19 % (paper's strategy)
// and -17 % (line casts), median of twelve runs; costs and meshes bitwise unchanged, peak memory +0-2 MB.
#pragma once

namespace shapeprobe::sim {

/// Called first thing in main: unless the heap already uses huge pages (GLIBC_TUNABLES names
/// glibc.malloc.hugetlb, so a re-executed process goes on here), SHAPEPROBE_HUGE_PAGES=0 asks not to, the
/// kernel's transparent huge pages are off (`never`) or the process runs under Valgrind (which a new image
/// would escape), re-executes this program (its path as /proc/self/exe links it, so the process keeps its
/// name; same arguments and environment) with glibc.malloc.hugetlb=1 added to GLIBC_TUNABLES. Returns (and the
/// program runs as it is) when it does not or cannot; on success it does not return.
void UseHugePagesForHeap(char** argv);

/// Whether this process started with glibc.malloc.hugetlb=1 and the kernel offers transparent huge pages (the
/// run summary and the bench print it beside their timings).
bool HeapUsesHugePages();

}  // namespace shapeprobe::sim
