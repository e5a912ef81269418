// The SQLite store: every sweep, job, reported row, checkpoint and token.
//
// Store opens the file (Database, store_db.h: the writer connection and its
// lock, the reader pool, the change counter and the clock) and owns one part
// per concern over it, each with its own header:
//   tokens()   TokenStore   users and tokens            store_tokens.h
//   sweeps()   SweepStore   sweeps and their jobs       store_sweeps.h
//   reports()  ReportStore  a leased worker's rows,     store_reports.h
//                           checkpoints, complete, fail
//   tables()   TableStore   read-only queries           store_tables.h
// The job queue (queue.h) is the fifth: it holds the lease policy, its SQL
// and the reaper, over the same Database and ReportStore.
//
// Every mutation is one transaction: a report is stored, or nothing is. The
// store returns granlab::Status: a failed SQLite call classed by
// store_fault.h (busy kUnavailable, full kResourceExhausted, damaged
// kDataLoss, read-only, failing or unopenable kIoError, any other
// kInternal), or a refusal of the request: kInvalidArgument naming the field,
// kFailedPrecondition naming the job and its state (a lease that is not the
// job's current one, a job not running, a row or checkpoint out of order).
// The RPC edge (rpc_core.cc to_grpc, through store_fault.h client_error)
// sends kInvalidArgument as INVALID_ARGUMENT and kFailedPrecondition as
// FAILED_PRECONDITION with their messages; kUnavailable as UNAVAILABLE,
// kResourceExhausted as RESOURCE_EXHAUSTED and kDataLoss as DATA_LOSS; every
// other code, kIoError included, as INTERNAL. The server's own faults reach
// a client only as their class's text and an error id; the log has the rest.
//
// Times are unix seconds from the one clock given at open (Options::clock),
// so tests can move it instead of sleeping.
#pragma once

#include <memory>
#include <string>

#include "common/status.h"
#include "server/store_db.h"
#include "server/store_reports.h"
#include "server/store_sweeps.h"
#include "server/store_tables.h"
#include "server/store_tokens.h"

namespace granlab::server {

class Store {
 public:
  using Options = Database::Options;
  static Result<std::unique_ptr<Store>> open(const std::string& path, Options opt);
  static Result<std::unique_ptr<Store>> open(const std::string& path) { return open(path, Options{}); }
  ~Store();
  Store(const Store&) = delete;
  Store& operator=(const Store&) = delete;

  static int latest_schema_version() { return Database::latest_schema_version(); }
  Result<int> schema_version() { return db_->schema_version(); }

  Database& db() { return *db_; }
  TokenStore& tokens() { return tokens_; }
  SweepStore& sweeps() { return sweeps_; }
  ReportStore& reports() { return reports_; }
  TableStore& tables() { return tables_; }

 private:
  explicit Store(std::unique_ptr<Database> db);

  std::unique_ptr<Database> db_;
  TokenStore tokens_;
  SweepStore sweeps_;
  ReportStore reports_;
  TableStore tables_;
};

}  // namespace granlab::server
