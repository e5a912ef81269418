// The dashboard's HTTP/1.1 transport (Boost.Beast over Asio, TLS by
// OpenSSL), with every resource a client can take bounded:
//
// - a request's header block and body by size and the header count, whatever
//   the transfer encoding (the parser stops at the limit: 431 / 413);
// - the time from a connection's start, or the end of its previous answer,
//   to a whole request (a client that trickles its headers is cut at the
//   deadline, and it never holds a thread: reads are asynchronous);
// - the open connections, in total and per client address: beyond them a
//   connection is answered 503 at once (plain HTTP) or closed (TLS), so the
//   process's descriptors stay with gRPC and the store.
//
// The handler runs on one of `threads` threads and may block (store reads).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include "common/status.h"
#include "server/http/message.h"

namespace granlab::server::http {

struct HttpLimits {
  std::size_t max_header_bytes = 16 * 1024;  // the request line and every header
  int max_headers = 100;
  std::size_t max_body_bytes = 16 * 1024;    // only the login form has a body
  int request_deadline_s = 10;               // to read one whole request (TLS handshake included)
  int write_timeout_s = 10;                  // per piece of an answer written
  int max_connections = 256;                 // open at once, all clients
  int max_connections_per_client = 32;       // open at once from one address
  int max_requests_per_connection = 100;
  int threads = 8;                           // requests handled at once
};

struct TlsFiles {
  std::string cert_file, key_file;  // PEM; both empty: plain HTTP
  bool enabled() const { return !cert_file.empty() || !key_file.empty(); }
};

// Answers one request; it must not throw (the dashboard's routes catch).
using RequestHandler = std::function<void(Request&, Response&)>;

class HttpServer {
 public:
  // Binds host:port (port 0: any free one) before returning.
  static Result<std::unique_ptr<HttpServer>> start(const std::string& host, int port, const TlsFiles& tls,
                                                   const HttpLimits& limits, RequestHandler handler);
  ~HttpServer();
  int port() const;
  void stop();

  struct Impl;

 private:
  explicit HttpServer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Raises the soft limit on open descriptors to the hard one, so clients
// that fill the HTTP cap leave room for gRPC and SQLite. Returns the new
// soft limit (the old one if it cannot be raised).
long raise_descriptor_limit();

}  // namespace granlab::server::http
