// The CLI's gRPC client: one channel and stub per command, the token and
// the deadline on every call, and failures thrown as CommandError with the
// documented exit code (status_map.h). Also the conversions from the API's
// messages to the views that progress.h and table_format.h draw.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <grpcpp/grpcpp.h>

#include "client/config.h"
#include "client/progress.h"
#include "client/table_format.h"
#include "granlab.grpc.pb.h"

namespace granlab::cli {

class Client {
 public:
  explicit Client(const Connection& c);

  // A context with the token and, for unary calls, the deadline.
  std::unique_ptr<grpc::ClientContext> context(double timeout_s) const;
  std::unique_ptr<grpc::ClientContext> unary() const { return context(conn_.timeout_s); }

  // Throws CommandError with the documented exit code unless st is OK.
  void check(const grpc::Status& st) const;

  granlab::v1::Granlab::Stub& stub() { return *stub_; }
  const Connection& conn() const { return conn_; }

  granlab::v1::Sweep get_sweep(std::int64_t id);
  std::vector<granlab::v1::Job> list_jobs(std::int64_t sweep_id);
  granlab::v1::Table get_table(const std::string& table, std::int64_t sweep, std::int64_t job, double timeout_s);
  std::vector<granlab::v1::Row> get_rows(std::int64_t job, const std::string& kind, std::int64_t index,
                                         double timeout_s);

 private:
  Connection conn_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<granlab::v1::Granlab::Stub> stub_;
};

// Calls a paged RPC (`call(req, resp)`) page after page until the server's
// next_page_token is empty, handing each page to `take`; the first failed
// page's status ends it.
template <class Resp, class Req, class Call, class Take>
grpc::Status for_each_page(Req req, Call&& call, Take&& take) {
  for (;;) {
    Resp resp;
    grpc::Status st = call(req, resp);
    if (!st.ok()) return st;
    take(resp);
    if (resp.next_page_token().empty()) return st;
    req.set_page_token(resp.next_page_token());
  }
}

JobState state_of(granlab::v1::JobStatus s);
SweepView view_of(const granlab::v1::Sweep& s);
JobView view_of(const granlab::v1::Job& j);
TextTable from_pb(const granlab::v1::Table& t);
// The first line of s, cut to max_len characters with "...".
std::string first_line(const std::string& s, std::size_t max_len = 80);

}  // namespace granlab::cli
