// Whether a gRPC address is on this machine: the one rule for the server's
// listen policy (auth.h), and for the CLI's and the worker's warning about a
// token sent without TLS.
#pragma once

#include <string_view>

namespace granlab {

// True for unix: and unix-abstract: sockets, and for localhost, ::1 and
// 127.0.0.0/8 (a dotted quad) as HOST:PORT, [V6]:PORT or a bare host, after
// an optional scheme (dns:, dns:///, ipv4:, ipv6:). False for anything else,
// including 0.0.0.0, [::] and names such as 127.example.org.
bool is_loopback_address(std::string_view address);

}  // namespace granlab
