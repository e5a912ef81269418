// Queries for tables, GetRows and tests.
#include "server/store_tables.h"

#include "server/sqlite.h"
#include "server/store_internal.h"
#include "server/tables.h"

namespace granlab::server {

namespace {

std::string cell(const Stmt& st, int c) {
  switch (st.type(c)) {
    case SQLITE_NULL: return "";
    case SQLITE_INTEGER: return std::to_string(st.i64(c));
    case SQLITE_FLOAT: return fmt_double(st.f64(c));
    default: return st.text(c);
  }
}

}  // namespace

Result<std::vector<JobSummary>> TableStore::job_summaries(std::int64_t sweep_id, std::int64_t job_id) {
  GL_ASSIGN(auto rd, db_.read());
  std::string sql =
      "SELECT job_id, status, mu, polydispersity, angularity, rotation, seed, mu_m, cohesion_mpa, k_final_mpa, "
      "alpha, coordination, porosity, entropy, limit_cycle, a_c, a_n, a_t FROM v_job_summary WHERE ";
  sql += sweep_id > 0 ? "job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?)" : "job_id = ?";
  sql += " ORDER BY job_id";
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, sweep_id > 0 ? sweep_id : job_id);
  std::vector<JobSummary> out;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    out.push_back({.job_id = st.i64(0),
                   .status = parse_job_state(st.text(1)).value_or(JobState::kQueued),
                   .mu = st.f64(2),
                   .polydispersity = st.f64(3),
                   .angularity = st.f64(4),
                   .rotation = st.i64(5) != 0,
                   .seed = st.i64(6),
                   .mu_m = st.opt_f64(7),
                   .cohesion_mpa = st.opt_f64(8),
                   .k_final_mpa = st.opt_f64(9),
                   .alpha = st.opt_f64(10),
                   .coordination = st.opt_f64(11),
                   .porosity = st.opt_f64(12),
                   .entropy = st.opt_f64(13),
                   .limit_cycle = st.opt_f64(14),
                   .a_c = st.opt_f64(15),
                   .a_n = st.opt_f64(16),
                   .a_t = st.opt_f64(17)});
  }
  return out;
}

Result<TableData> TableStore::raw_rows(const std::string& kind, std::int64_t sweep_id, std::int64_t job_id,
                                       const PageRequest& page) {
  std::string sql;
  if (kind == "states") {
    sql = "SELECT * FROM v_state_table WHERE ";
    sql += sweep_id > 0 ? "job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?1)" : "job_id = ?1";
    sql += " AND (job_id > ?2 OR (job_id = ?2 AND idx > ?3)) ORDER BY job_id, idx";
  } else if (kind == "cycles") {
    sql = "SELECT * FROM v_cycle_table WHERE ";
    sql += sweep_id > 0 ? "job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?1)" : "job_id = ?1";
    sql += " AND (job_id > ?2 OR (job_id = ?2 AND cycle > ?3)) ORDER BY job_id, cycle";
  } else {
    return Status::InvalidArgument("raw table '" + kind + "': must be states or cycles");
  }
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, sweep_id > 0 ? sweep_id : job_id).bind(2, page.after1).bind(3, page.after2);
  TableData t;
  for (int c = 0; c < st.columns(); ++c) t.columns.push_back(st.column_name(c));
  GL_ASSIGN(t.end.more, read_page(st, page, [&](const Stmt& row) {
              std::size_t bytes = 0;
              std::vector<std::string>& cells = t.rows.emplace_back();
              cells.reserve(t.columns.size());
              for (int c = 0; c < row.columns(); ++c) bytes += cells.emplace_back(cell(row, c)).size();
              t.end.last1 = row.i64(0);
              t.end.last2 = row.i64(1);
              return bytes;
            }));
  return t;
}

Result<std::vector<TableStore::JsonRow>> TableStore::json_rows(std::int64_t job_id, const std::string& kind,
                                                               std::int64_t index, const PageRequest& page,
                                                               PageEnd* end) {
  std::string sql;
  const bool all = index < 0;
  if (kind == "state") {
    sql = "SELECT idx, cycle, '', json FROM states WHERE job_id = ?1 AND idx > ?3";
    if (!all) sql += " AND idx = ?2";
    sql += " ORDER BY idx";
  } else if (kind == "cycle") {
    sql = "SELECT cycle, cycle, '', json FROM cycles WHERE job_id = ?1 AND cycle > ?3";
    if (!all) sql += " AND cycle = ?2";
    sql += " ORDER BY cycle";
  } else if (kind == "snapshot") {
    // The list leaves the (large) rows out; one row at a time comes whole.
    sql = std::string("SELECT idx, cycle, label, ") + (all ? "''" : "json") +
          " FROM snapshots WHERE job_id = ?1 AND idx > ?3";
    if (!all) sql += " AND idx = ?2";
    sql += " ORDER BY idx";
  } else if (kind == "job") {
    // The job row's key is 0, so a page after it (?3 = 0) is empty.
    sql = "SELECT 0, 0, '', job_json FROM jobs WHERE id = ?1 AND job_json IS NOT NULL AND 0 > ?3";
  } else {
    return Status::InvalidArgument("kind = '" + kind.substr(0, 32) + "': must be state, cycle, snapshot or job");
  }
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare(sql));
  st.bind(1, job_id).bind(3, page.after1);
  if (!all && kind != "job") st.bind(2, index);
  std::vector<JsonRow> out;
  GL_ASSIGN(const bool more, read_page(st, page, [&](const Stmt& row) {
              out.push_back({row.i64(0), static_cast<int>(row.i64(1)), cell(row, 2), cell(row, 3)});
              return out.back().json.size() + out.back().label.size() + 16;
            }));
  if (end) *end = {more, out.empty() ? 0 : out.back().index};
  return out;
}

Result<TableData> TableStore::query(const std::string& sql) {
  GL_ASSIGN(auto rd, db_.read());
  // Not cached: ad-hoc statements would fill the cache.
  sqlite3_stmt* raw = nullptr;
  if (sqlite3_prepare_v2(rd.db().raw(), sql.c_str(), -1, &raw, nullptr) != SQLITE_OK)
    return rd.db().error("prepare '" + sql + "'");
  TableData t;
  Status failed;
  {
    Stmt st(raw, rd.db().raw());
    for (int c = 0; c < st.columns(); ++c) t.columns.push_back(st.column_name(c));
    for (;;) {
      auto row = st.step();
      if (!row.ok()) {
        failed = row.status();
        break;
      }
      if (!*row) break;
      std::vector<std::string> cells;
      for (int c = 0; c < st.columns(); ++c) cells.push_back(cell(st, c));
      t.rows.push_back(std::move(cells));
    }
  }  // the Stmt resets the statement here; only then may it be finalized
  sqlite3_finalize(raw);
  if (!failed.ok()) return failed;
  return t;
}

Result<std::optional<std::pair<std::int64_t, std::string>>> TableStore::checkpoint_of(std::int64_t job_id) {
  GL_ASSIGN(auto rd, db_.read());
  GL_ASSIGN(Stmt st, rd.db().prepare("SELECT next_index, data FROM checkpoints WHERE job_id = ?"));
  GL_ASSIGN(bool row, st.bind(1, job_id).step());
  using R = std::optional<std::pair<std::int64_t, std::string>>;
  if (!row) return R();
  return R(std::make_pair(st.i64(0), st.blob(1)));
}
}  // namespace granlab::server
