// What the VTK and the LAMMPS writers share (export_files.h): per particle
// and per contact, the values both formats write.
#pragma once

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "common/status.h"

#include "dem/snapshot.h"

namespace granlab::exporter::detail {

struct ContactGeometry {
  double nx = 0, ny = 0;  // unit normal, i to j's image
  double bx = 0, by = 0;  // branch: centre of i to the image of j's centre, m
  double xj = 0;          // x of j's image beside i, m
  int kind = 0;           // 0 grain-grain, 1 grain-piston
};
ContactGeometry contact_geometry(const SnapshotRecord& s, std::size_t k);

// The sample grain of particle i, or -1 / -2 for the bottom / top piston.
long long body_of(const SnapshotRecord& s, std::size_t i);
// The grain's contact count and rattler flag; 0 for piston particles.
int coordination_of(const SnapshotRecord& s, std::size_t i);
int rattler_of(const SnapshotRecord& s, std::size_t i);

// Writes `text` to `path` and appends its file name to `files`.
Status write_file(const std::filesystem::path& path, const std::string& text, std::vector<std::string>& files);

// "%.9g": a float's precision, which is what the snapshot holds.
inline std::string g9(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

}  // namespace granlab::exporter::detail
