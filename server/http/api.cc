// The JSON API, /api/v1/... (documented in server/README.md, Dashboard).
#include "server/http/api.h"

#include <charconv>
#include <memory>

#include "server/http/csv.h"
#include "server/http/params.h"
#include "server/queue.h"
#include "server/tables.h"

namespace granlab::server::http {
namespace {

constexpr int kListDefault = 100, kListMax = 1000;      // sweeps, jobs
constexpr int kRowsDefault = 500, kRowsMax = 5000;      // states, cycles
constexpr int kCsvChunk = 1000;                         // rows per read while streaming CSV

std::int64_t path_id(const Request& req, int group, const char* what) {
  const std::string& s = req.matches[group];
  std::int64_t v = 0;
  auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || v <= 0) throw HttpError(404, std::string(what) + " " + s + " does not exist");
  return v;
}

void send_json(Response& res, const Json& j) { res.set_content(j.dump(), "application/json"); }

Json page_json(const Page& p) {
  Json o = Json::object();
  o["columns"] = p.columns;
  o["items"] = p.items;
  o["next_page_token"] = p.next_page_token.empty() ? Json(nullptr) : Json(p.next_page_token);
  return o;
}

// CSV is the whole (filtered) table, streamed: a page query per chunk, each
// on a freshly leased connection, so a slow reader holds neither a read
// transaction nor more than one chunk in memory.
void send_csv(Context& ctx, Response& res, const std::string& filename,
              std::function<Page(Db&, const std::string& token)> fetch) {
  struct State {
    std::string token;  // "": the first page
    bool header = false, done = false;
  };
  auto st = std::make_shared<State>();
  res.set_header("Content-Disposition", "attachment; filename=\"" + filename + "\"");
  res.set_stream(
      [&ctx, st, fetch]() {
        Chunk c;
        if (st->done) {
          c.last = true;
          return c;
        }
        Page p;
        try {
          auto conn = ctx.db();
          p = fetch(conn.db(), st->token);
        } catch (const std::exception&) {
          c.failed = true;  // the client sees a truncated transfer, not a short table
          return c;
        }
        if (!st->header) {
          c.data += csv_line(p.columns);
          st->header = true;
        }
        for (const auto& row : p.items) c.data += csv_row(p.columns, row);
        st->token = p.next_page_token;
        if (st->token.empty()) st->done = c.last = true;
        return c;
      },
      "text/csv");
}

// Reject `limit` / `page_token` with format=csv: CSV is always the whole table.
void csv_takes_no_paging(const Params& p) {
  if (p.text("limit")) throw HttpError(400, "limit: not with format=csv (CSV is the whole table)", "limit");
  if (p.text("page_token")) throw HttpError(400, "page_token: not with format=csv (CSV is the whole table)", "page_token");
}

JobQuery job_filters(const Params& p) {
  JobQuery q;
  q.mu = p.number("mu");
  q.polydispersity = p.number("polydispersity");
  if (auto d = p.number("delta")) q.polydispersity = d;
  q.angularity = p.number("angularity");
  if (auto b = p.number("beta")) q.angularity = b;
  q.rotation = p.boolean("rotation");
  q.status = p.status("status");
  return q;
}

// A listing: with format=csv every row as CSV, fetched in chunks, else one
// JSON page (limit, page_token). list(db, q) is the store's query.
template <class Query, class List>
void send_list(Context& ctx, const Params& p, Response& res, Query q, const std::string& csv_name, List list) {
  if (p.csv()) {
    csv_takes_no_paging(p);
    q.limit = kCsvChunk;
    send_csv(ctx, res, csv_name, [q, list](Db& db, const std::string& token) mutable {
      q.after = token.empty() ? Cursor{0} : *parse_cursor(token, false);
      return take(list(db, q));
    });
    return;
  }
  q.limit = p.limit(kListDefault, kListMax);
  q.after = p.page_token(false);
  auto conn = ctx.db();
  send_json(res, page_json(take(list(conn.db(), q))));
}

#define GL_JOB_PARAMS "mu", "polydispersity", "delta", "angularity", "beta", "rotation", "status", \
                      "limit", "page_token", "format"

void jobs(Context& ctx, const Request& req, Response& res, std::int64_t sweep_id) {
  const Identity who = ctx.identify(req);
  Params p(req, {GL_JOB_PARAMS, "sweep_id"});
  JobQuery q = job_filters(p);
  q.sweep_id = sweep_id;
  if (sweep_id == 0) {
    if (auto s = p.integer("sweep_id", 1, INT64_MAX)) q.sweep_id = *s;
  } else if (p.text("sweep_id")) {
    throw HttpError(400, "sweep_id: already in the path", "sweep_id");
  }
  if (q.sweep_id > 0) ctx.visible_sweep(who, q.sweep_id);
  else if (!who.is_admin()) q.owner_id = who.user_id;
  send_list(ctx, p, res, q, q.sweep_id ? "sweep-" + std::to_string(q.sweep_id) + "-jobs.csv" : "jobs.csv",
            [](Db& db, const JobQuery& q) { return list_jobs(db, q); });
}

// A row query's position from its page token. Within one job the token is
// the index alone; list_rows compares the index with `b`, and b = -1 starts
// before index 0.
Cursor after_of(const std::string& token, bool two_part) {
  if (token.empty()) return Cursor{0, -1};
  Cursor c = *parse_cursor(token, two_part);
  return two_part ? c : Cursor{0, c.a};
}

void rows(Context& ctx, const Request& req, Response& res, std::int64_t job_id,
          std::int64_t sweep_id, const std::string& kind) {
  const Identity who = ctx.identify(req);
  Params p(req, {"cycle", "limit", "page_token", "format"});
  if (job_id) ctx.visible_job(who, job_id);
  else ctx.visible_sweep(who, sweep_id);
  RowQuery q;
  q.kind = kind;
  q.job_id = job_id;
  q.sweep_id = sweep_id;
  if (auto c = p.integer("cycle", 0, 1000000)) q.cycle = static_cast<int>(*c);
  const bool two_part = job_id == 0;
  if (p.csv()) {
    csv_takes_no_paging(p);
    q.limit = kCsvChunk;
    const std::string name = (job_id ? "job-" + std::to_string(job_id) : "sweep-" + std::to_string(sweep_id)) + "-" +
                             kind + ".csv";
    send_csv(ctx, res, name,
             [q, two_part](Db& db, const std::string& token) mutable {
               q.after = after_of(token, two_part);
               return take(list_rows(db, q));
             });
    return;
  }
  q.limit = p.limit(kRowsDefault, kRowsMax);
  const auto tok = p.text("page_token");
  p.page_token(two_part);  // validates the token's form
  q.after = after_of(tok.value_or(""), two_part);
  auto conn = ctx.db();
  send_json(res, page_json(take(list_rows(conn.db(), q))));
}

// The CLI's typing of GetTable cells (client/table_format.cc format_json).
Json typed_cell(const std::string& cell) {
  if (cell.empty()) return nullptr;
  if (cell == "true" || cell == "false") return cell == "true";
  std::int64_t i = 0;
  if (cell.find_first_of(".eEnN") == std::string::npos) {
    auto r = std::from_chars(cell.data(), cell.data() + cell.size(), i);
    if (r.ec == std::errc() && r.ptr == cell.data() + cell.size()) return i;
  }
  double d = 0;
  auto r = std::from_chars(cell.data(), cell.data() + cell.size(), d);
  if (r.ec == std::errc() && r.ptr == cell.data() + cell.size()) return d;
  return cell;
}

// mohr / bulk: one row per parameter point, computed by server/tables.cc as
// for `granlab table` (small: a sweep has at most --max-jobs-per-sweep points).
void summary(Context& ctx, const Request& req, Response& res, std::int64_t sweep_id,
             const std::string& table) {
  const Identity who = ctx.identify(req);
  Params p(req, {"mu", "polydispersity", "delta", "angularity", "beta", "rotation", "format"});
  const JobQuery f = job_filters(p);
  ctx.visible_sweep(who, sweep_id);
  TableData t = take(build_table(ctx.store, table, sweep_id, 0));
  Page page;
  page.columns = t.columns;
  auto near = [](const Json& v, const std::optional<double>& want) {
    return !want || (v.is_number() && std::abs(v.get<double>() - *want) <= 1e-9 * std::max(1.0, std::abs(*want)));
  };
  for (const auto& r : t.rows) {
    Json o = Json::object();
    for (size_t c = 0; c < t.columns.size(); ++c) o[t.columns[c]] = typed_cell(c < r.size() ? r[c] : "");
    if (!near(o["mu"], f.mu) || !near(o["polydispersity"], f.polydispersity) || !near(o["angularity"], f.angularity))
      continue;
    if (f.rotation && o["rotation"] != Json(*f.rotation)) continue;
    page.items.push_back(std::move(o));
  }
  if (p.csv()) {
    res.set_header("Content-Disposition", "attachment; filename=\"sweep-" + std::to_string(sweep_id) + "-" + table +
                                              ".csv\"");
    std::string out = csv_line(page.columns);
    for (const auto& r : page.items) out += csv_row(page.columns, r);
    res.set_content(out, "text/csv");
    return;
  }
  send_json(res, page_json(page));
}

// The server's load (granlab-server's 'load:' line), to admins only.
void server_load(Context& ctx, const Request& req, Response& res) {
  Params p(req, {});
  const Identity who = ctx.identify(req);
  if (!who.is_admin()) throw HttpError(403, "the server's load concerns every user's jobs: admins only");
  if (!ctx.activity) throw HttpError(404, "no gRPC server in this process");
  auto v = ctx.activity->view(ctx.store, granlab::server::wall_clock());
  if (!v.ok()) throw HttpError(503, "store: " + v.status().message());
  Json o = Json::object();
  o["window_s"] = v->window_s;
  o["workers"] = v->workers;
  o["queued"] = v->queued;
  o["running"] = v->running;
  o["rows_per_s"] = v->rows_per_s;
  o["batches_per_s"] = v->batches_per_s;
  o["commits_per_s"] = v->commits_per_s;
  o["rows_per_commit"] = v->rows_per_commit;
  o["commit_mean_ms"] = v->commit_mean_ms;
  o["commit_max_ms"] = v->commit_max_ms;
  o["writer_busy"] = v->writer_busy;
  o["rows_total"] = v->rows_total;
  send_json(res, o);
}

}  // namespace

