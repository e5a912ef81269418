// The states of a job in the service's queue, numbered as granlab.v1.JobStatus
// (proto/granlab/v1/granlab.proto): the one definition for the server's store
// (which writes the lower-case names) and the CLI. kUnknown is a status the
// CLI does not know (a newer server's); the store never holds it.
#pragma once

#include <optional>
#include <string_view>

namespace granlab {

enum class JobState { kUnknown = 0, kQueued = 1, kRunning = 2, kDone = 3, kFailed = 4, kCancelled = 5 };

// "queued", "running", "done", "failed", "cancelled"; "unknown" otherwise.
const char* job_state_name(JobState s);
// The state of one of the five names; nullopt for anything else.
std::optional<JobState> parse_job_state(std::string_view name);

}  // namespace granlab
