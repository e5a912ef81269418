#include "server/http/queries.h"

#include "server/schema.h"

#include <google/protobuf/util/json_util.h>

#include <cctype>
#include <charconv>
#include <functional>
#include <initializer_list>
#include <set>

#include "common/remaining_time.h"
#include "granlab.pb.h"
#include "proto/plain_json.h"
#include "server/schema.h"
#include "server/store.h"

namespace granlab::server::http {
namespace {

bool parse_i64(std::string_view s, std::int64_t& v) {
  if (s.empty()) return false;
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

// Columns the store keeps as 0/1 integers but the CLI prints as booleans.
const std::set<std::string>& bool_columns() {
  static const std::set<std::string> k = {"rotation", "converged", "complete", "stationary", "until_stationary"};
  return k;
}

Json cell_json(const Stmt& st, int c, const std::string& name) {
  switch (st.type(c)) {
    case SQLITE_NULL: return nullptr;
    case SQLITE_INTEGER:
      if (bool_columns().count(name)) return st.i64(c) != 0;
      return st.i64(c);
    case SQLITE_FLOAT: return st.f64(c);
    default: return st.text(c);
  }
}

// Runs `st` and appends up to `limit` rows as objects; the page token is the
// key of the last row when a further row exists (one row more is read).
Result<Page> run_page(Stmt& st, int limit, const std::function<Cursor(const Stmt&)>& key) {
  Page p;
  for (int c = 0; c < st.columns(); ++c) p.columns.push_back(st.column_name(c));
  Cursor last;
  int n = 0;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    if (n == limit) {
      p.next_page_token = last.text();
      break;
    }
    Json o = Json::object();
    for (int c = 0; c < st.columns(); ++c) o[p.columns[c]] = cell_json(st, c, p.columns[c]);
    p.items.push_back(std::move(o));
    last = key(st);
    ++n;
  }
  return p;
}

// The stored spec through the proto, printed as the CLI prints it (every
// field, defaults included).
Json spec_json(const std::string& stored) {
  granlab::v1::SweepSpec spec;
  google::protobuf::util::JsonParseOptions in;
  in.ignore_unknown_fields = true;
  if (!google::protobuf::util::JsonStringToMessage(stored, &spec, in).ok()) return nullptr;
  return granlab::v1::plain_json(spec);
}

constexpr const char* kSweepSelect =
    "SELECT s.id, s.name, u.name, s.owner_id, s.spec_json, s.created_at, COUNT(sj.job_id), "
    "COALESCE(SUM(j.status = 'queued'), 0), COALESCE(SUM(j.status = 'running'), 0), "
    "COALESCE(SUM(j.status = 'done'), 0), COALESCE(SUM(j.status = 'failed'), 0), "
    "COALESCE(SUM(j.status = 'cancelled'), 0) "
    "FROM sweeps s JOIN users u ON u.id = s.owner_id "
    "LEFT JOIN sweep_jobs sj ON sj.sweep_id = s.id LEFT JOIN jobs j ON j.id = sj.job_id ";

// A key of a result object and the column it is copied from as it is
// (integer or text); keys go in in this order (Json keeps it).
struct Column {
  const char* key;
  int col;
  bool text = false;
};

void copy_columns(Json& o, const Stmt& st, std::initializer_list<Column> cols) {
  for (const Column& c : cols) {
    if (c.text) o[c.key] = st.text(c.col);
    else o[c.key] = st.i64(c.col);
  }
}

Json sweep_object(const Stmt& st) {
  Json o = Json::object();
  copy_columns(o, st, {{"id", 0}, {"name", 1, true}, {"owner", 2, true}, {"jobs", 6}, {"queued", 7}, {"running", 8},
                       {"done", 9}, {"failed", 10}, {"cancelled", 11}, {"created_at", 5, true}});
  o["spec"] = spec_json(st.text(4));
  return o;
}

// Job columns; the context sweep is bound as ?10 (0: the job's first sweep
// among those of the owner bound as ?11, any owner if 0 or unbound), so a
// user never sees the id of another user's sweep that shares the job.
constexpr const char* kJobSelect =
    "SELECT j.id, COALESCE(NULLIF(?10, 0), (SELECT MIN(sj.sweep_id) FROM sweep_jobs sj JOIN sweeps s ON "
    "s.id = sj.sweep_id WHERE sj.job_id = j.id AND (IFNULL(?11, 0) = 0 OR s.owner_id = ?11)), 0), "
    "j.scene_json, j.scene_hash, j.seed, j.status, j.attempts, j.worker_host, j.states_done, j.last_cycle, "
    "j.cycles_planned, j.error, j.last_eps_yy, j.last_sigma_yy_mpa, j.code_version, j.state_wall_s, j.job_json, "
    "j.mu, j.polydispersity, j.angularity, j.rotation, j.until_stationary, j.states_per_cycle, j.limit_cycle, "
    "j.physics_version, j.worker_build "
    "FROM jobs j ";

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// A running job's remaining time from its stored states' wall times, as the
// gRPC side computes it (common/remaining_time.h); -1 when it cannot be told.
Result<double> running_eta(Db& db, std::int64_t id, int cycle, int cycles_planned, double states_per_cycle) {
  GL_ASSIGN(Stmt st, db.prepare("SELECT cycle, wall_s FROM states WHERE job_id = ? AND cycle >= ? ORDER BY idx"));
  st.bind(1, id).bind(2, static_cast<std::int64_t>(cycle - 1));
  RunWalls w;
  w.cycles_planned = cycles_planned;
  w.states_per_cycle = states_per_cycle;
  w.cycle = cycle;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    (st.i64(0) == cycle ? w.current : w.previous).push_back(st.f64(1));
  }
  return remaining_wall_s(w);
}

Result<Json> job_object(Db& db, const Stmt& st, bool with_eta) {
  Json o = Json::object();
  const std::string status = st.text(5);
  copy_columns(o, st, {{"id", 0}, {"sweep_id", 1}});
  Json scene = Json::parse(st.text(2), nullptr, false);
  o["scene_json"] = scene.is_discarded() ? Json(st.text(2)) : scene;
  copy_columns(o, st, {{"scene_hash", 3, true}, {"seed", 4}});
  o["status"] = upper(status);
  copy_columns(o, st, {{"attempts", 6}, {"worker_host", 7, true}, {"states_done", 8}, {"cycle", 9},
                       {"cycles_planned", 10}, {"error", 11, true}});
  o["eps_yy"] = st.is_null(12) ? 0.0 : st.f64(12);
  o["sigma_yy_mpa"] = st.is_null(13) ? 0.0 : st.f64(13);
  double eta = -1, wall = st.f64(15);
  if (status == "done" || status == "failed" || status == "cancelled") eta = 0;
  if (status == "done" && !st.is_null(16)) {
    // The final job row's wall time includes deposition: the CLI shows it.
    Json j = Json::parse(st.text(16), nullptr, false);
    if (j.is_object() && j.contains("wall_s") && j["wall_s"].is_number()) wall = j["wall_s"].get<double>();
  }
  if (with_eta && status == "running" && st.i64(21) == 0 && st.i64(8) > 0) {
    GL_ASSIGN(eta, running_eta(db, st.i64(0), static_cast<int>(st.i64(9)), static_cast<int>(st.i64(10)), st.f64(22)));
  }
  o["eta_s"] = eta;
  o["code_version"] = st.text(14);
  o["wall_s"] = wall;
  o["physics_version"] = st.text(24);
  o["worker_build"] = st.text(25);
  // Not in the CLI's Job message, but the dashboard filters and groups by them.
  o["mu"] = st.f64(17);
  o["polydispersity"] = st.f64(18);
  o["angularity"] = st.f64(19);
  o["rotation"] = st.i64(20) != 0;
  o["limit_cycle"] = st.is_null(23) ? Json(nullptr) : Json(st.i64(23));  // the summary cycle when known
  return o;
}

}  // namespace

