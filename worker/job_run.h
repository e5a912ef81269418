// One leased job, from the lease to its end: run the core's protocol
// (resuming from the lease's checkpoint), send every row and checkpoint until
// acknowledged, heartbeat, and complete, fail or release the job.
#pragma once

#include <string>

#include "rpc_client.h"
#include "serve.h"

namespace granlab::serve {

// kAbandoned: a call was given up on a server fault (Disposition::kServerFault);
// the job's lease expires and the server queues it again.
enum class JobEnd { kCompleted, kFailed, kCancelled, kLost, kStopped, kStopFailed, kAuth, kAbandoned };

JobEnd run_leased_job(WorkerClient& client, const ServeOptions& opt, const v1::LeaseResponse& lease,
                      std::string host, std::string worker_id);

inline v1::ReleaseRequest release_request(const v1::LeaseResponse& lease, const char* reason) {
  v1::ReleaseRequest req;
  req.set_job_id(lease.job_id());
  req.set_lease_id(lease.lease_id());
  req.set_reason(reason);
  return req;
}

}  // namespace granlab::serve
