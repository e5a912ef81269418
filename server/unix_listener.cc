#include "server/unix_listener.h"

#include <grpcpp/server.h>
#include <grpcpp/server_posix.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cstring>

namespace granlab::server {

Result<std::unique_ptr<UnixListener>> UnixListener::bind(std::string_view address) {
  std::string path(address.substr(std::string_view("unix:").size()));
  if (path.starts_with("//")) path.erase(0, 2);  // "unix://" + absolute path
  sockaddr_un sa{};
  if (path.empty() || path.size() >= sizeof sa.sun_path)
    return Status::InvalidArgument("--listen '" + std::string(address) + "': a unix socket path of 1 to " +
                                   std::to_string(sizeof sa.sun_path - 1) + " characters is needed");
  struct stat st{};
  if (::lstat(path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode))
      return Status::FailedPrecondition("--listen '" + std::string(address) + "': " + path +
                                        " exists and is not a socket; refusing to replace it");
    ::unlink(path.c_str());
  }
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return Status::Io(std::string("unix socket: ") + std::strerror(errno));
  sa.sun_family = AF_UNIX;
  std::memcpy(sa.sun_path, path.data(), path.size());
  if (::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0 || ::listen(fd, 128) != 0) {
    const int e = errno;
    ::close(fd);
    return Status::Io("cannot listen on '" + std::string(address) + "': " + std::strerror(e));
  }
  return std::unique_ptr<UnixListener>(new UnixListener(fd, std::move(path)));
}

UnixListener::~UnixListener() {
  stop();
  ::close(fd_);
  ::unlink(path_.c_str());
}

void UnixListener::start(grpc::Server* server) {
  thread_ = std::thread([this, server] { accept_loop(server); });
}

void UnixListener::stop() {
  stopping_ = true;
  if (thread_.joinable()) thread_.join();
}

void UnixListener::accept_loop(grpc::Server* server) {
  while (!stopping_) {
    pollfd p{fd_, POLLIN, 0};
    // A short timeout so stop() returns promptly without a wake-up pipe.
    if (::poll(&p, 1, 100) <= 0) continue;
    const int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK);
    if (c < 0) continue;
    ucred cred{};
    socklen_t len = sizeof cred;
    if (::getsockopt(c, SOL_SOCKET, SO_PEERCRED, &cred, &len) != 0) {
      spdlog::warn("unix socket: cannot read the peer's credentials ({}); connection closed", std::strerror(errno));
      ::close(c);
      continue;
    }
    {
      std::lock_guard<std::mutex> lk(mu_);
      uids_[c] = cred.uid;
    }
    spdlog::debug("unix socket: connection fd:{} from uid {} (pid {})", c, cred.uid, cred.pid);
    grpc::AddInsecureChannelFromFd(server, c);
  }
}

std::optional<uid_t> UnixListener::peer_uid(std::string_view peer) const {
  if (!peer.starts_with("fd:")) return std::nullopt;
  int fd = -1;
  const char* b = peer.data() + 3;
  const char* e = peer.data() + peer.size();
  if (auto [p, ec] = std::from_chars(b, e, fd); ec != std::errc() || p != e) return std::nullopt;
  std::lock_guard<std::mutex> lk(mu_);
  auto it = uids_.find(fd);
  if (it == uids_.end()) return std::nullopt;
  return it->second;
}

}  // namespace granlab::server
