// The RPC edge: binds the port, composes the two services (rpc_core.h) and
// gRPC's health service, and owns the server's lifetime. Authentication,
// ownership and the Status mapping live in rpc_core.cc; the services in
// user_service.cc and worker_service.cc. Everything below the edge (sweep
// expansion, queue, store) is gRPC-free.
#include "server/server.h"

#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/resource_quota.h>
#include <grpcpp/security/server_credentials.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <thread>

#include "server/rpc_core.h"
#include "server/token_gate.h"
#include "server/unix_listener.h"

namespace granlab::server {
namespace {

using rpc::invalid;
using grpc::StatusCode;

std::string read_file(const std::string& path, Status& err) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    err = Status::Io("cannot read '" + path + "'");
    return {};
  }
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// gRPC answers a request whose bytes do not parse as the method's message
// (truncated, garbage, invalid UTF-8 in a string field) with INTERNAL and an
// empty message (proto3 has no required fields to name), or "No payload".
// Found by the hostile-input tests; principle 5 wants INVALID_ARGUMENT.
// Every INTERNAL of our own handlers carries a message, so the rewrite only
// ever touches gRPC's own parse failures.
class ParseErrorInterceptor final : public grpc::experimental::Interceptor {
 public:
  explicit ParseErrorInterceptor(std::string method) : method_(std::move(method)) {}
  void Intercept(grpc::experimental::InterceptorBatchMethods* m) override {
    if (m->QueryInterceptionHookPoint(grpc::experimental::InterceptionHookPoints::PRE_SEND_STATUS)) {
      const grpc::Status s = m->GetSendStatus();
      if (s.error_code() == StatusCode::INTERNAL && (s.error_message().empty() || s.error_message() == "No payload")) {
        spdlog::warn("{}: a request that is not a valid protobuf message; answered INVALID_ARGUMENT", method_);
        m->ModifySendStatus(invalid("request: the bytes are not a valid message for " + method_ +
                                    " (truncated, garbage, or a string field that is not UTF-8); nothing was done"));
      }
    }
    m->Proceed();
  }

 private:
  std::string method_;
};

class ParseErrorInterceptorFactory final : public grpc::experimental::ServerInterceptorFactoryInterface {
 public:
  grpc::experimental::Interceptor* CreateServerInterceptor(grpc::experimental::ServerRpcInfo* info) override {
    return new ParseErrorInterceptor(info->method() ? info->method() : "?");
  }
};

}  // namespace

std::size_t message_limit(const ServerOptions& opt) {
  return std::max(opt.queue.max_report_bytes, opt.queue.max_snapshot_bytes) + (64u << 10);
}

int max_threads(const ServerOptions& opt) {
  return opt.max_threads > 0 ? opt.max_threads : opt.max_watch_streams + 128;
}

struct Server::Impl {
  std::unique_ptr<rpc::Core> core;
  std::unique_ptr<grpc::Service> user_svc;
  std::unique_ptr<grpc::Service> worker_svc;
  std::unique_ptr<grpc::Server> server;
  // After `server`, so it is destroyed first: its accept thread feeds the server.
  std::unique_ptr<UnixListener> unix_listener;
  int port = 0, local_port = 0;
  std::once_flag shutdown_once;
  // The operator's sampler: the store's counters every kSampleS, one log
  // line every opt.stats_every_s when rows arrived or the number of workers
  // calling changed since the last line (a steady idle cluster stays quiet).
  std::thread sampler;
  void sample_loop();
};

void Server::Impl::sample_loop() {
  constexpr double kSampleS = 5;
  rpc::Core& c = *core;
  double last_log = wall_clock();
  c.activity.sample(c.store.reports().group_commit_stats(), last_log);
  std::int64_t rows_logged = 0;
  int workers_logged = 0;
  std::unique_lock<std::mutex> lk(c.stop_mu);
  while (!c.stop_cv.wait_for(lk, std::chrono::duration<double>(kSampleS), [&] { return c.stopping; })) {
    lk.unlock();
    const double now = wall_clock();
    c.activity.sample(c.store.reports().group_commit_stats(), now);
    if (c.opt.stats_every_s > 0 && now - last_log >= c.opt.stats_every_s) {
      auto v = c.activity.view(c.store, now, c.opt.stats_every_s);
      if (v.ok() && (v->workers != workers_logged || v->rows_total != rows_logged)) {
        spdlog::info("load: {}", Activity::line(*v));
        rows_logged = v->rows_total;
        workers_logged = v->workers;
      }
      last_log = now;
    }
    lk.lock();
  }
}