std::string Cursor::text() const { return b < 0 ? std::to_string(a) : std::to_string(a) + ":" + std::to_string(b); }

std::optional<Cursor> parse_cursor(std::string_view t, bool two_part) {
  Cursor c;
  if (two_part) {
    const auto colon = t.find(':');
    if (colon == std::string_view::npos || !parse_i64(t.substr(0, colon), c.a) || !parse_i64(t.substr(colon + 1), c.b))
      return std::nullopt;
    if (c.a < 0 || c.b < -1) return std::nullopt;
    return c;
  }
  if (!parse_i64(t, c.a) || c.a < 0) return std::nullopt;
  return c;
}

Result<Page> list_sweeps(Db& db, const SweepQuery& q) {
  std::string sql = std::string(kSweepSelect) + "WHERE s.id > ?1";
  if (q.owner_id) sql += " AND s.owner_id = ?2";
  sql += " GROUP BY s.id ORDER BY s.id LIMIT ?3";
  GL_ASSIGN(Stmt st, db.prepare(sql));
  st.bind(1, q.after.a).bind(3, static_cast<std::int64_t>(q.limit) + 1);
  if (q.owner_id) st.bind(2, *q.owner_id);
  Page p;
  p.columns = {"id", "name", "owner", "jobs", "queued", "running", "done", "failed", "cancelled", "created_at", "spec"};
  int n = 0;
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    if (n == q.limit) {
      p.next_page_token = std::to_string(p.items.back()["id"].get<std::int64_t>());
      break;
    }
    p.items.push_back(sweep_object(st));
    ++n;
  }
  return p;
}

