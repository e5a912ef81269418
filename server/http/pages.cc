#include "server/http/pages.h"

#include <charconv>
#include <cstdio>
#include <regex>
#include <vector>

#include "server/http/assets.h"
#include "server/http/params.h"

namespace granlab::server::http {
namespace {

std::int64_t page_id(const Request& req, const char* what) {
  const std::string& s = req.matches[1];
  std::int64_t v = 0;
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || v <= 0) throw HttpError(404, std::string(what) + " " + s + " does not exist");
  return v;
}

// The shell every page shares; `data` becomes data-* attributes of <body>,
// read by the page's script (common.js pageData()).
std::string shell(const std::string& title, const std::string& script,
                  const std::vector<std::pair<std::string, std::string>>& data, const std::string& user) {
  std::string attrs;
  for (const auto& [k, v] : data) attrs += " data-" + k + "=\"" + html_escape(v) + "\"";
  return "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
         "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
         "<title>" + html_escape(title) + " · granlab</title>"
         "<link rel=\"stylesheet\" href=\"/static/dashboard.css\"></head>\n<body" + attrs + ">"
         "<header><a class=\"brand\" href=\"/\">granlab</a><nav><a href=\"/\">sweeps</a></nav>"
         "<span class=\"who\">" + html_escape(user) +
         "</span><form method=\"post\" action=\"/logout\"><button>log out</button></form></header>\n"
         "<main id=\"main\"><h1>" + html_escape(title) + "</h1><p class=\"loading\">loading…</p></main>\n"
         "<script src=\"/static/chart.min.js\"></script><script src=\"/static/common.js\"></script>"
         "<script src=\"/static/" + script + "\"></script>\n</body></html>\n";
}

std::string login_page(const std::string& next, const std::string& message) {
  return "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>log in · granlab</title>"
         "<link rel=\"stylesheet\" href=\"/static/dashboard.css\"></head><body><main class=\"login\">"
         "<h1>granlab dashboard</h1>" +
         (message.empty() ? "" : "<p class=\"error\">" + html_escape(message) + "</p>") +
         "<form method=\"post\" action=\"/login\"><label>token <input type=\"password\" name=\"token\" "
         "autocomplete=\"current-password\" size=\"70\" autofocus></label>"
         "<input type=\"hidden\" name=\"next\" value=\"" + html_escape(next) + "\">"
         "<button>log in</button></form><p class=\"hint\">A user token from <code>granlab-server token add "
         "NAME</code>. It is kept in an HttpOnly cookie for this site only.</p></main></body></html>\n";
}

// Only one of the dashboard's own pages may follow a login: no other host,
// scheme, control character or backslash (which browsers may read as a
// slash), so the form is never an open redirect.
std::string safe_next(const std::string& next) {
  static const std::regex own(R"(/((sweeps|jobs)/[0-9]{1,18}|compare(\?jobs=[0-9,]{1,200})?|server)?)");
  return std::regex_match(next, own) ? next : "/";
}

// A form post must come from the dashboard's own pages: a browser names the
// page's origin (Origin) or says it is cross-site (Sec-Fetch-Site), so a
// login or logout forced by another site is refused. Clients that send
// neither (curl, scripts) are not browsers and carry no one else's cookie.
void check_same_origin(const Context& ctx, const Request& req) {
  const std::string site = req.header("Sec-Fetch-Site");
  if (!site.empty() && site != "same-origin" && site != "none")
    throw HttpError(403, "a form posted from another site (Sec-Fetch-Site: " + site.substr(0, 32) + ") is refused");
  if (req.has_header("Origin")) {
    const std::string want = std::string(ctx.tls ? "https://" : "http://") + req.header("Host");
    if (req.header("Origin") != want)
      throw HttpError(403, "a form posted from another origin (" + req.header("Origin").substr(0, 64) +
                               ") is refused");
  }
}

// The decoded fields of an application/x-www-form-urlencoded body.
Fields form_fields(const Request& req) {
  Fields f;
  const std::string type = req.header("Content-Type");
  if (!type.empty() && !type.starts_with("application/x-www-form-urlencoded"))
    throw HttpError(415, "a form must be sent as application/x-www-form-urlencoded");
  if (auto bad = parse_form(req.body, f)) throw HttpError(400, "form field '" + bad->what + "' is not valid UTF-8");
  return f;
}

std::string field(const Fields& f, const char* name) {
  auto it = f.find(name);
  return it == f.end() ? "" : it->second;
}

}  // namespace

