// Users and tokens: create, identify, list, delete.
#include "server/store_tokens.h"

#include <cctype>

#include "server/sqlite.h"
#include "server/store_internal.h"

namespace granlab::server {

Result<std::string> TokenStore::create_token(const std::string& name, Role role) {
  if (name.empty() || name.size() > 64)
    return Status::InvalidArgument("token name '" + name + "': must be 1 to 64 characters");
  for (char ch : name)
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '.' && ch != '_' && ch != '-' && ch != '@')
      return Status::InvalidArgument("token name '" + name + "': use letters, digits and . _ - @ only");
  GL_ASSIGN(std::string token, generate_token());
  Database::Writer w = db_.write();
  Db& db = w.db();
  GL_ASSIGN(auto txn, Txn::begin(db));
  {
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO users(name) VALUES (?) ON CONFLICT(name) DO NOTHING"));
    GL_TRY(st.bind(1, name).run());
  }
  std::int64_t uid = 0;
  {
    GL_ASSIGN(Stmt st, db.prepare("SELECT id FROM users WHERE name = ?"));
    GL_ASSIGN(bool row, st.bind(1, name).step());
    if (!row) return Status::Internal("user '" + name + "' vanished");
    uid = st.i64(0);
  }
  {
    GL_ASSIGN(Stmt st, db.prepare("INSERT INTO tokens(user_id, role, sha256) VALUES (?, ?, ?)"));
    GL_TRY(st.bind(1, uid).bind(2, role_name(role)).bind(3, token_sha256(token)).run());
  }
  GL_TRY(txn->commit());
  return token;
}

Result<std::optional<Identity>> TokenStore::identify(std::string_view token) {
  GL_ASSIGN(auto rd, db_.read());
  Identity id;
  std::int64_t token_id = 0;
  {
    GL_ASSIGN(Stmt st, rd.db().prepare(
                           "SELECT u.id, u.name, t.role, t.id FROM tokens t JOIN users u ON u.id = t.user_id "
                           "WHERE t.sha256 = ?"));
    GL_ASSIGN(bool row, st.bind(1, token_sha256(token)).step());
    if (!row) return std::optional<Identity>();
    id.user_id = st.i64(0);
    id.name = st.text(1);
    GL_ASSIGN(id.role, parse_role(st.text(2)));
    token_id = st.i64(3);
  }
  // last_used_at helps an admin retire stale tokens; writing it on every RPC
  // would double the write load of a worker's reports, so at most once a
  // minute per token.
  Database::Writer w = db_.write();
  const double now = w.now();
  double& last = token_last_used_[token_id];
  if (now - last >= 60.0) {
    last = now;
    GL_ASSIGN(Stmt up, w.db().prepare("UPDATE tokens SET last_used_at = ? WHERE id = ?"));
    GL_TRY(up.bind(1, iso_time(now)).bind(2, token_id).run());
  }
  return std::optional<Identity>(id);
}

Result<Identity> TokenStore::local_admin() {
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare("SELECT id FROM users WHERE name = 'local'"));
  GL_ASSIGN(bool row, st.step());
  if (!row) return Status::Internal("the built-in user 'local' is missing from the users table");
  return Identity{st.i64(0), "local", Role::kAdmin};
}

Result<int> TokenStore::delete_tokens_of(const std::string& name) {
  Database::Writer w = db_.write();
  GL_ASSIGN(Stmt st, w.db().prepare("DELETE FROM tokens WHERE user_id = (SELECT id FROM users WHERE name = ?)"));
  GL_TRY(st.bind(1, name).run());
  return w.db().changes();
}

Result<std::vector<TokenInfo>> TokenStore::list_tokens() {
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare(
                         "SELECT t.id, u.name, t.role, t.created_at, COALESCE(t.last_used_at, ''), t.sha256 "
                         "FROM tokens t JOIN users u ON u.id = t.user_id ORDER BY t.id"));
  std::vector<TokenInfo> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    TokenInfo t;
    t.id = st.i64(0);
    t.name = st.text(1);
    GL_ASSIGN(t.role, parse_role(st.text(2)));
    t.created_at = st.text(3);
    t.last_used_at = st.text(4);
    t.sha256_prefix = st.text(5).substr(0, 12);
    out.push_back(std::move(t));
  }
  return out;
}
}  // namespace granlab::server
