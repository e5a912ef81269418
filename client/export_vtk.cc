// VTK XML PolyData (.vtp) and ParaView data collections (.pvd), ASCII:
// the format YADE, LIGGGHTS and MercuryDPM write for ParaView.
#include <cstdio>
#include <fstream>
#include <sstream>

#include "client/export_detail.h"
#include "client/export_files.h"

namespace granlab::exporter {

namespace fs = std::filesystem;
using detail::g9;
using detail::write_file;

namespace {

// One DataArray element; `values` prints the tuples, space separated.
template <class F>
void data_array(std::ostream& o, const char* type, const char* name, int components, std::size_t tuples, F&& value) {
  o << "    <DataArray type=\"" << type << "\"";
  if (name[0]) o << " Name=\"" << name << "\"";
  if (components > 1) o << " NumberOfComponents=\"" << components << "\"";
  o << " format=\"ascii\">\n";
  for (std::size_t t = 0; t < tuples; ++t) {
    value(o, t);
    o << (t + 1 == tuples || t % 8 == 7 ? "\n" : " ");
  }
  o << "    </DataArray>\n";
}

void field_data(std::ostream& o, const Frame& f) {
  const SnapshotRecord& s = *f.snap;
  o << "  <FieldData>\n";
  auto one = [&](const char* type, const char* name, const std::string& v) {
    o << "    <DataArray type=\"" << type << "\" Name=\"" << name << "\" NumberOfTuples=\"1\" format=\"ascii\">" << v
      << "</DataArray>\n";
  };
  one("Int64", "state", std::to_string(s.index));
  one("Int64", "cycle", std::to_string(s.cycle));
  one("Float64", "eps_yy", g9(f.eps_yy));
  one("Float64", "sigma_yy_mpa", g9(f.sigma_yy_mpa));
  one("Float64", "width_m", g9(s.width));
  o << "  </FieldData>\n";
}

std::string grains_vtp(const Frame& f) {
  const SnapshotRecord& s = *f.snap;
  const std::size_t n = s.x.size();
  std::ostringstream o;
  o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
       "header_type=\"UInt64\">\n <PolyData>\n";
  field_data(o, f);
  o << "  <Piece NumberOfPoints=\"" << n << "\" NumberOfVerts=\"" << n
    << "\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";
  o << "   <PointData Scalars=\"radius\" Vectors=\"velocity\">\n";
  data_array(o, "Float64", "radius", 1, n, [&](std::ostream& w, std::size_t i) { w << g9(s.r[i]); });
  data_array(o, "Int64", "body", 1, n, [&](std::ostream& w, std::size_t i) { w << detail::body_of(s, i); });
  data_array(o, "Int32", "group", 1, n, [&](std::ostream& w, std::size_t i) { w << int(s.group[i]); });
  data_array(o, "Float64", "velocity", 3, n,
             [&](std::ostream& w, std::size_t i) { w << g9(s.vx[i]) << ' ' << g9(s.vy[i]) << " 0"; });
  data_array(o, "Float64", "spin", 1, n, [&](std::ostream& w, std::size_t i) { w << g9(s.spin[i]); });
  data_array(o, "Int32", "coordination", 1, n,
             [&](std::ostream& w, std::size_t i) { w << detail::coordination_of(s, i); });
  data_array(o, "Int32", "rattler", 1, n, [&](std::ostream& w, std::size_t i) { w << detail::rattler_of(s, i); });
  o << "   </PointData>\n   <Points>\n";
  data_array(o, "Float64", "", 3, n, [&](std::ostream& w, std::size_t i) { w << g9(s.x[i]) << ' ' << g9(s.y[i]) << " 0"; });
  o << "   </Points>\n   <Verts>\n";
  data_array(o, "Int64", "connectivity", 1, n, [](std::ostream& w, std::size_t i) { w << i; });
  data_array(o, "Int64", "offsets", 1, n, [](std::ostream& w, std::size_t i) { w << i + 1; });
  o << "   </Verts>\n  </Piece>\n </PolyData>\n</VTKFile>\n";
  return o.str();
}

std::string contacts_vtp(const Frame& f) {
  const SnapshotRecord& s = *f.snap;
  const std::size_t m = s.ci.size();
  std::vector<detail::ContactGeometry> geo(m);
  for (std::size_t k = 0; k < m; ++k) geo[k] = detail::contact_geometry(s, k);
  std::ostringstream o;
  o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
       "header_type=\"UInt64\">\n <PolyData>\n";
  field_data(o, f);
  o << "  <Piece NumberOfPoints=\"" << 2 * m << "\" NumberOfVerts=\"0\" NumberOfLines=\"" << m
    << "\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";
  o << "   <CellData Scalars=\"fn\" Vectors=\"normal\">\n";
  data_array(o, "Float64", "fn", 1, m, [&](std::ostream& w, std::size_t k) { w << g9(s.fn[k]); });
  data_array(o, "Float64", "ft", 1, m, [&](std::ostream& w, std::size_t k) { w << g9(s.ft[k]); });
  data_array(o, "Float64", "normal", 3, m,
             [&](std::ostream& w, std::size_t k) { w << g9(geo[k].nx) << ' ' << g9(geo[k].ny) << " 0"; });
  data_array(o, "Float64", "branch", 3, m,
             [&](std::ostream& w, std::size_t k) { w << g9(geo[k].bx) << ' ' << g9(geo[k].by) << " 0"; });
  data_array(o, "Float64", "overlap", 1, m, [&](std::ostream& w, std::size_t k) { w << g9(s.overlap[k]); });
  data_array(o, "Int32", "sliding", 1, m, [&](std::ostream& w, std::size_t k) { w << int(s.sliding[k]); });
  data_array(o, "Int32", "kind", 1, m, [&](std::ostream& w, std::size_t k) { w << geo[k].kind; });
  data_array(o, "Int64", "i", 1, m, [&](std::ostream& w, std::size_t k) { w << s.ci[k]; });
  data_array(o, "Int64", "j", 1, m, [&](std::ostream& w, std::size_t k) { w << s.cj[k]; });
  o << "   </CellData>\n   <Points>\n";
  data_array(o, "Float64", "", 3, 2 * m, [&](std::ostream& w, std::size_t p) {
    const std::size_t k = p / 2;
    const std::size_t i = static_cast<std::size_t>(s.ci[k]), j = static_cast<std::size_t>(s.cj[k]);
    if (p % 2 == 0) w << g9(s.x[i]) << ' ' << g9(s.y[i]) << " 0";
    else w << g9(geo[k].xj) << ' ' << g9(s.y[j]) << " 0";
  });
  o << "   </Points>\n   <Lines>\n";
  data_array(o, "Int64", "connectivity", 1, 2 * m, [](std::ostream& w, std::size_t p) { w << p; });
  data_array(o, "Int64", "offsets", 1, m, [](std::ostream& w, std::size_t k) { w << 2 * (k + 1); });
  o << "   </Lines>\n  </Piece>\n </PolyData>\n</VTKFile>\n";
  return o.str();
}

std::string frame_name(const char* what, std::int64_t index) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_%06lld.vtp", what, static_cast<long long>(index));
  return buf;
}

}  // namespace

Status write_vtk(const std::vector<Frame>& frames, const fs::path& dir, std::vector<std::string>& files) {
  std::ostringstream pvd_g, pvd_c;
  for (auto* p : {&pvd_g, &pvd_c})
    *p << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
          " <Collection>\n";
  for (const Frame& f : frames) {
    GL_TRY(check_exportable(*f.snap));
    const std::int64_t idx = f.snap->index;
    const std::string g = frame_name("grains", idx), c = frame_name("contacts", idx);
    GL_TRY(write_file(dir / g, grains_vtp(f), files));
    GL_TRY(write_file(dir / c, contacts_vtp(f), files));
    pvd_g << "  <DataSet timestep=\"" << idx << "\" part=\"0\" file=\"" << g << "\"/>\n";
    pvd_c << "  <DataSet timestep=\"" << idx << "\" part=\"0\" file=\"" << c << "\"/>\n";
  }
  for (auto* p : {&pvd_g, &pvd_c}) *p << " </Collection>\n</VTKFile>\n";
  GL_TRY(write_file(dir / "grains.pvd", pvd_g.str(), files));
  GL_TRY(write_file(dir / "contacts.pvd", pvd_c.str(), files));
  return Status::Ok();
}

}  // namespace granlab::exporter
