#include "server/tables.h"

#include <charconv>
#include <cmath>
#include <iterator>
#include <map>
#include <tuple>

namespace granlab::server {

std::string fmt_double(double v) {
  char buf[32];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

namespace {

struct Stat {
  double sum = 0, sum2 = 0;
  int n = 0;
  void add(const std::optional<double>& v) {
    if (!v) return;
    sum += *v;
    sum2 += *v * *v;
    ++n;
  }
  std::string mean() const { return n ? fmt_double(sum / n) : ""; }
  std::string stddev() const {
    if (n < 2) return "";
    const double m = sum / n;
    return fmt_double(std::sqrt(std::max(0.0, (sum2 - n * m * m) / (n - 1))));
  }
};

// Quantities in the order of the contract; member pointers into JobSummary.
using Q = std::optional<double> JobSummary::*;
struct Quantity {
  const char* name;
  Q member;
};
const Quantity kQuantities[] = {{"mu_m", &JobSummary::mu_m},
                                {"cohesion_mpa", &JobSummary::cohesion_mpa},
                                {"k_final_mpa", &JobSummary::k_final_mpa},
                                {"alpha", &JobSummary::alpha},
                                {"coordination", &JobSummary::coordination},
                                {"porosity", &JobSummary::porosity},
                                {"entropy", &JobSummary::entropy},
                                {"limit_cycle", &JobSummary::limit_cycle},
                                {"a_c", &JobSummary::a_c},
                                {"a_n", &JobSummary::a_n},
                                {"a_t", &JobSummary::a_t}};
constexpr int kNq = std::size(kQuantities);
// The Mohr table leads with mu_M and cohesion, the bulk table with K and alpha.
constexpr int kMohrOrder[kNq] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
constexpr int kBulkOrder[kNq] = {2, 3, 0, 1, 4, 5, 6, 7, 8, 9, 10};

Result<TableData> summary(Store& store, bool mohr, std::int64_t sweep_id, std::int64_t job_id) {
  auto rows = store.tables().job_summaries(sweep_id, job_id);
  if (!rows.ok()) return rows.status();
  Quantity qs[kNq];
  for (int q = 0; q < kNq; ++q) qs[q] = kQuantities[(mohr ? kMohrOrder : kBulkOrder)[q]];
  struct Point {
    int total = 0, done = 0;
    Stat stats[kNq];
  };
  using Key = std::tuple<double, double, double, bool>;
  std::map<Key, Point> points;
  for (const JobSummary& s : *rows) {
    Point& p = points[Key{s.mu, s.polydispersity, s.angularity, s.rotation}];
    ++p.total;
    if (s.status != JobState::kDone) continue;  // running jobs' numbers are not final
    ++p.done;
    for (int q = 0; q < kNq; ++q) p.stats[q].add(s.*(qs[q].member));
  }
  TableData t;
  t.columns = {"mu", "polydispersity", "angularity", "rotation", "jobs_done", "jobs_total"};
  for (int q = 0; q < kNq; ++q) {
    t.columns.push_back(std::string(qs[q].name) + "_mean");
    t.columns.push_back(std::string(qs[q].name) + "_std");
  }
  for (const auto& [k, p] : points) {
    std::vector<std::string> r = {fmt_double(std::get<0>(k)),           fmt_double(std::get<1>(k)),
                                  fmt_double(std::get<2>(k)),           std::get<3>(k) ? "true" : "false",
                                  std::to_string(p.done), std::to_string(p.total)};
    for (int q = 0; q < kNq; ++q) {
      r.push_back(p.stats[q].mean());
      r.push_back(p.stats[q].stddev());
    }
    t.rows.push_back(std::move(r));
  }
  return t;
}

}  // namespace

Result<TableData> build_table(Store& store, const std::string& table, std::int64_t sweep_id, std::int64_t job_id,
                              const PageRequest& page) {
  if (table == "mohr") return summary(store, true, sweep_id, job_id);
  if (table == "bulk") return summary(store, false, sweep_id, job_id);
  if (table == "cycles" || table == "states") return store.tables().raw_rows(table, sweep_id, job_id, page);
  return Status::InvalidArgument("table = '" + table + "': must be one of " + kTableNames);
}

}  // namespace granlab::server
