// libFuzzer target: the server's request validation, gRPC-free.
// The first byte picks the entry point, the rest is its input:
//   0: SubmitSweepRequest wire bytes -> protobuf parse -> expand_sweep
//      (what SubmitSweep runs; a parse failure is the INVALID_ARGUMENT the
//      server's interceptor answers)
//   1: a worker's state row JSON -> parse_state_row
//   2: a worker's cycle row JSON -> parse_cycle_row
// Properties: never a crash or sanitizer report; every rejection is
// kInvalidArgument with a short message; an accepted sweep has 1..max_jobs
// jobs, each a valid scene.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include <google/protobuf/stubs/logging.h>

#include "dem/scene.h"
#include "granlab.pb.h"
#include "server/records.h"
#include "server/sweep.h"

namespace {

void check_rejection(const granlab::Status& s, const char* what) {
  if (s.code() != granlab::StatusCode::kInvalidArgument || s.message().empty() || s.message().size() > 4096) {
    std::fprintf(stderr, "%s: bad rejection: %s\n", what, s.ToString().c_str());
    std::abort();
  }
}

}  // namespace

// Protobuf logs every invalid UTF-8 string it parses; quiet, to keep the run fast.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  google::protobuf::SetLogHandler(nullptr);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 3) {
    case 0: {
      granlab::v1::SubmitSweepRequest req;
      if (!req.ParseFromArray(rest.data(), static_cast<int>(rest.size()))) return 0;
      if (!req.has_spec()) return 0;  // the server answers "spec: missing"
      granlab::server::SweepLimits lim;
      lim.max_jobs = 64;  // keep each run fast; the limit check itself is what is fuzzed
      auto jobs = granlab::server::expand_sweep(req.spec(), lim);
      if (!jobs.ok()) {
        check_rejection(jobs.status(), "expand_sweep");
        return 0;
      }
      if (jobs->empty() || jobs->size() > 64) {
        std::fprintf(stderr, "expand_sweep: %zu jobs\n", jobs->size());
        std::abort();
      }
      return 0;
    }
    case 1: {
      auto r = granlab::server::parse_state_row(rest, 0);
      if (!r.ok()) check_rejection(r.status(), "parse_state_row");
      return 0;
    }
    default: {
      auto r = granlab::server::parse_cycle_row(rest, 1);
      if (!r.ok()) check_rejection(r.status(), "parse_cycle_row");
      return 0;
    }
  }
}
