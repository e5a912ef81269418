// The store tests' fixture: a store with a hand-moved clock, a queue, and
// jobs of the tiny scene (test_store.cc, test_store_leases.cc).
#pragma once

#include <nlohmann/json.hpp>

#include "dem/scene.h"
#include "server/queue.h"
#include "server/records.h"
#include "server/store.h"
#include "server_test_util.h"

namespace granlab::server::testing {

// Jobs for the store tests: distinct seeds of the tiny scene.
inline std::vector<NewJob> make_jobs(int n, int first_seed = 1) {
  std::vector<NewJob> out;
  for (int k = 0; k < n; ++k) {
    auto j = nlohmann::json::parse(tiny_scene());
    j["seed"] = first_seed + k;
    auto sc = Scene::from_json(j);
    EXPECT_TRUE(sc.ok()) << sc.status().ToString();
    NewJob nj;
    nj.scene_json = sc->canonical();
    nj.scene_hash = sc->hash();
    nj.seed = sc->seed;
    nj.mu = sc->mu;
    nj.polydispersity = sc->polydispersity;
    nj.angularity = sc->angularity;
    nj.rotation = sc->rotation;
    nj.cycles_planned = 1;
    nj.states_per_cycle = 10;
    out.push_back(nj);
  }
  return out;
}

// A store with a hand-moved clock, a queue, and one submitted sweep.
struct Fixture {
  TempDir dir;
  double now = 1.0e9;
  std::unique_ptr<Store> store = open_store(dir.file("s.db"), {.clock = [this] { return now; }});
  QueueOptions qopt = [] {
    QueueOptions o;
    o.lease_seconds = 30;
    o.max_attempts = 3;
    return o;
  }();
  Queue queue{*store, qopt};
  std::int64_t owner = store->tokens().local_admin()->user_id;
  int workers = 0;

  SubmitResult submit(int n, int first_seed = 1) {
    auto r = store->sweeps().submit_sweep(owner, "t", "{}", "test-version", make_jobs(n, first_seed));
    EXPECT_TRUE(r.ok()) << r.status().ToString();
    return r.ok() ? *r : SubmitResult{};
  }
  // Each call as another worker (one worker asking again gets its grant back).
  LeaseGrant lease() {
    std::string worker_id = "w";
    worker_id += std::to_string(++workers);  // (GCC 12 warns wrongly on "w" + std::to_string)
    auto g = queue.lease("host-a", worker_id, "local", "test-version");
    EXPECT_TRUE(g.ok()) << g.status().ToString();
    return g.ok() ? *g : LeaseGrant{};
  }
  // A user with a fresh token; its id.
  std::int64_t user(const std::string& name) {
    return (*store->tokens().identify(*store->tokens().create_token(name, Role::kUser)))->user_id;
  }
  // A leased job with state 0 stored, a checkpoint at 1 ("ck") and state 1 past it.
  LeaseGrant lease_past_a_checkpoint() {
    LeaseGrant g = lease();
    EXPECT_TRUE(queue.report(g.job_id, g.lease_id, ReportKind::kState, 0, state_json(0)).ok());
    EXPECT_TRUE(queue.checkpoint(g.job_id, g.lease_id, 1, "ck").ok());
    EXPECT_TRUE(queue.report(g.job_id, g.lease_id, ReportKind::kState, 1, state_json(1)).ok());
    return g;
  }
  std::string one(const std::string& sql) {
    auto t = store->tables().query(sql);
    EXPECT_TRUE(t.ok()) << t.status().ToString();
    if (!t.ok() || t->rows.empty()) return "<none>";
    return t->rows[0][0];
  }
};

}  // namespace granlab::server::testing
