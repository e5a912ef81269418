#include "server/http/reports.h"

#include <sys/stat.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "server/http/pages.h"

namespace granlab::server::http {
namespace {

namespace fs = std::filesystem;

constexpr std::uintmax_t kMaxReportBytes = 64u << 20;  // a W50 report is ~3.4 MB
const char* const kNamePattern = "[A-Za-z0-9_-][A-Za-z0-9._-]{0,99}";

void admins_only(Context& ctx, const Request& req) {
  const Identity who = ctx.identify(req);
  if (!who.is_admin())
    throw HttpError(403, "reports read every sweep they were built from, whoever owns them: admins only");
}

fs::path reports_root(const Context& ctx) {
  if (ctx.reports_dir.empty())
    throw HttpError(404, "this server serves no reports (start it with --reports DIR)");
  return ctx.reports_dir;
}

// DIR/NAME/report.html if it is a regular file inside DIR (a link out of
// the folder is not followed), else nullopt.
std::optional<fs::path> report_file(const fs::path& root, const std::string& name) {
  std::error_code ec;
  const fs::path f = root / name / "report.html";
  const fs::path real = fs::canonical(f, ec);
  if (ec || !fs::is_regular_file(real, ec)) return std::nullopt;
  const fs::path base = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  const auto rel = real.lexically_relative(base);
  if (rel.empty() || *rel.begin() == "..") return std::nullopt;
  return real;
}

std::string modified(const fs::path& f) {
  struct stat st {};
  if (stat(f.c_str(), &st) != 0) return "";
  const std::time_t tt = st.st_mtime;
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M UTC", std::gmtime(&tt));
  return buf;
}

void list_reports(Context& ctx, const Request& req, Response& res) {
  admins_only(ctx, req);
  const fs::path root = reports_root(ctx);
  const std::regex name_re(kNamePattern);
  std::vector<std::pair<std::string, fs::path>> found;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(root, ec)) {
    const std::string name = e.path().filename().string();
    if (!std::regex_match(name, name_re)) continue;
    if (auto f = report_file(root, name)) found.emplace_back(name, *f);
  }
  if (ec) throw HttpError(500, "cannot read the reports folder (the server's log has the details)");
  std::sort(found.begin(), found.end());
  std::string rows;
  for (const auto& [name, f] : found)
    rows += "<tr><td><a href=\"/reports/" + html_escape(name) + "/\">" + html_escape(name) + "</a></td><td>" +
            html_escape(modified(f)) + "</td></tr>";
  const std::string body =
      "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>reports · granlab</title>"
      "<link rel=\"stylesheet\" href=\"/static/dashboard.css\"></head><body><header><a class=\"brand\" "
      "href=\"/\">granlab</a><nav><a href=\"/\">sweeps</a> <a href=\"/reports\">reports</a></nav></header><main>"
      "<h1>Programme reports</h1>" +
      (found.empty() ? std::string("<p>No report yet: <code>granlab-programme run FILE --out ") +
                           html_escape(ctx.reports_dir) + "/NAME</code> writes one.</p>"
                     : "<table><tr><th>report</th><th>built</th></tr>" + rows + "</table>") +
      "</main></body></html>\n";
  res.set_content(body, "text/html; charset=utf-8");
}

void serve_report(Context& ctx, const Request& req, Response& res) {
  admins_only(ctx, req);
  const std::string& name = req.matches[1];
  const auto f = report_file(reports_root(ctx), name);
  if (!f) throw HttpError(404, "no report '" + name + "' (a folder of the reports directory with report.html)");
  std::error_code ec;
  const auto size = fs::file_size(*f, ec);
  if (ec || size > kMaxReportBytes)
    throw HttpError(500, "report '" + name + "' is larger than the 64 MiB the dashboard serves");
  std::ifstream in(*f, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  res.set_content(ss.str(), "text/html; charset=utf-8");
  // The report is data, not the dashboard's code: an opaque origin, no
  // script, nothing fetched; only its inline styles and data: images.
  res.set_header("Content-Security-Policy",
                 "sandbox; default-src 'none'; img-src data:; style-src 'unsafe-inline'; frame-ancestors 'none'");
}

}  // namespace

void add_report_routes(Router& srv, Context& ctx) {
  srv.get("/reports", [&ctx](const Request& req, Response& res) { list_reports(ctx, req, res); });
  srv.get(std::string("/reports/(") + kNamePattern + ")/?",
          [&ctx](const Request& req, Response& res) { serve_report(ctx, req, res); });
}

}  // namespace granlab::server::http
