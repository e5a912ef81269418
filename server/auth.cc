#include "server/auth.h"

#include <openssl/rand.h>
#include <openssl/sha.h>

#include <algorithm>
#include <cctype>
#include <utility>

namespace granlab::server {
namespace {

std::string hex(const unsigned char* p, size_t n) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  out.reserve(2 * n);
  for (size_t i = 0; i < n; ++i) {
    out += digits[p[i] >> 4];
    out += digits[p[i] & 15];
  }
  return out;
}

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) == std::tolower(static_cast<unsigned char>(y));
         });
}

// Printing and parsing read this one list; the store keeps the names.
constexpr std::pair<Role, const char*> kRoles[] = {
    {Role::kUser, "user"}, {Role::kAdmin, "admin"}, {Role::kWorker, "worker"}};

}  // namespace

const char* role_name(Role r) {
  for (const auto& [role, name] : kRoles)
    if (role == r) return name;
  return "user";
}

Result<Role> parse_role(std::string_view name) {
  for (const auto& [role, n] : kRoles)
    if (name == n) return role;
  return Status::InvalidArgument("role '" + std::string(name) + "': must be user, admin or worker");
}

Result<std::string> generate_token() {
  unsigned char buf[32];
  if (RAND_bytes(buf, sizeof buf) != 1) return Status::Internal("OpenSSL RAND_bytes failed: no entropy for a token");
  return "glt_" + hex(buf, sizeof buf);
}

std::string token_sha256(std::string_view token) {
  unsigned char md[SHA256_DIGEST_LENGTH];
  SHA256(reinterpret_cast<const unsigned char*>(token.data()), token.size(), md);
  return hex(md, sizeof md);
}

Result<std::string> bearer_token(std::string_view v) {
  if (v.empty()) return std::string();
  const auto sp = v.find(' ');
  if (sp == std::string_view::npos || !iequals(v.substr(0, sp), "bearer"))
    return Status::InvalidArgument("authorization metadata must be 'Bearer <token>'");
  std::string_view tok = v.substr(sp + 1);
  while (!tok.empty() && tok.front() == ' ') tok.remove_prefix(1);
  while (!tok.empty() && tok.back() == ' ') tok.remove_suffix(1);
  if (tok.empty()) return Status::InvalidArgument("authorization metadata has an empty token");
  return std::string(tok);
}

Result<bool> check_listen_policy(std::string_view listen, bool tls, AuthMode mode) {
  if (listen.starts_with("unix-abstract:")) {
    // No file permissions guard an abstract name: every local OS user can
    // connect, so a tokenless caller there must not become the admin.
    if (mode != AuthMode::kRequired)
      return Status::FailedPrecondition(
          "refusing --listen '" + std::string(listen) +
          "' with --auth auto: any local user can connect to an abstract socket. Give --auth required (and "
          "tokens from `granlab-server token add NAME`), or listen on unix:PATH");
    return true;
  }
  // The peer uid of a unix socket is only checked on plaintext connections
  // (server/unix_listener.h), so under TLS tokens are needed there too.
  if (listen.starts_with("unix:")) return mode == AuthMode::kRequired || tls;
  if (is_loopback_address(listen)) return mode == AuthMode::kRequired;
  if (!tls)
    return Status::FailedPrecondition(
        "refusing to listen on non-loopback address '" + std::string(listen) +
        "' without TLS: a shared lab server must not be open to the network. Give --tls-cert and --tls-key "
        "(tokens are then required; create them with `granlab-server token add NAME`), or listen on "
        "127.0.0.1");
  return true;  // non-loopback: tokens are always required, whatever --auth says
}

}  // namespace granlab::server