Result<std::optional<Json>> get_sweep(Db& db, std::int64_t id) {
  GL_ASSIGN(Stmt st, db.prepare(std::string(kSweepSelect) + "WHERE s.id = ? GROUP BY s.id"));
  GL_ASSIGN(bool row, st.bind(1, id).step());
  if (!row) return std::optional<Json>();
  Json o = sweep_object(st);
  o["owner_id"] = st.i64(3);
  return std::optional<Json>(std::move(o));
}

Result<Page> list_jobs(Db& db, const JobQuery& q) {
  // Fixed parameter numbers, bound whether used or not (?10 always occurs,
  // so every lower number is in range). Parameter values compare with a
  // relative tolerance: a decimal typed in a URL and the stored value may
  // differ in the last bit after arithmetic upstream (a sweep's range).
  std::string sql = std::string(kJobSelect) + "WHERE j.id > ?1";
  if (q.sweep_id > 0) sql += " AND j.id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?2)";
  if (q.owner_id)
    sql += " AND j.id IN (SELECT sj.job_id FROM sweep_jobs sj JOIN sweeps s ON s.id = sj.sweep_id "
           "WHERE s.owner_id = ?3)";
  if (q.mu) sql += " AND ABS(j.mu - ?4) <= 1e-9 * MAX(1, ABS(?4))";
  if (q.polydispersity) sql += " AND ABS(j.polydispersity - ?5) <= 1e-9 * MAX(1, ABS(?5))";
  if (q.angularity) sql += " AND ABS(j.angularity - ?6) <= 1e-9 * MAX(1, ABS(?6))";
  if (q.rotation) sql += " AND j.rotation = ?7";
  if (q.status) sql += " AND j.status = ?8";
  sql += " ORDER BY j.id LIMIT ?9";
  GL_ASSIGN(Stmt st, db.prepare(sql));
  st.bind(1, q.after.a).bind(2, q.sweep_id).bind(3, q.owner_id.value_or(0));
  st.bind(4, q.mu.value_or(0)).bind(5, q.polydispersity.value_or(0)).bind(6, q.angularity.value_or(0));
  st.bind(7, q.rotation.value_or(false)).bind(8, q.status.value_or(""));
  st.bind(9, static_cast<std::int64_t>(q.limit) + 1).bind(10, q.sweep_id).bind(11, q.owner_id.value_or(0));
  // The rows are collected first and the ETAs (a second statement on the
  // same connection) computed after, so only one statement steps at a time.
  struct Raw {
    Json o;
    std::int64_t id;
    bool needs_eta;
    int cycle, planned;
    double spc;
  };
  std::vector<Raw> rows;
  Page p;
  p.columns = {"id", "sweep_id", "scene_json", "scene_hash", "seed", "status", "attempts", "worker_host",
               "states_done", "cycle", "cycles_planned", "error", "eps_yy", "sigma_yy_mpa", "eta_s",
               "code_version", "wall_s", "physics_version", "worker_build", "mu", "polydispersity", "angularity",
               "rotation", "limit_cycle"};
  for (;;) {
    GL_ASSIGN(bool row, st.step());
    if (!row) break;
    if (static_cast<int>(rows.size()) == q.limit) {
      p.next_page_token = std::to_string(rows.back().id);
      break;
    }
    const bool needs = st.text(5) == "running" && st.i64(21) == 0 && st.i64(8) > 0;
    Raw r{Json(), st.i64(0), needs, static_cast<int>(st.i64(9)), static_cast<int>(st.i64(10)), st.f64(22)};
    // Defer the ETA query: job_object() would run it while `st` is stepping.
    GL_ASSIGN(r.o, job_object(db, st, /*with_eta=*/false));
    rows.push_back(std::move(r));
  }
  for (Raw& r : rows) {
    if (r.needs_eta) {
      GL_ASSIGN(double eta, running_eta(db, r.id, r.cycle, r.planned, r.spc));
      r.o["eta_s"] = eta;
    }
    p.items.push_back(std::move(r.o));
  }
  return p;
}

