#include "client/export_files.h"

#include <cmath>
#include <fstream>
#include <system_error>
#include <unistd.h>

#include "client/export_detail.h"

namespace granlab::exporter {

namespace fs = std::filesystem;

namespace {
// 'path', by appends: GCC 12 warns (-Wrestrict, a known false positive) on
// "'" + std::string.
std::string q(const fs::path& p) {
  std::string s = "'";
  s += p.string();
  s += "'";
  return s;
}
}  // namespace

namespace detail {

ContactGeometry contact_geometry(const SnapshotRecord& s, std::size_t k) {
  const std::size_t i = static_cast<std::size_t>(s.ci[k]), j = static_cast<std::size_t>(s.cj[k]);
  ContactGeometry g;
  double dx = s.x[j] - s.x[i];
  dx -= s.width * std::round(dx / s.width);  // the image of j nearest i
  const double dy = s.y[j] - s.y[i];
  const double d = std::hypot(dx, dy);
  g.bx = dx;
  g.by = dy;
  g.xj = s.x[i] + dx;
  if (d > 0) g.nx = dx / d, g.ny = dy / d;
  g.kind = (s.group[i] != 0 || s.group[j] != 0) ? 1 : 0;
  return g;
}

long long body_of(const SnapshotRecord& s, std::size_t i) {
  if (s.group[i] == 1) return -1;
  if (s.group[i] == 2) return -2;
  return static_cast<long long>(i) / s.particles_per_body;
}

int coordination_of(const SnapshotRecord& s, std::size_t i) {
  const long long b = body_of(s, i);
  return b >= 0 ? s.grain_contacts[static_cast<std::size_t>(b)] : 0;
}

int rattler_of(const SnapshotRecord& s, std::size_t i) {
  const long long b = body_of(s, i);
  return b >= 0 ? s.grain_rattler[static_cast<std::size_t>(b)] : 0;
}

Status write_file(const fs::path& path, const std::string& text, std::vector<std::string>& files) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) return Status::Io("cannot write " + q(path));
  f << text;
  f.close();
  if (!f) return Status::Io("writing " + q(path) + " failed (disk full?)");
  files.push_back(path.filename().string());
  return Status::Ok();
}

}  // namespace detail

Status check_exportable(const SnapshotRecord& s) {
  if (s.format < 2)
    return Status::FailedPrecondition(
        "the snapshot of state " + std::to_string(s.index) +
        " was stored by an older worker in format 1 (positions to 1e-4 Rmax, forces to 4 digits, no velocities, "
        "spins or overlaps): it cannot be exported; run the job again with this build's workers");
  return Status::Ok();
}


Status write_directory(const fs::path& dir, const std::function<Status(const fs::path& tmp)>& write) {
  std::error_code ec;
  const fs::path target = fs::absolute(dir, ec);
  if (ec) return Status::InvalidArgument(q(dir) + ": " + ec.message());
  if (fs::exists(target, ec)) {
    if (!fs::is_directory(target, ec)) return Status::InvalidArgument(q(dir) + " exists and is not a directory");
    if (!fs::is_empty(target, ec))
      return Status::InvalidArgument(q(dir) + " is not empty: give a new or an empty directory");
  }
  const fs::path parent = target.parent_path();
  if (!fs::is_directory(parent, ec))
    return Status::InvalidArgument(q(parent) + " (where " + q(dir) + " would go) is not a directory");
  std::string name = ".";
  name += target.filename().string();
  name += ".partial-";
  name += std::to_string(::getpid());
  const fs::path tmp = parent / name;
  fs::remove_all(tmp, ec);
  if (!fs::create_directory(tmp, ec))
    return Status::Io("cannot create a directory in " + q(parent) + ": " + ec.message());
  Status st = write(tmp);
  if (st.ok()) {
    if (fs::exists(target)) fs::remove(target, ec);  // empty, checked above
    fs::rename(tmp, target, ec);
    if (ec) st = Status::Io("cannot rename the export to " + q(dir) + ": " + ec.message());
  }
  if (!st.ok()) fs::remove_all(tmp, ec);
  return st;
}

}  // namespace granlab::exporter