Server::Server(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Server::~Server() { shutdown(0.5); }

int Server::port() const { return impl_->port; }
int Server::local_port() const { return impl_->local_port ? impl_->local_port : impl_->port; }
bool Server::tokens_required() const { return impl_->core->tokens_required; }
Queue& Server::queue() { return impl_->core->queue; }
Activity& Server::activity() { return impl_->core->activity; }

namespace {

Status check_options(const ServerOptions& opt) {
  const bool tls = !opt.tls_cert_file.empty() || !opt.tls_key_file.empty();
  if (tls && (opt.tls_cert_file.empty() || opt.tls_key_file.empty()))
    return Status::InvalidArgument("--tls-cert and --tls-key: give both or neither");
  if (opt.queue.lease_seconds < 1 || opt.queue.lease_seconds > 86400)
    return Status::InvalidArgument("--lease-seconds = " + std::to_string(opt.queue.lease_seconds) +
                                   ": must be in [1, 86400]");
  if (opt.queue.max_attempts < 1 || opt.queue.max_attempts > 1000)
    return Status::InvalidArgument("--max-attempts = " + std::to_string(opt.queue.max_attempts) +
                                   ": must be in [1, 1000]");
  if (opt.max_watch_streams < 1)
    return Status::InvalidArgument("--max-watches = " + std::to_string(opt.max_watch_streams) + ": must be >= 1");
  if (opt.max_watch_streams_per_user < 1)
    return Status::InvalidArgument("--max-watches-per-user = " + std::to_string(opt.max_watch_streams_per_user) +
                                   ": must be >= 1");
  if (!(opt.keepalive_s >= 0.1 && opt.keepalive_s <= 86400) ||
      !(opt.keepalive_timeout_s >= 0.1 && opt.keepalive_timeout_s <= 3600))
    return Status::InvalidArgument("keepalive: ping every 0.1 s .. 1 day, time out after 0.1 s .. 1 h");
  if (opt.limits.max_jobs < 1)
    return Status::InvalidArgument("--max-jobs-per-sweep = " + std::to_string(opt.limits.max_jobs) + ": must be >= 1");
  return Status::Ok();
}

Result<std::shared_ptr<grpc::ServerCredentials>> credentials(const ServerOptions& opt, rpc::Core& core) {
  if (opt.tls_cert_file.empty()) return grpc::InsecureServerCredentials();
  Status err;
  grpc::SslServerCredentialsOptions so;
  grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
  pair.private_key = read_file(opt.tls_key_file, err);
  pair.cert_chain = read_file(opt.tls_cert_file, err);
  if (!err.ok()) return Status::Io("TLS: " + err.message());
  so.pem_key_cert_pairs.push_back(std::move(pair));
  auto creds = grpc::SslServerCredentials(so);
  creds->SetAuthMetadataProcessor(std::make_shared<rpc::TokenGate>(core));
  return creds;
}

// Message size, memory, threads and connection lifetimes: what bounds a
// caller before any handler runs.
void set_limits(const ServerOptions& opt, grpc::ServerBuilder& b) {
  // The largest message is a snapshot row: checkpoints come in chunks
  // (UploadCheckpointChunks). gRPC reads a request whole before any handler
  // sees it, so on plaintext ports this limit and the memory quota are what
  // bound an unauthenticated caller; TLS ports refuse it on the metadata.
  b.SetMaxReceiveMessageSize(static_cast<int>(message_limit(opt)));
  grpc::ResourceQuota quota("granlab-server");
  quota.Resize(opt.memory_quota_bytes);
  quota.SetMaxThreads(max_threads(opt));
  b.SetResourceQuota(quota);
  // Without BDP probing a stream's receive window stays at 64 KiB, so a
  // call the TokenGate refuses has at most that much read on its behalf
  // (with probing: ~12 MB for a 64 MiB body, measured). Rows and 1 MiB
  // checkpoint chunks still flow at tens of MB/s on a LAN.
  b.AddChannelArgument(GRPC_ARG_HTTP2_BDP_PROBE, 0);
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, static_cast<int>(opt.keepalive_s * 1000));
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, static_cast<int>(opt.keepalive_timeout_s * 1000));
  b.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  // Without this a server sends at most 2 pings between data frames: a Watch
  // that waits for events sends none, so the dead peer would go unnoticed.
  b.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  if (opt.max_connection_age_s > 0) {
    b.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_MS, static_cast<int>(opt.max_connection_age_s * 1000));
    b.AddChannelArgument(GRPC_ARG_MAX_CONNECTION_AGE_GRACE_MS, static_cast<int>(opt.max_connection_age_grace_s * 1000));
  }
}

}  // namespace