std::string html_escape(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string error_page(int status, const std::string& message) {
  return "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + std::to_string(status) +
         " · granlab</title><link rel=\"stylesheet\" href=\"/static/dashboard.css\"></head><body>"
         "<header><a class=\"brand\" href=\"/\">granlab</a></header><main><h1>" + std::to_string(status) +
         "</h1><p class=\"error\">" + html_escape(message) + "</p><p><a href=\"/\">all sweeps</a></p></main>"
         "</body></html>\n";
}

namespace {

void html(Response& res, const std::string& body) { res.set_content(body, "text/html; charset=utf-8"); }

// The job ids of /compare?jobs=a,b,...: 2 to 8 positive integers.
std::vector<std::int64_t> compare_ids(const std::string& list) {
  std::vector<std::int64_t> ids;
  std::string_view rest = list;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    const std::string_view part = rest.substr(0, comma);
    std::int64_t v = 0;
    auto r = std::from_chars(part.data(), part.data() + part.size(), v);
    if (r.ec != std::errc() || r.ptr != part.data() + part.size() || v <= 0)
      throw HttpError(400, "jobs = '" + list.substr(0, 64) + "': a comma-separated list of job ids", "jobs");
    ids.push_back(v);
    if (comma == std::string_view::npos) break;
    rest.remove_prefix(comma + 1);
  }
  if (ids.size() < 2 || ids.size() > 8) throw HttpError(400, "jobs: give 2 to 8 job ids, e.g. /compare?jobs=3,7", "jobs");
  return ids;
}

// POST /login: a user's token becomes the session cookie. The token comes
// from the form body only: a URL's query is logged and kept in history.
void log_in(Context& ctx, const Request& req, Response& res) {
  check_same_origin(ctx, req);
  if (req.has_param("token"))
    throw HttpError(400, "token: send it in the form body, never in the URL (URLs are logged and kept in history)",
                    "token");
  const Fields form = form_fields(req);
  const std::string token = field(form, "token");
  const std::string next = safe_next(field(form, "next"));
  auto id = token.empty() ? std::optional<Identity>() : take(ctx.store.tokens().identify(token));
  if (!id || id->role == Role::kWorker) {
    res.status = 401;
    html(res, login_page(next, id ? "a worker token cannot read the dashboard" : "unknown or revoked token"));
    return;
  }
  // HttpOnly: no page script can read it; SameSite=Strict: no other site
  // can make the browser send it; Secure under TLS.
  res.set_header("Set-Cookie", std::string(kTokenCookie) + "=" + token +
                                   "; Path=/; HttpOnly; SameSite=Strict; Max-Age=2592000" +
                                   (ctx.tls ? "; Secure" : ""));
  res.redirect(next, 303);
}

// Static files need no token: they are the same for everyone and hold no data.
void serve_static(const Request& req, Response& res) {
  const Asset* a = find_asset(req.matches[1]);
  if (!a) {
    res.status = 404;
    return;
  }
  // Revalidated on every load (no-cache) against a hash of the content:
  // after an upgrade of the server no browser runs yesterday's script,
  // and an unchanged file costs a 304, not its bytes.
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (unsigned char c : a->data) h = (h ^ c) * 1099511628211ull;
  char etag[24];
  std::snprintf(etag, sizeof etag, "\"%016llx\"", static_cast<unsigned long long>(h));
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Cache-Control", "no-cache");
  res.set_header("ETag", etag);
  if (req.header("If-None-Match") == etag) {
    res.status = 304;
    return;
  }
  res.set_content(std::string(a->data.data(), a->data.size()), std::string(a->mime));
}

}  // namespace

void add_page_routes(Router& srv, Context& ctx, const Wrap& wrap) {
  srv.get("/", wrap([&ctx](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    html(res, shell("sweeps", "sweeps.js", {{"page", "sweeps"}}, who.name));
  }));
  srv.get("/server", wrap([&ctx](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    if (!who.is_admin()) throw HttpError(403, "the server's load concerns every user's jobs: admins only");
    html(res, shell("server load", "server.js", {{"page", "server"}}, who.name));
  }));
  srv.get(R"(/sweeps/(\d+))", wrap([&ctx](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    const std::int64_t id = page_id(req, "sweep");
    ctx.visible_sweep(who, id);
    html(res, shell("sweep " + std::to_string(id), "sweep.js", {{"page", "sweep"}, {"id", std::to_string(id)}},
                    who.name));
  }));
  srv.get(R"(/jobs/(\d+))", wrap([&ctx](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    const std::int64_t id = page_id(req, "job");
    ctx.visible_job(who, id);
    html(res, shell("job " + std::to_string(id), "job.js", {{"page", "job"}, {"id", std::to_string(id)}}, who.name));
  }));
  srv.get("/compare", wrap([&ctx](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    Params p(req, {"jobs"});
    const std::vector<std::int64_t> ids = compare_ids(p.text("jobs").value_or(""));
    std::string joined;
    for (auto id : ids) {
      ctx.visible_job(who, id);
      if (!joined.empty()) joined += ',';
      joined += std::to_string(id);
    }
    html(res, shell("compare jobs " + joined, "compare.js", {{"page", "compare"}, {"jobs", joined}}, who.name));
  }));
  srv.get("/login", wrap([](const Request& req, Response& res) {
    html(res, login_page(safe_next(req.param("next")), ""));
  }));
  srv.post("/login", wrap([&ctx](const Request& req, Response& res) { log_in(ctx, req, res); }));
  srv.post("/logout", wrap([&ctx](const Request& req, Response& res) {
    check_same_origin(ctx, req);
    res.set_header("Set-Cookie", std::string(kTokenCookie) + "=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0" +
                                     (ctx.tls ? "; Secure" : ""));
    res.redirect("/login", 303);
  }));
  srv.get(R"(/static/([A-Za-z0-9._-]+))", serve_static);
}

}  // namespace granlab::server::http
