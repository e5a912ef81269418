// The dashboard's SQL: sweeps, jobs, a job's or a sweep's states and cycles,
// snapshots, read through a ReaderPool connection and rendered as JSON with the
// field names of the CLI's `--format json` (`granlab show`, `granlab table`).
//
// Every list is keyset-paginated (ORDER BY its key, WHERE key > the last
// key seen): a page costs the same however deep it is, rows added by a
// running job never shift a page already read, and no response has to hold
// a whole table. The key of a page's last row is its `next_page_token`.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "server/sqlite.h"

namespace granlab::server::http {

using Json = nlohmann::ordered_json;  // ordered: CSV columns keep the SQL order

struct Page {
  std::vector<std::string> columns;
  Json items = Json::array();
  std::string next_page_token;  // empty: this was the last page
};

// A keyset position: (a) for one-part keys, (a, b) for a sweep's states
// (job_id, idx) and cycles (job_id, cycle). Text form "a" or "a:b".
struct Cursor {
  std::int64_t a = 0, b = -1;
  std::string text() const;
};
std::optional<Cursor> parse_cursor(std::string_view text, bool two_part);

struct SweepQuery {
  std::optional<std::int64_t> owner_id;  // nullopt: every user's (admins)
  Cursor after{0};
  int limit = 100;
};

struct JobQuery {
  std::int64_t sweep_id = 0;             // 0: any sweep
  std::optional<std::int64_t> owner_id;  // only jobs in this user's sweeps
  std::optional<double> mu, polydispersity, angularity;
  std::optional<bool> rotation;
  std::optional<std::string> status;     // lower-case store name
  Cursor after{0};
  int limit = 100;
};

// States or cycles of one job (job_id > 0) or of every job of a sweep.
struct RowQuery {
  std::string kind;  // "states" | "cycles"
  std::int64_t job_id = 0, sweep_id = 0;
  std::optional<int> cycle;
  Cursor after{0, -1};
  int limit = 500;
};

Result<Page> list_sweeps(Db& db, const SweepQuery& q);
// The sweep as `granlab show --format json` prints it, plus owner_id (for
// the visibility check, removed before it is served).
Result<std::optional<Json>> get_sweep(Db& db, std::int64_t id);
Result<Page> list_jobs(Db& db, const JobQuery& q);
// `sweep_id` in the answer: context_sweep if non-zero, else the job's first.
Result<std::optional<Json>> get_job(Db& db, std::int64_t id, std::int64_t context_sweep = 0);
// The sweeps holding a job as (sweep id, owner user id).
Result<std::vector<std::pair<std::int64_t, std::int64_t>>> job_sweeps(Db& db, std::int64_t job_id);
Result<Page> list_rows(Db& db, const RowQuery& q);
// A job's snapshots without their (large) rows: index, cycle, label.
Result<Page> list_snapshots(Db& db, std::int64_t job_id);
// One row as the worker reported it (JSON text), if stored: kind "states"
// (key: index), "cycles" (key: cycle) or "snapshots" (key: the state index).
Result<std::optional<std::string>> row_json(Db& db, const std::string& kind, std::int64_t job_id, std::int64_t key);

}  // namespace granlab::server::http