Result<std::optional<Json>> get_job(Db& db, std::int64_t id, std::int64_t context_sweep) {
  GL_ASSIGN(Stmt st, db.prepare(std::string(kJobSelect) + "WHERE j.id = ?1"));
  st.bind(1, id).bind(10, context_sweep);
  GL_ASSIGN(bool row, st.step());
  if (!row) return std::optional<Json>();
  const bool needs = st.text(5) == "running" && st.i64(21) == 0 && st.i64(8) > 0;
  const std::int64_t jid = st.i64(0);
  const int cycle = static_cast<int>(st.i64(9)), planned = static_cast<int>(st.i64(10));
  const double spc = st.f64(22);
  GL_ASSIGN(Json o, job_object(db, st, false));
  // The ETA's statement is a different cached statement: safe while `st`
  // rests on its one row.
  if (needs) {
    GL_ASSIGN(double eta, running_eta(db, jid, cycle, planned, spc));
    o["eta_s"] = eta;
  }
  return std::optional<Json>(std::move(o));
}

Result<std::vector<std::pair<std::int64_t, std::int64_t>>> job_sweeps(Db& db, std::int64_t job_id) {
  return sweeps_of_job(db, job_id);  // the store's query, on this read-only connection
}

namespace {
// The measures the store's tables read from each row's JSON (schema.h), so
// the dashboard's rows and CSV have the columns of `granlab table`.
std::string extracts(const std::vector<const char*>& keys) {
  std::string out;
  for (const char* k : keys) out += std::string(", json_extract(s.json, '$.") + k + "') AS " + k;
  return out;
}
}  // namespace

