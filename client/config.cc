#include "client/config.h"

#include <cstdlib>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "client/args.h"
#include "common/address.h"

namespace granlab::cli {

const char* real_env(const char* name) { return std::getenv(name); }

std::string default_config_path(const EnvLookup& env) {
  if (const char* x = env("XDG_CONFIG_HOME"); x && *x) return std::string(x) + "/granlab/config.json";
  if (const char* h = env("HOME"); h && *h) return std::string(h) + "/.config/granlab/config.json";
  return {};
}

Connection resolve_connection(const ConnectionFlags& flags, const EnvLookup& env, const std::string& config_path) {
  nlohmann::json cfg = nlohmann::json::object();
  if (!config_path.empty()) {
    std::ifstream in(config_path, std::ios::binary);
    if (in) {
      std::stringstream ss;
      ss << in.rdbuf();
      try {
        cfg = nlohmann::json::parse(ss.str());
      } catch (const nlohmann::json::exception& e) {
        throw UsageError("config file " + config_path + " is not valid JSON: " + e.what());
      }
      if (!cfg.is_object()) throw UsageError("config file " + config_path + " must hold a JSON object");
      for (auto it = cfg.begin(); it != cfg.end(); ++it) {
        const std::string& k = it.key();
        if (k == "tls") {
          if (!it->is_boolean()) throw UsageError("config file " + config_path + ": \"tls\" must be true or false");
        } else if (k == "server" || k == "token" || k == "ca_cert") {
          if (!it->is_string()) throw UsageError("config file " + config_path + ": \"" + k + "\" must be a string");
        } else {
          throw UsageError("config file " + config_path + ": unknown key \"" + k +
                           "\" (known: server, token, ca_cert, tls)");
        }
      }
    }
  }
  auto from_cfg = [&](const char* key) -> std::string {
    return cfg.contains(key) ? cfg[key].get<std::string>() : std::string();
  };
  Connection c;
  c.timeout_s = flags.timeout_s;
  if (!(c.timeout_s > 0)) throw UsageError("--timeout: must be a positive number of seconds");

  if (!flags.server.empty()) c.server = flags.server, c.server_source = "--server";
  else if (const char* e = env("GRANLAB_SERVER"); e && *e) c.server = e, c.server_source = "GRANLAB_SERVER";
  else if (auto s = from_cfg("server"); !s.empty()) c.server = s, c.server_source = config_path;
  else c.server = kDefaultServer, c.server_source = "default";

  if (!flags.token.empty()) c.token = flags.token, c.token_source = "--token";
  else if (const char* e = env("GRANLAB_TOKEN"); e && *e) c.token = e, c.token_source = "GRANLAB_TOKEN";
  else if (auto s = from_cfg("token"); !s.empty()) c.token = s, c.token_source = config_path;

  if (!flags.ca_cert.empty()) c.ca_cert_path = flags.ca_cert;
  else c.ca_cert_path = from_cfg("ca_cert");

  c.tls = flags.tls || !c.ca_cert_path.empty() || (cfg.contains("tls") && cfg["tls"].get<bool>());
  if (!c.token.empty() && !c.tls && !flags.insecure && !is_loopback_address(c.server))
    throw UsageError("refusing to send the token (from " + c.token_source + ") in clear text to " + c.server +
                     ", which is not on this machine: use --tls (and --ca-cert FILE), or --insecure if the "
                     "network is trusted");
  for (char ch : c.token)
    if (static_cast<unsigned char>(ch) < 0x21 || static_cast<unsigned char>(ch) > 0x7e)
      throw UsageError("the token from " + c.token_source + " contains a blank or non-printable character");
  return c;
}

}  // namespace granlab::cli
