#include "server/http/dashboard.h"

#include <httplib.h>
#include <spdlog/spdlog.h>

#include <charconv>
#include <mutex>
#include <thread>

#include "server/http/api.h"
#include "server/http/context.h"
#include "server/http/pages.h"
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

void send_json_error(httplib::Response& res, const HttpError& e) {
  res.status = e.status;
  Json err = {{"status", e.status}, {"message", e.what()}};
  if (!e.parameter.empty()) err["parameter"] = e.parameter;
  res.set_content(Json{{"error", err}}.dump(), "application/json");
}

void security_headers(httplib::Response& res) {
  // Everything the pages use is served from here; nothing else may run or
  // be fetched, and no other site may frame the dashboard.
  res.set_header("Content-Security-Policy",
                 "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; "
                 "frame-ancestors 'none'; form-action 'self'");
  res.set_header("X-Content-Type-Options", "nosniff");
  res.set_header("Referrer-Policy", "no-referrer");
  res.set_header("Cache-Control", "no-store");
}

// Answers a JSON error under /api/.
void json_error(const httplib::Request&, httplib::Response& res, const HttpError& e) { send_json_error(res, e); }

// Answers an error page; without a token, the login page instead.
void page_error(const httplib::Request& req, httplib::Response& res, const HttpError& e) {
  if (e.status == 401) {
    res.set_redirect("/login?next=" + httplib::detail::encode_query_param(req.path), 303);
    return;
  }
  res.status = e.status;
  res.set_content(error_page(e.status, e.what()), "text/html; charset=utf-8");
}

// h with the security headers; what it throws answered by on_error (anything
// but an HttpError as a 500, logged).
httplib::Server::Handler guarded(Handler h, void (*on_error)(const httplib::Request&, httplib::Response&,
                                                             const HttpError&)) {
  return [h, on_error](const httplib::Request& req, httplib::Response& res) {
    security_headers(res);
    try {
      h(req, res);
    } catch (const HttpError& e) {
      on_error(req, res, e);
    } catch (const std::exception& e) {
      spdlog::error("http {}: {}", log_text(req.path), e.what());
      on_error(req, res, HttpError(500, e.what()));
    }
  };
}

// Unrouted paths: a JSON 404 under /api/, a page elsewhere. Answers that a
// handler already filled in are left alone.
httplib::Server::HandlerResponse unrouted(const httplib::Request& req, httplib::Response& res) {
  if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;
  security_headers(res);
  const std::string msg = res.status == 404 ? "no such page: " + req.path : "HTTP " + std::to_string(res.status);
  if (req.path.starts_with("/api/")) send_json_error(res, HttpError(res.status, msg));
  else res.set_content(error_page(res.status, msg), "text/html; charset=utf-8");
  return httplib::Server::HandlerResponse::Handled;
}

// The HTTP or HTTPS server with the options' threads, timeouts and limits.
Result<std::unique_ptr<httplib::Server>> make_server(const DashboardOptions& opt, bool tls) {
  std::unique_ptr<httplib::Server> srv;
  if (tls) {
    auto ssl = std::make_unique<httplib::SSLServer>(opt.tls_cert_file.c_str(), opt.tls_key_file.c_str());
    if (!ssl->is_valid())
      return Status::FailedPrecondition("--http: cannot load the TLS certificate '" + opt.tls_cert_file +
                                        "' and key '" + opt.tls_key_file + "'");
    srv = std::move(ssl);
  } else {
    srv = std::make_unique<httplib::Server>();
  }
  const int threads = opt.threads;
  srv->new_task_queue = [threads] { return new httplib::ThreadPool(static_cast<size_t>(threads)); };
  srv->set_read_timeout(opt.timeout_s, 0);
  srv->set_write_timeout(opt.timeout_s, 0);
  srv->set_keep_alive_timeout(opt.keep_alive_s);
  srv->set_keep_alive_max_count(100);
  srv->set_payload_max_length(16 * 1024);  // only the login form has a body
  return srv;
}

}  // namespace

struct Dashboard::Impl {
  std::unique_ptr<Context> ctx;
  std::unique_ptr<httplib::Server> srv;
  std::thread thread;
  int port = 0;
  std::once_flag stop_once;
};

Dashboard::Dashboard(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Dashboard::~Dashboard() { stop(); }
int Dashboard::port() const { return impl_->port; }
bool Dashboard::tokens_required() const { return impl_->ctx->tokens_required; }

void Dashboard::stop() {
  std::call_once(impl_->stop_once, [this] {
    impl_->srv->stop();
    if (impl_->thread.joinable()) impl_->thread.join();
  });
}

Result<std::unique_ptr<Dashboard>> Dashboard::start(Store& store, const DashboardOptions& opt) {
  const bool tls = !opt.tls_cert_file.empty() || !opt.tls_key_file.empty();
  auto required = check_listen_policy(opt.listen, tls, opt.auth);
  if (!required.ok())
    return Status::FailedPrecondition("--http: " + required.status().message());
  const auto [host, port] = split_listen(opt.listen);
  if (port < 0) return Status::InvalidArgument("--http = '" + opt.listen + "': must be HOST:PORT (port 0: any free)");
  if (opt.threads < 1 || opt.threads > 1024)
    return Status::InvalidArgument("--http-threads = " + std::to_string(opt.threads) + ": must be in [1, 1024]");

  auto impl = std::make_unique<Impl>();
  impl->ctx = std::make_unique<Context>(store, opt.db_path, *required, tls);
  GL_ASSIGN(impl->srv, make_server(opt, tls));
  httplib::Server& srv = *impl->srv;
  const int threads = opt.threads;

  Context& ctx = *impl->ctx;
  add_api_routes(srv, ctx, [](Handler h) { return guarded(std::move(h), json_error); });
  add_page_routes(srv, ctx, [](Handler h) { return guarded(std::move(h), page_error); });
  srv.set_error_handler(httplib::Server::HandlerWithResponse(unrouted));

  int bound = port;
  if (port == 0) bound = srv.bind_to_any_port(host);
  else if (!srv.bind_to_port(host, port)) bound = -1;
  if (bound <= 0)
    return Status::Io("--http: cannot listen on '" + opt.listen +
                      "' (address in use, or not an address of this machine?)");
  impl->port = bound;
  httplib::Server* s = impl->srv.get();
  impl->thread = std::thread([s] { s->listen_after_bind(); });
  spdlog::info("dashboard on {}://{}:{}/ ({} threads), tokens {}", tls ? "https" : "http", host, bound, threads,
               *required ? "required" : "optional on loopback (none = admin 'local')");
  return std::unique_ptr<Dashboard>(new Dashboard(std::move(impl)));
}

}  // namespace granlab::server::http
