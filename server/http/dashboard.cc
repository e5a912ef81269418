#include "server/http/dashboard.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <charconv>

#include "server/http/api.h"
#include "server/http/context.h"
#include "server/http/pages.h"
#include "server/http/reports.h"
#include "server/http/router.h"
#include "server/log_text.h"

namespace granlab::server::http {
namespace {

// "host:port", "[v6]:port" -> host, port (-1 if malformed).
std::pair<std::string, int> split_listen(const std::string& listen) {
  std::string host, port;
  if (listen.starts_with("[")) {
    const auto close = listen.find("]:");
    if (close == std::string::npos) return {"", -1};
    host = listen.substr(1, close - 1);
    port = listen.substr(close + 2);
  } else {
    const auto colon = listen.rfind(':');
    if (colon == std::string::npos) return {"", -1};
    host = listen.substr(0, colon);
    port = listen.substr(colon + 1);
  }
  int p = -1;
  auto r = std::from_chars(port.data(), port.data() + port.size(), p);
  if (host.empty() || r.ec != std::errc() || r.ptr != port.data() + port.size() || p < 0 || p > 65535) return {"", -1};
  return {host, p};
}

void send_json_error(Response& res, const HttpError& e) {
  res.status = e.status;
  Json err = {{"status", e.status}, {"message", e.what()}};
  if (!e.parameter.empty()) err["parameter"] = e.parameter;
  res.set_content(Json{{"error", err}}.dump(), "application/json");
}

void security_headers(Response& res) {
  // Everything the pages use is served from here; nothing else may run or
  // be fetched, and no other site may frame the dashboard.
  res.set_header("Content-Security-Policy",
                 "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; "
                 "frame-ancestors 'none'; form-action 'self'");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Referrer-Policy", "no-referrer");
  res.set_header("Cache-Control", "no-store");
}

// An error page; without a token, the login page instead.
void page_error(const Request& req, Response& res, const HttpError& e) {
  if (e.status == 401) {
    res.redirect("/login?next=" + percent_encode(req.path), 303);
    return;
  }
  res.status = e.status;
  res.set_content(error_page(e.status, e.what()), "text/html; charset=utf-8");
}

// Whether a Host header names this machine's loopback at the dashboard's port.
bool loopback_host(std::string host, int port) {
  std::transform(host.begin(), host.end(), host.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* name : {"127.0.0.1", "localhost", "[::1]"}) {
    if (host == std::string(name) + ":" + std::to_string(port)) return true;
    if (port == 80 && host == name) return true;
  }
  return false;
}

// One request, from its raw target to the answer: path and query decoded,
// the Host checked where no token is needed, the route found and run. What
// a handler throws becomes a JSON error under /api/, a page elsewhere;
// anything but an HttpError is a 500 that keeps its details in the log.
void dispatch(Context& ctx, const Router& router, int port, Request& req, Response& res) {
  security_headers(res);
  const auto q = req.target.find('?');
  const std::string raw_path = req.target.substr(0, q);
  req.query = q == std::string::npos ? "" : req.target.substr(q + 1);
  const bool api = raw_path.starts_with("/api/");
  try {
    auto path = percent_decode(raw_path, false);
    if (!path || !raw_path.starts_with("/")) throw HttpError(400, "the path is not percent-encoded UTF-8 from '/'");
    req.path = *path;
    if (!ctx.tokens_required && !loopback_host(req.header("Host"), port))
      throw HttpError(421, "this dashboard answers only to Host 127.0.0.1, localhost or [::1] with port " +
                               std::to_string(port) + " (it serves without tokens)");
    int status = 404;
    const Handler* h = router.find(req, &status);
    if (!h)
      throw HttpError(status, status == 405 ? req.method + " is not allowed on " + req.path
                                            : "no such page: " + req.path);
    if (auto bad = parse_form(req.query, req.params))
      throw HttpError(400, "query parameter '" + bad->what + "' is not percent-encoded UTF-8", bad->what);
    (*h)(req, res);
  } catch (const HttpError& e) {
    if (api) send_json_error(res, e);
    else page_error(req, res, e);
  } catch (const std::exception& e) {
    spdlog::error("http {}: {}", log_text(req.path), e.what());
    const HttpError internal(500, "internal error (the server's log has the details)");
    if (api) send_json_error(res, internal);
    else page_error(req, res, internal);
  }
}

}  // namespace

struct Dashboard::Impl {
  std::unique_ptr<Context> ctx;
  Router router;
  std::unique_ptr<HttpServer> srv;  // after ctx and router: stopped and gone first
};

Dashboard::Dashboard(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Dashboard::~Dashboard() { stop(); }
int Dashboard::port() const { return impl_->srv->port(); }
bool Dashboard::tokens_required() const { return impl_->ctx->tokens_required; }
void Dashboard::stop() { impl_->srv->stop(); }

Result<std::unique_ptr<Dashboard>> Dashboard::start(Store& store, const DashboardOptions& opt) {
  const bool tls = !opt.tls_cert_file.empty() || !opt.tls_key_file.empty();
  auto required = check_listen_policy(opt.listen, tls, opt.auth);
  if (!required.ok())
    return Status::FailedPrecondition("--http: " + required.status().message());
  const auto [host, port] = split_listen(opt.listen);
  if (port < 0) return Status::InvalidArgument("--http = '" + opt.listen + "': must be HOST:PORT (port 0: any free)");
  const HttpLimits& lim = opt.limits;
  if (lim.threads < 1 || lim.threads > 1024)
    return Status::InvalidArgument("--http-threads = " + std::to_string(lim.threads) + ": must be in [1, 1024]");
  if (lim.max_connections < 1 || lim.max_connections_per_client < 1)
    return Status::InvalidArgument("--http-max-connections and --http-max-per-client must be at least 1");
  bool tokens = *required;
  if (!tokens && !opt.loopback_is_local) {
    tokens = true;
    spdlog::info("dashboard: tokens required (gRPC does not serve tokenless loopback callers, so the dashboard "
                 "cannot tell who asks either)");
  }

  auto impl = std::make_unique<Impl>();
  impl->ctx = std::make_unique<Context>(store, opt.db_path, tokens, tls);
  Context& ctx = *impl->ctx;
  ctx.reports_dir = opt.reports_dir;
  ctx.activity = opt.activity;
  auto same = [](Handler h) { return h; };
  add_api_routes(impl->router, ctx, same);
  add_page_routes(impl->router, ctx, same);
  add_report_routes(impl->router, ctx);

  // The bound port is known only after the bind; the Host check reads it then.
  auto bound = std::make_shared<std::atomic<int>>(port);
  const Router* router = &impl->router;
  TlsFiles files{opt.tls_cert_file, opt.tls_key_file};
  auto srv = HttpServer::start(host, port, files, lim, [&ctx, router, bound](Request& req, Response& res) {
    dispatch(ctx, *router, *bound, req, res);
  });
  if (!srv.ok()) return srv.status();
  impl->srv = std::move(*srv);
  *bound = impl->srv->port();
  spdlog::info("dashboard on {}://{}:{}/ ({} threads; at most {} connections, {} per client), tokens {}",
               tls ? "https" : "http", host, *bound, lim.threads, lim.max_connections, lim.max_connections_per_client,
               tokens ? "required" : "optional on loopback (none = admin 'local')");
  return std::unique_ptr<Dashboard>(new Dashboard(std::move(impl)));
}

}  // namespace granlab::server::http
