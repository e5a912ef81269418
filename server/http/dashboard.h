// The lab dashboard: an HTTP server (http_server.h, Boost.Beast) in the
// granlab-server process, serving the JSON API /api/v1/... and the pages /,
// /sweeps/ID, /jobs/ID, /compare over the results store, read-only.
//
// Who may ask without a token: only a caller the server can place. That is
// loopback in --auth auto mode, and only when gRPC also treats loopback as
// local (it listens on a loopback TCP address in auto mode). With gRPC on a
// unix socket (whose peer uid it checks) or off loopback, the dashboard
// needs tokens too. Without tokens only Host 127.0.0.1, localhost or [::1]
// with the dashboard's port is served (421 otherwise), so a page on another
// site cannot read the lab's data through DNS rebinding. Any other address
// needs TLS (the same --tls-cert/--tls-key) and a user token on every
// request, as `Authorization: Bearer <token>` or the HttpOnly cookie set
// by the login form at /login.
//
// Load: HttpLimits bound each client's headers, body, time and connections;
// the gRPC services and the workers' reports run on their own threads and
// never wait for HTTP.
#pragma once

#include <memory>
#include <string>

#include "common/status.h"
#include "server/activity.h"
#include "server/auth.h"
#include "server/http/http_server.h"
#include "server/store.h"

namespace granlab::server::http {

struct DashboardOptions {
  std::string listen = "127.0.0.1:8080";  // host:port; port 0 picks a free one
  std::string db_path;                    // the store's file, opened again read-only
  std::string tls_cert_file, tls_key_file;
  AuthMode auth = AuthMode::kAuto;
  // Whether gRPC serves tokenless loopback callers as the local admin
  // (serve on a loopback TCP address in auto mode); if not, neither does
  // the dashboard.
  bool loopback_is_local = true;
  // Programme reports (granlab-programme --out DIR/NAME) served at /reports;
  // empty: none.
  std::string reports_dir;
  // The gRPC server's view of its workers and store (/server, admins);
  // null: no gRPC server in this process, the page says so.
  const Activity* activity = nullptr;
  HttpLimits limits;
};

class Dashboard {
 public:
  // Refuses (FailedPrecondition) a non-loopback address without TLS, like
  // the gRPC listener; binds before returning, so port() is final.
  static Result<std::unique_ptr<Dashboard>> start(Store& store, const DashboardOptions& opt);
  ~Dashboard();
  int port() const;
  bool tokens_required() const;
  void stop();

  struct Impl;

 private:
  explicit Dashboard(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace granlab::server::http
