// The RPC edge's shared parts, for the files that implement it (rpc_core.cc,
// user_service.cc, worker_service.cc, server.cc): the Status mapping, the
// message fillers and Core (store, queue, authentication, ownership,
// shutdown). Not for other callers: it pulls in the generated gRPC headers,
// which server.h keeps out of main.cc and the tests.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <condition_variable>
#include <memory>
#include <map>
#include <mutex>
#include <string>

#include "granlab.grpc.pb.h"
#include "server/auth_failures.h"
#include "server/server.h"
#include "server/unix_listener.h"

namespace granlab::server::rpc {

namespace v1 = granlab::v1;
using grpc::ServerContext;
using grpc::StatusCode;

// Core codes to gRPC codes (rpc_core.cc says why each): busy -> UNAVAILABLE,
// full -> RESOURCE_EXHAUSTED, read-only / I/O error / cannot open / a bug ->
// INTERNAL, damaged -> DATA_LOSS. The server's own faults reach the client
// in user terms with an error id; the details are logged (client_error).
grpc::Status to_grpc(const Status& s);
grpc::Status invalid(const std::string& m);
grpc::Status not_found(const std::string& m);
grpc::Status denied(const std::string& m);
grpc::Status positive_id(const char* field, std::int64_t v);

// A listing's page from the request's page_size and page_token ("K1" or
// "K1.K2", the last row's key), within the server's page limits.
grpc::Status read_page(const ServerOptions& opt, std::int32_t page_size, const std::string& token, PageRequest& out);
// The token that continues after `end`; empty when the listing is complete.
std::string next_page_token(const PageEnd& end, bool two_keys);

void fill_job(const JobRow& r, v1::Job* j);
void fill_sweep(const SweepRow& r, v1::Sweep* s);

// Shared by both services: the store, the queue, auth and shutdown state.
struct Core {
  Store& store;
  ServerOptions opt;
  bool tokens_required = false;
  Queue queue;
  std::mutex stop_mu;
  std::condition_variable stop_cv;
  bool stopping = false;
  std::atomic<int> watch_streams{0};
  std::mutex watch_mu;
  std::map<std::int64_t, int> watches_by_user;  // open Watch streams per user id
  AuthFailureLog auth_failures;
  Activity activity;
  const UnixListener* unix_listener = nullptr;  // set when listening on a plaintext unix: socket

  Core(Store& s, ServerOptions o, bool req)
      : store(s), opt(std::move(o)), tokens_required(req), queue(s, opt.queue), auth_failures(opt.auth_failure_window_s) {}

  // The caller's identity from `authorization: Bearer <token>`. Tokens are
  // never logged; a failed check logs only the peer.
  grpc::Status authenticate(ServerContext* ctx, Identity& out);

  // A tokenless caller on a unix socket is the admin only if it runs as the
  // admin uid: the socket file's permissions may let other users in.
  grpc::Status local_peer(ServerContext* ctx) const;

  grpc::Status user(ServerContext* ctx, Identity& out);

  // Worker RPCs: worker tokens, and admins (so a worker started by hand on a
  // loopback server needs no token).
  grpc::Status worker(ServerContext* ctx, Identity& out);

  // The sweep, if it exists and the caller may see it.
  grpc::Status visible_sweep(const Identity& who, std::int64_t id, SweepRow& out);

  grpc::Status visible_job(const Identity& who, std::int64_t id, JobRow& out);

  // Sleeps up to `s` seconds; false when the server is stopping.
  bool sleep(double s);
};

std::unique_ptr<grpc::Service> make_user_service(Core& core);
std::unique_ptr<grpc::Service> make_worker_service(Core& core);

}  // namespace granlab::server::rpc
