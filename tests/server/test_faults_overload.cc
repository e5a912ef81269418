// Overload on a real granlab-server process (loopback), for a bounded time:
// 16 client threads submit sweeps and watch them, 16 worker threads (each
// its own connection) lease jobs and report rows as fast as the server
// answers, with real state rows. Then the server is SIGKILLed, not stopped:
// every row the server acknowledged must be in the database (each report is
// committed with synchronous=FULL before the answer). Beyond capacity the
// server refuses cleanly: the Watch streams past --max-watches get
// RESOURCE_EXHAUSTED, a report is either acknowledged or retried, never
// dropped. Throughput figures are printed, not asserted; the benchmark with
// more load is granlab-service-bench (server/bench).
#include <gtest/gtest.h>

#include <atomic>
#include <mutex>
#include <set>

#include "fault_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using namespace testing;

// What the load threads share: the stop flag, the counts, the acknowledged rows.
struct Load {
  std::atomic<bool> stop{false};
  std::atomic<int> watches_ok{0}, watches_refused{0}, submits{0}, other_errors{0};
  std::mutex mu;
  std::set<std::pair<std::int64_t, std::int64_t>> acked;  // (job, state index)
  std::vector<double> report_ms;
  std::string first_error;

  void note_error(const std::string& what, const grpc::Status& s) {
    ++other_errors;
    std::lock_guard lk(mu);
    if (first_error.empty()) first_error = what + ": " + std::to_string(s.error_code()) + " " + s.error_message();
  }

  // A user submitting one-job sweeps and watching each for a moment.
  void client(const std::string& addr, int c) {
    auto ch = grpc::CreateCustomChannel(addr, grpc::InsecureChannelCredentials(), [&] {
      grpc::ChannelArguments a;
      a.SetInt("grpc.client_idle_timeout_ms", 60000);
      a.SetString("grpc.channel_id", "client" + std::to_string(c));  // own connection per thread
      return a;
    }());
    auto user = v1::Granlab::NewStub(ch);
    int k = 0;
    while (!stop) {
      v1::SubmitSweepResponse r;
      auto req = tiny_sweep("load", 1, 1, 1000 + c * 1000 + k++ % 900);
      grpc::Status s = user->SubmitSweep(LiveServer::ctx().get(), req, &r);
      if (!s.ok()) {
        note_error("SubmitSweep", s);
        continue;
      }
      ++submits;
      // Watch it for a moment: the stream stays open (nobody runs load jobs).
      v1::WatchRequest w;
      w.set_sweep_id(r.sweep_id());
      auto ctx = LiveServer::ctx("", 0.7);
      auto reader = user->Watch(ctx.get(), w);
      v1::WatchEvent ev;
      bool got = false;
      while (reader->Read(&ev)) got = true;
      const grpc::Status ws = reader->Finish();
      if (got) ++watches_ok;
      else if (ws.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) ++watches_refused;
      else if (ws.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED) note_error("Watch", ws);
    }
  }

  // A worker reporting states of the job it leases until stop, as the real
  // worker does: retried until acknowledged, never a row skipped.
  void worker(const std::string& addr, int w) {
    grpc::ChannelArguments a;
    a.SetString("grpc.channel_id", "worker" + std::to_string(w));
    auto stub = v1::Worker::NewStub(grpc::CreateCustomChannel(addr, grpc::InsecureChannelCredentials(), a));
    v1::LeaseResponse lease;
    while (!stop && !lease.has_job()) {
      v1::LeaseRequest lr = testing::worker_lease();
      lr.set_worker_id("load-" + std::to_string(w));
      grpc::Status s = stub->Lease(LiveServer::ctx().get(), lr, &lease);
      if (!s.ok()) note_error("Lease", s);
    }
    for (std::int64_t i = 0; !stop && lease.has_job(); ++i) {
      v1::ReportRequest r;
      r.set_job_id(lease.job_id());
      r.set_lease_id(lease.lease_id());
      r.set_kind(v1::ReportRequest::STATE);
      r.set_index(i);
      r.set_json(state_json(i));
      v1::ReportResponse resp;
      for (;;) {  // as the real worker: retry until acknowledged, never skip a row
        const auto t0 = Clock::now();
        grpc::Status s = stub->Report(LiveServer::ctx().get(), r, &resp);
        if (s.ok()) {
          std::lock_guard lk(mu);
          acked.insert({lease.job_id(), i});
          report_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
          break;
        }
        if (s.error_code() != grpc::StatusCode::UNAVAILABLE &&
            s.error_code() != grpc::StatusCode::RESOURCE_EXHAUSTED &&
            s.error_code() != grpc::StatusCode::DEADLINE_EXCEEDED) {
          note_error("Report", s);
          return;
        }
        if (stop) return;
      }
    }
  }
};

