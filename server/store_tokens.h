// Users and their tokens. A token is stored only as its SHA-256; the text is
// shown once, when it is made.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "common/status.h"
#include "server/auth.h"
#include "server/store_db.h"

namespace granlab::server {

struct TokenInfo {
  std::int64_t id = 0;
  std::string name;
  Role role = Role::kUser;
  std::string created_at, last_used_at;
  std::string sha256_prefix;  // first 12 hex digits of the hash, to tell tokens apart
};

class TokenStore {
 public:
  explicit TokenStore(Database& db) : db_(db) {}

  // Creates the user if needed and a new token for it; returns the token text
  // (shown once, never stored).
  Result<std::string> create_token(const std::string& name, Role role);
  // The identity of a token, or nullopt when it is unknown.
  Result<std::optional<Identity>> identify(std::string_view token);
  // The built-in admin "local" (loopback requests without a token).
  Result<Identity> local_admin();
  Result<int> delete_tokens_of(const std::string& name);
  Result<std::vector<TokenInfo>> list_tokens();

 private:
  Database& db_;
  std::map<std::int64_t, double> token_last_used_;  // token id -> unix s of the last last_used_at write (write lock)
};

}  // namespace granlab::server
