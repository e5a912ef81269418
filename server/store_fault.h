// Store faults, classified. Each SQLite result code falls in a class that
// says whether waiting can help, which core code it becomes, and what a
// client is told. The RPC edge (rpc_core.cc) and the dashboard give clients
// only the class's text and an error id; the full status (SQLite's message,
// the statement, the file's path) goes to the server log under that id.
//
//   class          SQLite codes                 core code           gRPC
//   store busy     BUSY, LOCKED                 kUnavailable        UNAVAILABLE         passes: retry
//   store full     FULL                         kResourceExhausted  RESOURCE_EXHAUSTED  passes once space is freed
//   read-only      READONLY*                    kIoError            INTERNAL            an administrator must act
//   I/O error      IOERR*, NOLFS                kIoError            INTERNAL            an administrator must act
//   cannot open    CANTOPEN, PERM, AUTH         kIoError            INTERNAL            an administrator must act
//   damaged        CORRUPT*, NOTADB             kDataLoss           DATA_LOSS           restore from a backup
//   other          everything else              kInternal           INTERNAL            a bug
#pragma once

#include <string>

#include "common/status.h"

namespace granlab::server {

// The Status for a failed SQLite call: `rc` its (extended) result code,
// `what` the context, which may name the statement and the file: it is for
// the log, never for a client (client_error).
Status sqlite_error(int rc, const std::string& what);

inline bool is_store_busy(const Status& s) { return s.code() == StatusCode::kUnavailable; }
inline bool is_store_full(const Status& s) { return s.code() == StatusCode::kResourceExhausted; }

// What a client is told about `s`. The request's own faults (invalid
// argument, failed precondition) keep their message, which names the field
// or the job's state. The server's own faults become the class's text in
// user terms plus "(error id ...)", and are logged (warn for the passing
// classes, error otherwise) with the full status under the same id.
struct ClientError {
  StatusCode code;
  std::string message;
};
ClientError client_error(const Status& s);

}  // namespace granlab::server
