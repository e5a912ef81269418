// Where the CLI connects and with which credentials. Each setting is taken
// from the first of: command-line flag, environment, config file, default.
//   server   --server    GRANLAB_SERVER   "server"   127.0.0.1:50551
//   token    --token     GRANLAB_TOKEN    "token"    (none: the loopback "local" user)
//   ca_cert  --ca-cert                    "ca_cert"  (system roots)
//   tls      --tls                        "tls"      off (on when a CA cert is given)
// The config file is $XDG_CONFIG_HOME/granlab/config.json, else
// ~/.config/granlab/config.json; a missing file is fine, a malformed one is
// a usage error naming the file. A token is never sent in clear text to a
// server off this machine unless --insecure says so (a usage error otherwise).
#pragma once

#include <functional>
#include <string>

namespace granlab::cli {

inline constexpr const char* kDefaultServer = "127.0.0.1:50551";

struct ConnectionFlags {
  std::string server;
  std::string token;
  std::string ca_cert;
  bool tls = false;
  bool insecure = false;  // --insecure: allow a token in clear text to a remote server
  double timeout_s = 30.0;
};

struct Connection {
  std::string server;
  std::string token;
  std::string ca_cert_path;
  bool tls = false;
  double timeout_s = 30.0;
  std::string server_source;  // "--server", "GRANLAB_SERVER", "<config path>", "default"
  std::string token_source;   // "" when there is no token
};

using EnvLookup = std::function<const char*(const char*)>;

std::string default_config_path(const EnvLookup& env);
Connection resolve_connection(const ConnectionFlags& flags, const EnvLookup& env, const std::string& config_path);

// The process environment, for the two functions above.
const char* real_env(const char* name);

}  // namespace granlab::cli