Result<Page> list_rows(Db& db, const RowQuery& q) {
  // The columns of the GetTable "states" / "cycles" tables (store.cc
  // raw_rows), so CSV from here and from `granlab table` line up.
  const bool states = q.kind == "states";
  std::string sql;
  if (states) {
    sql =
        "SELECT s.job_id AS job_id, s.idx AS idx, s.cycle AS cycle, s.phase AS phase, j.mu AS mu, "
        "j.polydispersity AS polydispersity, j.angularity AS angularity, j.rotation AS rotation, j.seed AS seed, "
        "s.eps_yy AS eps_yy, s.sigma_yy_mpa AS sigma_yy_mpa, s.sigma_xx_mpa AS sigma_xx_mpa, "
        "s.sigma_xx_lw_mpa AS sigma_xx_lw_mpa, s.coordination AS coordination, "
        "s.coordination_no_rattlers AS coordination_no_rattlers, s.porosity AS porosity, s.entropy AS entropy, "
        "s.mean_overlap AS mean_overlap, s.max_overlap AS max_overlap, s.steps AS steps, "
        "s.converged AS converged, s.wall_s AS wall_s" + extracts(state_json_columns()) +
        " FROM states s JOIN jobs j ON j.id = s.job_id WHERE ";
  } else {
    sql =
        "SELECT s.job_id AS job_id, s.cycle AS cycle, j.mu AS mu, j.polydispersity AS polydispersity, "
        "j.angularity AS angularity, j.rotation AS rotation, j.seed AS seed, s.mu_m AS mu_m, "
        "s.cohesion_mpa AS cohesion_mpa, s.mu_m_c0 AS mu_m_c0, s.k_final_mpa AS k_final_mpa, s.k0_mpa AS k0_mpa, "
        "s.a_mpa AS a_mpa, s.alpha AS alpha, s.coordination AS coordination, s.porosity AS porosity, "
        "s.entropy AS entropy, s.complete AS complete, s.stationary AS stationary" + extracts(cycle_json_columns()) +
        " FROM cycles s JOIN jobs j ON j.id = s.job_id WHERE ";
  }
  const char* key = states ? "s.idx" : "s.cycle";
  if (q.job_id > 0) {
    sql += std::string("s.job_id = ?1 AND ") + key + " > ?3";
  } else {
    sql += std::string("s.job_id IN (SELECT job_id FROM sweep_jobs WHERE sweep_id = ?2) AND (s.job_id, ") + key +
           ") > (?1, ?3)";
  }
  if (q.cycle) sql += " AND s.cycle = ?4";
  sql += std::string(" ORDER BY s.job_id, ") + key + " LIMIT ?5";
  GL_ASSIGN(Stmt st, db.prepare(sql));
  st.bind(1, q.job_id > 0 ? q.job_id : q.after.a).bind(2, q.sweep_id).bind(3, q.after.b);
  st.bind(4, static_cast<std::int64_t>(q.cycle.value_or(0))).bind(5, static_cast<std::int64_t>(q.limit) + 1);
  const bool two_part = q.job_id == 0;
  return run_page(st, q.limit, [two_part](const Stmt& s) {
    return two_part ? Cursor{s.i64(0), s.i64(1)} : Cursor{s.i64(1)};
  });
}

Result<Page> list_snapshots(Db& db, std::int64_t job_id) {
  GL_ASSIGN(Stmt st, db.prepare("SELECT idx AS \"index\", cycle, label FROM snapshots WHERE job_id = ? ORDER BY idx"));
  st.bind(1, job_id);
  // A job has a few snapshots per cycle: one page holds them all.
  return run_page(st, 1 << 20, [](const Stmt& s) { return Cursor{s.i64(0)}; });
}

Result<std::optional<std::string>> row_json(Db& db, const std::string& kind, std::int64_t job_id, std::int64_t key) {
  const char* sql = kind == "states"   ? "SELECT json FROM states WHERE job_id = ? AND idx = ?"
                    : kind == "cycles" ? "SELECT json FROM cycles WHERE job_id = ? AND cycle = ?"
                                       : "SELECT json FROM snapshots WHERE job_id = ? AND idx = ?";
  GL_ASSIGN(Stmt st, db.prepare(sql));
  GL_ASSIGN(bool row, st.bind(1, job_id).bind(2, key).step());
  if (!row) return std::optional<std::string>();
  return std::optional<std::string>(st.text(0));
}

}  // namespace granlab::server::http
