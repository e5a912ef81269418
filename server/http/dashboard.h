// The lab dashboard: an HTTP server (cpp-httplib) in the granlab-server
// process, serving the JSON API /api/v1/... and the pages /, /sweeps/ID,
// /jobs/ID, /compare over the results store, read-only.
//
// The auth policy is the gRPC side's (server/auth.h check_listen_policy):
// loopback in --auth auto mode is open (no token = the admin "local");
// any other address needs TLS (the same --tls-cert/--tls-key) and a user
// token on every request, as `Authorization: Bearer <token>` or the
// HttpOnly cookie set by the login form at /login.
//
// Load: a fixed pool of handler threads (`threads`) bounds the concurrent
// requests; read and write timeouts and a short keep-alive bound how long
// one slow or idle client can hold a thread. The gRPC services and the
// workers' reports run on their own threads and never wait for HTTP.
#pragma once

#include <memory>
#include <string>

#include "common/status.h"
#include "server/auth.h"
#include "server/store.h"

namespace granlab::server::http {

struct DashboardOptions {
  std::string listen = "127.0.0.1:8080";  // host:port; port 0 picks a free one
  std::string db_path;                    // the store's file, opened again read-only
  std::string tls_cert_file, tls_key_file;
  AuthMode auth = AuthMode::kAuto;
  int threads = 32;       // concurrent requests (each stalled client connection holds one)
  int timeout_s = 5;      // read/write timeout per socket operation
  int keep_alive_s = 2;   // an idle keep-alive connection is closed after this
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
