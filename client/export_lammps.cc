// LAMMPS text dumps: particles as "dump custom", contacts as "dump local",
// the two OVITO reads (its LAMMPS dump and LAMMPS dump local readers), and
// the first one LAMMPS's own read_dump reads back.
#include <algorithm>
#include <sstream>

#include "client/export_detail.h"
#include "client/export_files.h"

namespace granlab::exporter {

namespace fs = std::filesystem;
using detail::g9;

namespace {

// Periodic in x, walls in y (the pistons), one grain thick in z.
void header(std::ostream& o, const SnapshotRecord& s, const char* count_item, std::size_t count) {
  double ylo = 0, yhi = 0;
  for (std::size_t i = 0; i < s.y.size(); ++i) {
    ylo = i ? std::min(ylo, s.y[i] - s.r[i]) : s.y[i] - s.r[i];
    yhi = i ? std::max(yhi, s.y[i] + s.r[i]) : s.y[i] + s.r[i];
  }
  o << "ITEM: TIMESTEP\n" << s.index << "\nITEM: " << count_item << "\n" << count << "\n";
  o << "ITEM: BOX BOUNDS pp ff pp\n0 " << g9(s.width) << "\n" << g9(ylo) << " " << g9(yhi) << "\n"
    << g9(-s.r_max) << " " << g9(s.r_max) << "\n";
}

void grains_frame(std::ostream& o, const SnapshotRecord& s) {
  const std::size_t n = s.x.size();
  header(o, s, "NUMBER OF ATOMS", n);
  o << "ITEM: ATOMS id mol type x y z radius vx vy vz omegaz coordination rattler\n";
  for (std::size_t i = 0; i < n; ++i) {
    const long long body = detail::body_of(s, i);
    o << i + 1 << ' ' << (body >= 0 ? body + 1 : 0) << ' ' << int(s.group[i]) + 1 << ' ' << g9(s.x[i]) << ' '
      << g9(s.y[i]) << " 0 " << g9(s.r[i]) << ' ' << g9(s.vx[i]) << ' ' << g9(s.vy[i]) << " 0 " << g9(s.spin[i])
      << ' ' << detail::coordination_of(s, i) << ' ' << detail::rattler_of(s, i) << '\n';
  }
}

void contacts_frame(std::ostream& o, const SnapshotRecord& s) {
  const std::size_t m = s.ci.size();
  header(o, s, "NUMBER OF ENTRIES", m);
  o << "ITEM: ENTRIES id1 id2 fn ft nx ny bx by overlap sliding kind\n";
  for (std::size_t k = 0; k < m; ++k) {
    const detail::ContactGeometry g = detail::contact_geometry(s, k);
    o << s.ci[k] + 1 << ' ' << s.cj[k] + 1 << ' ' << g9(s.fn[k]) << ' ' << g9(s.ft[k]) << ' ' << g9(g.nx) << ' '
      << g9(g.ny) << ' ' << g9(g.bx) << ' ' << g9(g.by) << ' ' << g9(s.overlap[k]) << ' ' << int(s.sliding[k]) << ' '
      << g.kind << '\n';
  }
}

}  // namespace

Status write_lammps(const std::vector<Frame>& frames, const fs::path& dir, std::vector<std::string>& files) {
  std::ostringstream grains, contacts, states;
  states << "timestep,cycle,label,eps_yy,sigma_yy_mpa\n";
  for (const Frame& f : frames) {
    GL_TRY(check_exportable(*f.snap));
    grains_frame(grains, *f.snap);
    contacts_frame(contacts, *f.snap);
    states << f.snap->index << ',' << f.snap->cycle << ',' << f.snap->label << ',' << g9(f.eps_yy) << ','
           << g9(f.sigma_yy_mpa) << '\n';
  }
  GL_TRY(detail::write_file(dir / "grains.dump", grains.str(), files));
  GL_TRY(detail::write_file(dir / "contacts.dump", contacts.str(), files));
  GL_TRY(detail::write_file(dir / "states.csv", states.str(), files));
  return Status::Ok();
}

}  // namespace granlab::exporter