Result<std::unique_ptr<Server>> Server::start(Store& store, ServerOptions opt) {
  GL_TRY(check_options(opt));
  const bool tls = !opt.tls_cert_file.empty();
  GL_ASSIGN(const bool required, check_listen_policy(opt.listen, tls, opt.auth));

  auto impl = std::make_unique<Impl>();
  impl->core = std::make_unique<rpc::Core>(store, opt, required);
  impl->user_svc = rpc::make_user_service(*impl->core);
  impl->worker_svc = rpc::make_worker_service(*impl->core);
  GL_ASSIGN(auto creds, credentials(opt, *impl->core));

  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder b;
  if (opt.listen.starts_with("unix:") && !tls) {
    GL_ASSIGN(impl->unix_listener, UnixListener::bind(opt.listen));
    impl->core->unix_listener = impl->unix_listener.get();
    impl->port = 1;  // what gRPC reports for a bound unix socket
  } else {
    b.AddListeningPort(opt.listen, creds, &impl->port);
  }
  if (tls && opt.local_plaintext_port)
    b.AddListeningPort("127.0.0.1:0", grpc::InsecureServerCredentials(), &impl->local_port);
  {
    std::vector<std::unique_ptr<grpc::experimental::ServerInterceptorFactoryInterface>> interceptors;
    interceptors.push_back(std::make_unique<ParseErrorInterceptorFactory>());
    b.experimental().SetInterceptorCreators(std::move(interceptors));
  }
  b.RegisterService(impl->user_svc.get());
  b.RegisterService(impl->worker_svc.get());
  set_limits(opt, b);
  impl->server = b.BuildAndStart();
  if (!impl->server || impl->port == 0 || (tls && opt.local_plaintext_port && impl->local_port == 0))
    return Status::Io("cannot listen on '" + opt.listen + "' (address in use, or not an address of this machine?)");
  if (impl->unix_listener) impl->unix_listener->start(impl->server.get());
  if (auto n = impl->core->queue.extend_running_leases(); n.ok() && *n > 0)
    spdlog::info("{} job(s) were running before this start; their workers have {} s to heartbeat", *n,
                 opt.queue.lease_seconds);
  impl->core->queue.start_reaper();
  impl->sampler = std::thread(&Impl::sample_loop, impl.get());
  spdlog::info("listening on {} (port {}), {}, tokens {}", opt.listen, impl->port, tls ? "TLS" : "plaintext",
               required ? "required" : "optional on loopback (none = admin 'local')");
  return std::unique_ptr<Server>(new Server(std::move(impl)));
}

void Server::shutdown(double grace_s) {
  std::call_once(impl_->shutdown_once, [&] {
    {
      std::lock_guard<std::mutex> lk(impl_->core->stop_mu);
      impl_->core->stopping = true;
    }
    impl_->core->stop_cv.notify_all();  // Watch loops return at once
    if (impl_->unix_listener) impl_->unix_listener->stop();
    impl_->server->Shutdown(std::chrono::system_clock::now() +
                            std::chrono::milliseconds(static_cast<int>(grace_s * 1000)));
    impl_->core->queue.stop_reaper();
    if (impl_->sampler.joinable()) impl_->sampler.join();
  });
}

void Server::wait() { impl_->server->Wait(); }

}  // namespace granlab::server
