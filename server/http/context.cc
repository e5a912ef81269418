#include "server/http/context.h"

#include <algorithm>

#include "server/store_fault.h"

namespace granlab::server::http {

std::string cookie_value(const std::string& header, std::string_view name) {
  std::string_view h = header;
  while (!h.empty()) {
    const auto semi = h.find(';');
    std::string_view part = h.substr(0, semi);
    while (!part.empty() && part.front() == ' ') part.remove_prefix(1);
    const auto eq = part.find('=');
    if (eq != std::string_view::npos && part.substr(0, eq) == name) return std::string(part.substr(eq + 1));
    if (semi == std::string_view::npos) break;
    h.remove_prefix(semi + 1);
  }
  return "";
}

void throw_status(const Status& s) {
  const ClientError e = client_error(s);
  if (is_store_busy(s)) throw HttpError(503, e.message);
  // The server's own faults in user terms only: the log has the details.
  throw HttpError(500, e.message == s.message() ? s.ToString() : e.message);
}

Identity Context::identify(const Request& req) {
  std::string token;
  if (req.has_header("Authorization")) {
    auto t = bearer_token(req.header("Authorization"));
    if (!t.ok()) throw HttpError(401, t.status().message());
    token = *t;
  } else if (req.has_header("Cookie")) {
    token = cookie_value(req.header("Cookie"), kTokenCookie);
  }
  if (token.empty()) {
    if (tokens_required)
      throw HttpError(401,
                      "this server requires a token: send 'Authorization: Bearer <token>' or log in at /login "
                      "(create one with `granlab-server token add NAME`)");
    return take(store.tokens().local_admin());
  }
  auto id = take(store.tokens().identify(token));
  if (!id) throw HttpError(401, "unknown or revoked token");
  if (id->role == Role::kWorker) throw HttpError(403, "a worker token cannot read the dashboard; use a user token");
  return *id;
}

ReaderPool::Borrowed Context::db() { return take(pool.borrow()); }

Json Context::visible_sweep(const Identity& who, std::int64_t id) {
  auto conn = db();
  auto s = take(get_sweep(conn.db(), id));
  if (!s) throw HttpError(404, "sweep " + std::to_string(id) + " does not exist");
  if (!who.is_admin() && (*s)["owner_id"].get<std::int64_t>() != who.user_id)
    throw HttpError(403, "sweep " + std::to_string(id) + " belongs to another user");
  s->erase("owner_id");
  return *s;
}

Json Context::visible_job(const Identity& who, std::int64_t id) {
  auto conn = db();
  std::int64_t context = 0;
  if (!who.is_admin()) {
    auto sweeps = take(job_sweeps(conn.db(), id));
    auto mine = std::find_if(sweeps.begin(), sweeps.end(), [&](const auto& p) { return p.second == who.user_id; });
    if (mine == sweeps.end()) {
      auto any = take(get_job(conn.db(), id));
      if (!any) throw HttpError(404, "job " + std::to_string(id) + " does not exist");
      throw HttpError(403, "job " + std::to_string(id) + " belongs to another user's sweep");
    }
    context = mine->first;
  }
  auto j = take(get_job(conn.db(), id, context));
  if (!j) throw HttpError(404, "job " + std::to_string(id) + " does not exist");
  return *j;
}

}  // namespace granlab::server::http
