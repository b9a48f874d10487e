#pragma once
// The snapshot file: the complete state of a sphere scene (cell, particles,
// velocities, contact list with forces and tangential history) so that a run
// can be saved, resumed and analysed. Text, versioned, full double precision
// (%.17g round-trips exactly). The format is documented in docs/formats.md,
// section "Snapshot".
#include <map>
#include <string>

#include "polyelastic/dem/particles.hpp"

namespace polyelastic::dem {

constexpr int kSnapshotVersion = 1;            ///< sphere scenes (unchanged)
constexpr int kSnapshotVersionPolyhedra = 2;   ///< polyhedral scenes: shape, r_s, orientations, per-point history

struct Snapshot {
  Scene scene;
  /// "# key: value" lines (material parameters, protocol, seed, ...), informative.
  std::map<std::string, std::string> metadata;
};

/// Text of a snapshot.
std::string format_snapshot(const Snapshot& snap);
/// Writes a snapshot atomically (nothing partial is left on failure).
void write_snapshot(const std::string& path, const Snapshot& snap);
/// Parses a snapshot; throws InputError(file, line, what) on any defect
/// (unknown version, missing or malformed line, wrong counts, non-finite values).
Snapshot parse_snapshot(const std::string& text, const std::string& path);
Snapshot read_snapshot(const std::string& path);

/// The number stored under key `key` of a snapshot's metadata, or `fallback` when there is
/// none; throws InputError(path, 0, ...) when the value is not a number.
/// `path` names the snapshot in the message.
double metadata_number(const std::map<std::string, std::string>& metadata, const std::string& key, double fallback,
                       const std::string& path = "snapshot");

}  // namespace polyelastic::dem