// Past capacity for watches: hold max_watches streams open, then more.
void expect_extra_watches_refused(const std::string& addr, int max_watches) {
  auto user = user_stub(addr);
  std::vector<std::unique_ptr<grpc::ClientContext>> ctxs;
  std::vector<std::unique_ptr<grpc::ClientReader<v1::WatchEvent>>> readers;
  v1::WatchRequest w;
  w.set_sweep_id(1);
  int refused = 0;
  for (int i = 0; i < max_watches + 4; ++i) {
    ctxs.push_back(LiveServer::ctx("", 10));
    readers.push_back(user->Watch(ctxs.back().get(), w));
    v1::WatchEvent ev;
    if (!readers.back()->Read(&ev)) {
      const grpc::Status s = readers.back()->Finish();
      EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
      EXPECT_NE(s.error_message().find("--max-watches"), std::string::npos) << s.error_message();
      ++refused;
      readers.pop_back();
      ctxs.pop_back();
    }
  }
  EXPECT_GE(refused, 4) << "the streams past --max-watches were not refused";
  for (auto& c : ctxs) c->TryCancel();
  for (auto& r : readers) (void)r->Finish();
}

// Acknowledged rows not in the database.
std::int64_t missing_rows(const std::string& db, const std::set<std::pair<std::int64_t, std::int64_t>>& acked) {
  std::int64_t missing = 0;
  std::map<std::int64_t, std::int64_t> per_job;
  for (const auto& [job, idx] : acked) per_job[job] = std::max(per_job[job], idx + 1);
  for (const auto& [job, n] : per_job) {
    const auto got = sql_rows(db, "SELECT idx FROM states WHERE job_id = " + std::to_string(job) + " ORDER BY idx");
    std::set<std::int64_t> have;
    for (const auto& r : got) have.insert(std::atoll(r[0].c_str()));
    for (const auto& [j, i] : acked)
      if (j == job && !have.count(i)) ++missing;
  }
  return missing;
}

TEST(FaultsOverload, EveryAcknowledgedRowSurvivesASigkillAndExtraWatchesAreRefused) {
  TempDir dir;
  const std::string db = dir.file("load.db");
  constexpr int kMaxWatches = 12;
  ServerProc server(dir, db, 0, {"--max-watches", std::to_string(kMaxWatches), "--lease-seconds", "60"}, "a");
  ASSERT_GT(server.port(), 0) << server.log();
  const std::string addr = server.address();

  constexpr int kClients = 16, kWorkers = 16;
  constexpr double kSeconds = 4;
  Load load;

  // Queue enough jobs for every worker thread.
  {
    auto user = user_stub(addr);
    v1::SubmitSweepResponse r;
    auto req = tiny_sweep("preload", 64, 1, 1);
    ASSERT_TRUE(user->SubmitSweep(LiveServer::ctx().get(), req, &r).ok());
  }
  const auto t_start = Clock::now();
  std::vector<std::thread> th;
  for (int c = 0; c < kClients; ++c) th.emplace_back([&, c] { load.client(addr, c); });
  for (int w = 0; w < kWorkers; ++w) th.emplace_back([&, w] { load.worker(addr, w); });
  std::this_thread::sleep_for(std::chrono::duration<double>(kSeconds));
  expect_extra_watches_refused(addr, kMaxWatches);
  load.stop = true;
  for (auto& t : th) t.join();
  const double elapsed = std::chrono::duration<double>(Clock::now() - t_start).count();
  server.proc().kill9();  // no clean shutdown: what was acknowledged must already be on disk

  EXPECT_EQ(load.other_errors.load(), 0) << load.first_error;
  EXPECT_GT(load.acked.size(), 0u);
  EXPECT_EQ(missing_rows(db, load.acked), 0) << "acknowledged rows lost";
  EXPECT_EQ(sql_one(db, "PRAGMA integrity_check"), "ok");
  std::vector<double>& report_ms = load.report_ms;
  std::sort(report_ms.begin(), report_ms.end());
  const auto pct = [&](double p) {
    return report_ms.empty() ? 0.0 : report_ms[std::min(report_ms.size() - 1, static_cast<size_t>(p * report_ms.size()))];
  };
  std::printf("[faults] overload %.0f s, %d clients + %d workers: %zu rows acknowledged (%.0f rows/s), report p50 "
              "%.2f ms p99 %.2f ms, %d sweeps submitted, %d watches served, %d refused (RESOURCE_EXHAUSTED), "
              "0 rows lost after SIGKILL\n",
              elapsed, kClients, kWorkers, load.acked.size(), static_cast<double>(load.acked.size()) / elapsed,
              pct(0.5), pct(0.99), load.submits.load(), load.watches_ok.load(), load.watches_refused.load());
}

}  // namespace
}  // namespace granlab::server
