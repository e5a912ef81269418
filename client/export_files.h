// Snapshots as files that ParaView and OVITO open, written directly (no VTK
// library): for each snapshot (format 2, dem/snapshot_json.h)
//
//   VTK XML PolyData, ASCII:
//     grains_IIIIII.vtp    one vertex per particle (collision disk), point
//                          data radius, body, group, velocity, spin,
//                          coordination, rattler
//     contacts_IIIIII.vtp  one line per contact, from particle i's centre to
//                          the periodic image of j's beside it; cell data
//                          fn, ft, normal, branch, overlap, sliding, kind, i, j
//     grains.pvd, contacts.pvd  the two series, timestep = the state's index;
//                          each file's field data holds its state, cycle,
//                          eps_yy and sigma_yy_mpa
//   LAMMPS text dumps (OVITO's "LAMMPS dump" and "LAMMPS dump local"):
//     grains.dump          ITEM: ATOMS id mol type x y z radius vx vy vz omegaz
//                          coordination rattler, one frame per snapshot
//     contacts.dump        ITEM: ENTRIES id1 id2 fn ft nx ny bx by overlap
//                          sliding kind
//     states.csv           per frame: timestep, cycle, label, eps_yy, sigma_yy_mpa
//
// SI units throughout (m, m/s, rad/s, N); IIIIII is the state index. Ids:
// particle = index + 1 in the dumps (LAMMPS ids start at 1), index in VTK.
// Body: the grain's index for sample particles, -1 and -2 for the bottom and
// top pistons. Coordination and rattler are the grain's (as Z counts
// contacts); pistons have 0. Kind: 0 grain-grain, 1 grain-piston. ft is the
// tangential force along t = (-ny, nx) acting on j, n pointing from i to j.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "common/status.h"
#include "dem/snapshot.h"

namespace granlab::exporter {

struct Frame {
  const SnapshotRecord* snap = nullptr;
  double eps_yy = 0, sigma_yy_mpa = 0;  // of the pictured state
};

// Whether a snapshot can be exported: format 2 (velocities, spins, overlaps,
// sliding flags, grain counts); the reason names the state otherwise.
Status check_exportable(const SnapshotRecord& s);

// Each appends the names of the files it wrote to `files`.
Status write_vtk(const std::vector<Frame>& frames, const std::filesystem::path& dir, std::vector<std::string>& files);
Status write_lammps(const std::vector<Frame>& frames, const std::filesystem::path& dir,
                    std::vector<std::string>& files);

// Runs `write` on a fresh sibling directory of `dir` and renames it to `dir`
// once it succeeded, so a failed or interrupted export leaves no half-written
// directory: `dir` must not exist, or be an empty directory.
Status write_directory(const std::filesystem::path& dir,
                       const std::function<Status(const std::filesystem::path& tmp)>& write);

}  // namespace granlab::exporter
