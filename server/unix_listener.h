// The server's own listener for a `unix:` gRPC address.
//
// gRPC's built-in unix listener does not tell a handler who is on the other
// end, so a tokenless caller could not be told apart from any other local OS
// user. Accepting the connections here lets us read each peer's uid
// (SO_PEERCRED) before gRPC sees a byte, and hand the socket to gRPC
// afterwards (AddInsecureChannelFromFd); calls on it then report the peer
// "fd:N", which peer_uid() maps back to the uid read at accept time.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <unordered_map>

#include "common/status.h"

namespace grpc {
class Server;
}

namespace granlab::server {

class UnixListener {
 public:
  // Binds and listens on the path of a "unix:PATH" address. A stale socket
  // file left by a killed server is replaced; any other file is an error.
  static Result<std::unique_ptr<UnixListener>> bind(std::string_view address);
  ~UnixListener();

  // Starts accepting; each connection goes to `server`.
  void start(grpc::Server* server);
  // Stops accepting (in-flight connections stay with gRPC). Idempotent.
  void stop();

  // The uid recorded for a call's ServerContext::peer(), if it came in here.
  std::optional<uid_t> peer_uid(std::string_view peer) const;

 private:
  UnixListener(int fd, std::string path) : fd_(fd), path_(std::move(path)) {}
  void accept_loop(grpc::Server* server);

  int fd_;
  std::string path_;
  std::thread thread_;
  std::atomic<bool> stopping_{false};
  mutable std::mutex mu_;
  // Keyed by descriptor: a reused number is overwritten at its next accept,
  // before gRPC can report a call on it.
  std::unordered_map<int, uid_t> uids_;
};

}  // namespace granlab::server
