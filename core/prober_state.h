// The probing algorithm as a stepping object, for tests, the viewer and the bench. Probe() in prober.h is
// the one-call interface built on it. CGAL stays behind the pimpl.
#pragma once

#include <array>
#include <memory>
#include <vector>

#include "core/prober.h"

namespace shapeprobe {

/// A current Voronoi edge (dual of a finite Delaunay facet), clipped to Omega, with its endpoints' status.
struct VoronoiEdgeView {
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();  ///< the part of the edge inside Omega, from a to b
  bool meets_omega = false;                 ///< false: the edge lies outside Omega (free, never probed)
  bool a_active = false, b_active = false;  ///< status of the two Voronoi vertices (outside Omega: active)
  bool in_del_v = false;                    ///< its dual facet is in Del^v_|S(E)
  std::array<Vec3, 3> facet{};              ///< the dual Delaunay facet's vertices
  std::array<int, 3> samples{};             ///< the same vertices as indices into samples()
};

class Prober {
 public:
  /// @throws std::invalid_argument when options are invalid.
  Prober(ProbeDevice& device, const ProbeOptions& options);
  ~Prober();
  Prober(const Prober&) = delete;
  Prober& operator=(const Prober&) = delete;

  /// Runs initialization (Section 3.2) and the initial construction (Section 3.1) of the first component.
  /// @returns false when the run already ended (status() tells why).
  bool Initialize();
  /// Refines one bad ball (Section 3.2 main loop). @returns false when no bad ball is left or the run ended.
  bool Step();
  /// Section 6: decides which components are meshed and starts a new run on one that is not.
  /// @returns true when a new run was started (then call Step() again).
  bool NextComponent();
  /// Initialize + Step until done + NextComponent, with budgets and progress.
  ProbeResult Run();

  /// The result so far (mesh extracted from the current Del^v), valid at any time.
  ProbeResult Snapshot() const;
  RunStatus status() const;
  bool finished() const;

  // --- Inspection for invariant tests (all O(size)). ---
  /// Every active Voronoi vertex's stored free path to outside Omega, from the vertex to a point on the
  /// boundary of Omega (P1). Roots (outside Omega) are omitted.
  std::vector<Polyline> ActivePaths() const;
  /// All current Voronoi edges with status (P2, Del^v vs Del_|S).
  std::vector<VoronoiEdgeView> VoronoiEdges() const;
  /// Only those with an active end or whose dual facet is in Del^v (the rest, most of the diagram, are not
  /// computed), outside Omega too (meets_omega false): what a replay shows, once those are left out.
  std::vector<VoronoiEdgeView> ShownVoronoiEdges() const;
  /// E so far, in insertion order.
  const std::vector<Vec3>& samples() const;
  /// Internal consistency (triangulation validity, node bookkeeping). Aborts with context when broken.
  void CheckInvariants() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace shapeprobe
