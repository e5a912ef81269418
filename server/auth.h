// Credentials and the network policy (docs/architecture.md, Secure by default).
//
// Tokens are random 256-bit values shown once; the store keeps only their
// SHA-256. Every RPC carries `authorization: Bearer <token>` as plain
// metadata (works on plaintext loopback and under TLS alike), and the
// services resolve it to an Identity with a role:
//   user   - their own sweeps and jobs only
//   admin  - everything (also the worker RPCs)
//   worker - the worker RPCs only
// On a loopback address in --auth auto mode a request without any token is
// the built-in admin "local" (on a unix socket only from the server's own
// uid); a request with a token must carry a valid one.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "common/address.h"
#include "common/status.h"

namespace granlab::server {

enum class Role { kUser = 0, kAdmin = 1, kWorker = 2 };
const char* role_name(Role r);                      // "user" | "admin" | "worker"
Result<Role> parse_role(std::string_view name);

struct Identity {
  std::int64_t user_id = 0;
  std::string name;
  Role role = Role::kUser;
  bool is_admin() const { return role == Role::kAdmin; }
};

enum class AuthMode { kAuto = 0, kRequired = 1 };

// A fresh random token (64 hex digits behind a "glt_" prefix, so a leaked
// token is recognisable in a secret scanner).
Result<std::string> generate_token();
// Hex SHA-256 of the token text: what the tokens table stores.
std::string token_sha256(std::string_view token);

// The token inside an `authorization` metadata value ("Bearer <tok>", case-
// insensitive scheme). Empty result when the header is absent; error when it
// is present but malformed.
Result<std::string> bearer_token(std::string_view header_value);

// Whether a gRPC listen address is loopback-only: 127.0.0.0/8, ::1,
// localhost, or a unix socket. Anything else (0.0.0.0, a LAN IP, a host
// name) counts as reaching the network. The one rule, in common/address.h.
using granlab::is_loopback_address;

// The start-up policy: on a non-loopback address TLS and tokens are both
// required. Returns the effective "tokens required" flag, or an error
// explaining what to add. `tls` is whether a certificate and key were given.
// `unix-abstract:` needs --auth required; on `unix:` a tokenless caller is the
// admin only if its uid is the server's (checked per connection, see
// server/unix_listener.h).
Result<bool> check_listen_policy(std::string_view listen, bool tls, AuthMode mode);

}  // namespace granlab::server
