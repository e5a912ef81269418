// What every dashboard handler shares: the store (for tokens and the
// mohr/bulk aggregation), the read-only connections, the auth policy, and the
// error type that handlers throw to answer 4xx/5xx with a JSON message.
#pragma once

#include "server/http/message.h"

#include <cstdint>
#include <stdexcept>
#include <string>

#include "server/auth.h"
#include "server/http/queries.h"
#include "server/activity.h"
#include "server/sqlite.h"
#include "server/store.h"

namespace granlab::server::http {

// An answer other than 200. `parameter` names the query parameter at fault
// (400), so a client can tell which one to fix.
struct HttpError : std::runtime_error {
  HttpError(int status, std::string message, std::string parameter = "")
      : std::runtime_error(message), status(status), parameter(std::move(parameter)) {}
  int status;
  std::string parameter;
};

// The cookie set by POST /login (HttpOnly: page scripts never see it).
inline constexpr const char* kTokenCookie = "granlab_token";

struct Context {
  Store& store;
  // Its own connections, apart from the Store's so that a page load never
  // waits on the Store's pool: opened SQLITE_OPEN_READONLY, so that nothing
  // served over HTTP can write. Every query is one short statement (paged or
  // chunked): no read transaction stays open while a slow client drains a
  // response. More idle connections than HTTP threads would never be used.
  ReaderPool pool;
  bool tokens_required = false;
  bool tls = false;
  std::string reports_dir;  // serve --reports: programme reports, one folder each ("": none)
  const Activity* activity = nullptr;  // the gRPC server's operator view (null: none)

  Context(Store& s, const std::string& db_path, bool required, bool with_tls)
      : store(s), pool(db_path, /*read_only=*/true, 5000, 16), tokens_required(required), tls(with_tls) {}

  // The caller, from `Authorization: Bearer <token>` or the login cookie;
  // on a loopback server in --auth auto mode, none means the admin "local"
  // (the gRPC side's rule, server/auth.h). Throws 401 / 403.
  Identity identify(const Request& req);
  ReaderPool::Borrowed db();
  // The sweep / job if it exists (404) and `who` may see it (403): users
  // their own sweeps' and jobs, admins everything. A job's sweep_id becomes
  // the caller's own sweep holding it.
  Json visible_sweep(const Identity& who, std::int64_t id);
  Json visible_job(const Identity& who, std::int64_t id);
};

// The value of one cookie in a Cookie header, or "".
std::string cookie_value(const std::string& header, std::string_view name);
// Store failures: a busy store is 503 (retry), anything else 500.
[[noreturn]] void throw_status(const Status& s);

template <class T>
T take(Result<T> r) {
  if (!r.ok()) throw_status(r.status());
  return std::move(r).value();
}

}  // namespace granlab::server::http