void add_api_routes(Router& srv, Context& ctx, const Wrap& wrap) {
  srv.get("/api/v1/whoami", wrap([&](const Request& req, Response& res) {
    Params p(req, {});
    const Identity who = ctx.identify(req);
    send_json(res, Json{{"user", who.name}, {"role", role_name(who.role)}, {"tokens_required", ctx.tokens_required}});
  }));
  srv.get("/api/v1/server", wrap([&](const Request& req, Response& res) { server_load(ctx, req, res); }));
  srv.get("/api/v1/sweeps", wrap([&](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    Params p(req, {"limit", "page_token", "format"});
    SweepQuery q;
    if (!who.is_admin()) q.owner_id = who.user_id;
    send_list(ctx, p, res, q, "sweeps.csv", [](Db& db, const SweepQuery& q) { return list_sweeps(db, q); });
  }));
  srv.get(R"(/api/v1/sweeps/(\d+))", wrap([&](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    Params p(req, {});
    send_json(res, ctx.visible_sweep(who, path_id(req, 1, "sweep")));
  }));
  srv.get(R"(/api/v1/sweeps/(\d+)/jobs)", wrap([&](const Request& req, Response& res) {
    jobs(ctx, req, res, path_id(req, 1, "sweep"));
  }));
  srv.get(R"(/api/v1/sweeps/(\d+)/(mohr|bulk))", wrap([&](const Request& req, Response& res) {
    summary(ctx, req, res, path_id(req, 1, "sweep"), req.matches[2]);
  }));
  srv.get(R"(/api/v1/sweeps/(\d+)/(states|cycles))", wrap([&](const Request& req, Response& res) {
    rows(ctx, req, res, 0, path_id(req, 1, "sweep"), req.matches[2]);
  }));
  srv.get("/api/v1/jobs", wrap([&](const Request& req, Response& res) { jobs(ctx, req, res, 0); }));
  srv.get(R"(/api/v1/jobs/(\d+))", wrap([&](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    Params p(req, {});
    send_json(res, ctx.visible_job(who, path_id(req, 1, "job")));
  }));
  srv.get(R"(/api/v1/jobs/(\d+)/(states|cycles))", wrap([&](const Request& req, Response& res) {
    rows(ctx, req, res, path_id(req, 1, "job"), 0, req.matches[2]);
  }));
  srv.get(R"(/api/v1/jobs/(\d+)/snapshots)", wrap([&](const Request& req, Response& res) {
    const Identity who = ctx.identify(req);
    Params p(req, {});
    const std::int64_t id = path_id(req, 1, "job");
    ctx.visible_job(who, id);
    auto conn = ctx.db();
    send_json(res, page_json(take(list_snapshots(conn.db(), id))));
  }));
  // One reported row, whole (the worker's JSON: a state's angle counts, a
  // cycle's K curve, a snapshot's grains and contacts).
  srv.get(R"(/api/v1/jobs/(\d+)/(states|cycles|snapshots)/(\d+))",
          wrap([&](const Request& req, Response& res) {
            const Identity who = ctx.identify(req);
            Params p(req, {});
            const std::int64_t id = path_id(req, 1, "job");
            const std::string kind = req.matches[2];
            ctx.visible_job(who, id);
            std::int64_t key = -1;
            const std::string& s = req.matches[3];
            if (std::from_chars(s.data(), s.data() + s.size(), key).ec != std::errc()) key = -1;
            auto conn = ctx.db();
            auto row = take(row_json(conn.db(), kind, id, key));
            if (!row)
              throw HttpError(404, "job " + std::to_string(id) + " has no " +
                                       (kind == "cycles" ? "cycle " : kind == "states" ? "state " : "snapshot of state ") +
                                       s);
            res.set_content(*row, "application/json");
          }));
}

}  // namespace granlab::server::http
