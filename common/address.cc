#include "common/address.h"

#include <cctype>

namespace granlab {

namespace {

// The host of HOST, HOST:PORT, [V6] or [V6]:PORT ("" for an unclosed "[").
std::string_view host_of(std::string_view address) {
  if (address.starts_with("[")) {
    const auto close = address.find(']');
    return close == std::string_view::npos ? std::string_view() : address.substr(1, close - 1);
  }
  const auto colon = address.rfind(':');
  return colon == std::string_view::npos ? address : address.substr(0, colon);
}

}  // namespace

bool is_loopback_address(std::string_view address) {
  if (address.starts_with("unix:") || address.starts_with("unix-abstract:")) return true;
  // Strip a scheme such as "dns:" or "ipv4:" if given.
  for (std::string_view scheme : {"dns:///", "dns:", "ipv4:", "ipv6:"})
    if (address.starts_with(scheme)) address.remove_prefix(scheme.size());
  if (address == "::1" || address == "0:0:0:0:0:0:0:1") return true;  // bare, without a port
  const std::string_view host = host_of(address);
  if (host == "localhost" || host == "::1" || host == "0:0:0:0:0:0:0:1") return true;
  // 127.0.0.0/8 in dotted quad form.
  if (host.starts_with("127.")) {
    int dots = 0;
    for (char ch : host) {
      if (ch == '.') ++dots;
      else if (!std::isdigit(static_cast<unsigned char>(ch))) return false;
    }
    return dots == 3;
  }
  return false;
}

}  // namespace granlab
