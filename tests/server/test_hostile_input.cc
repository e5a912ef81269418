// The regression corpus of hand-written hostile inputs (docs/architecture.md,
// Clear errors that change nothing): NaN, inf, 1e308, -0.0, integers past every
// limit, huge sweeps, 64 MB strings, unknown fields, deeply nested JSON,
// invalid UTF-8, truncated and garbage protobufs. Each goes to the scene parser
// directly, to SubmitSweep as base_scene_json, or to the worker Report RPC as a
// row; raw bytes go through a generic stub so they reach the server unparsed.
// Every rejection must be INVALID_ARGUMENT (or the parser's kInvalidArgument; a
// message beyond the receive limit RESOURCE_EXHAUSTED, before it is parsed)
// with a message, nothing may be stored, and nothing may crash (the sanitizer
// build runs this too). The libFuzzer targets in fuzz/ explore the same entry
// points at random; their crashes, if any, belong here.
#include <gtest/gtest.h>

#include <limits>

#include "dem/scene.h"
#include "server/records.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using testing::LiveServer;
using testing::raw_call;

std::string nested(const std::string& open, const std::string& close, int depth, const std::string& inner = "1") {
  std::string s;
  for (int i = 0; i < depth; ++i) s += open;
  s += inner;
  for (int i = 0; i < depth; ++i) s += close;
  return s;
}

// Scene JSON that must be rejected (kInvalidArgument, never a crash).
std::vector<std::string> bad_scenes() {
  std::vector<std::string> v = {
      "",
      " ",
      "null",
      "true",
      "0",
      "\"scene\"",
      "[]",
      "[1,2]",
      "{",
      "}",
      "{\"width_rmax\":",
      "{\"width_rmax\": 8,",
      "{\"width_rmax\" 8}",
      std::string("{\"width_rmax\": 8}\0garbage", 25),
      "{\"width_rmax\": 8} trailing",
      "\xff\xfe\xfd",
      "{\"\xc3\x28\": 1}",
      "{\"comment\": \"\xed\xa0\x80\"}",
      R"({"mu": NaN})",
      R"({"mu": nan})",
      R"({"mu": Infinity})",
      R"({"mu": -Infinity})",
      R"({"mu": 1e309})",
      R"({"mu": -1e309})",
      R"({"mu": 1e308})",
      R"({"mu": -1e308})",
      R"({"width_rmax": 1e308})",
      R"({"width_rmax": 1e-320})",
      R"({"height_rmax": 1e9})",
      R"({"width_rmax": 100000, "height_rmax": 100000})",
      R"({"strain_step": -0.0})",
      R"({"strain_step": 0})",
      R"({"eps_max": -0.0})",
      R"({"seed": 1e19})",
      R"({"seed": 18446744073709551616})",
      R"({"seed": -9223372036854775809})",
      R"({"seed": 99999999999999999999999999999999})",
      R"({"seed": 1.5})",
      R"({"seed": -1})",
      R"({"cycles": 2147483648})",
      R"({"cycles": -2147483649})",
      R"({"cycles": 1e10})",
      R"({"rotation": "yes"})",
      R"({"rotation": 2})",
      R"({"mu": "0.3"})",
      R"({"mu": null})",
      R"({"mu": [0.3]})",
      R"({"mu": {"value": 0.3}})",
      R"({"polydispersity": -0.0001})",
      R"({"angularity": 1e308})",
      R"({"frobnicate": 1})",
      R"({"width_rmax": 8, "": 1})",
      R"({"WIDTH_RMAX": 8})",
      nested("[", "]", 100000),
      nested("{\"a\":", "}", 100000),
      "{\"comment\": " + nested("[", "]", 100000) + "}",
      "{\"mu\": " + nested("[", "]", 5000, "0.3") + "}",
      "{\"frobnicate\": \"" + std::string(64u << 20, 'x') + "\"}",
      "{\"" + std::string(1u << 20, 'k') + "\": 1}",
      std::string(64u << 20, '['),
  };
  return v;
}

TEST(HostileInput, TheSceneParserRejectsEveryNastyInputWithInvalidArgument) {
  int i = 0;
  for (const std::string& s : bad_scenes()) {
    auto r = Scene::parse(s);
    EXPECT_FALSE(r.ok()) << "#" << i << " accepted: " << s.substr(0, 80);
    if (!r.ok()) {
      EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << "#" << i << ": " << r.status().ToString();
      EXPECT_FALSE(r.status().message().empty());
      EXPECT_LT(r.status().message().size(), 4096u) << "#" << i << ": the error echoes the input";
    }
    ++i;
  }
}

TEST(HostileInput, EdgeValuesThatAreValidParseAndRoundTrip) {
  // Valid edge cases: a negative zero where zero is allowed, duplicate keys
  // (the last one wins in nlohmann), a bare integer for a real field.
  for (const std::string s : {R"({"mu": -0.0})", R"({"mu": 0.1, "mu": 0.2})", R"({"mu": 0})", R"({"seed": 1000})",
                              R"({"polydispersity": 0.5e0})"}) {
    auto r = Scene::parse(s);
    ASSERT_TRUE(r.ok()) << s << ": " << r.status().ToString();
    auto again = Scene::parse(r->canonical());
    ASSERT_TRUE(again.ok()) << r->canonical();
    EXPECT_EQ(again->hash(), r->hash()) << s;
  }
}

grpc::Status submit(LiveServer& srv, const v1::SweepSpec& spec) {
  v1::SubmitSweepRequest req;
  *req.mutable_spec() = spec;
  v1::SubmitSweepResponse resp;
  return srv.user().SubmitSweep(LiveServer::ctx("", 60).get(), req, &resp);
}

v1::SweepSpec spec_with_scene(const std::string& scene) {
  v1::SweepSpec s;
  s.set_name("hostile");
  s.set_seeds(1);
  s.set_base_scene_json(scene);
  return s;
}

std::int64_t stored(LiveServer& srv) {
  auto n = srv.store().tables().query("SELECT (SELECT COUNT(*) FROM sweeps) + (SELECT COUNT(*) FROM jobs)");
  return std::atoll(n->rows[0][0].c_str());
}

TEST(HostileInput, SubmitSweepAnswersInvalidArgumentToEveryNastySpecAndStoresNothing) {
  LiveServer srv;
  int i = 0;
  for (const std::string& scene : bad_scenes()) {
    if (scene == "") {  // an empty base scene means "all defaults": valid
      ++i;
      continue;
    }
    grpc::Status s = submit(srv, spec_with_scene(scene));
    if (scene.size() > message_limit(ServerOptions{})) {
      // Beyond the receive limit the message is refused before it is parsed.
      EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << "#" << i << ": " << s.error_message();
      ++i;
      continue;
    }
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "#" << i << ": " << s.error_message();
    // Invalid UTF-8 is refused while the request is parsed, before any field is looked at.
    const bool utf8 = s.error_message().find("not UTF-8") != std::string::npos;
    EXPECT_TRUE(utf8 || s.error_message().find("base_scene_json") != std::string::npos)
        << "#" << i << ": " << s.error_message();
    EXPECT_LT(s.error_message().size(), 4096u) << "#" << i;
    ++i;
  }
  const double nan = std::nan(""), inf = std::numeric_limits<double>::infinity();
  std::vector<std::pair<std::string, v1::SweepSpec>> specs;
  auto add = [&](const std::string& field, auto edit) {
    v1::SweepSpec s = spec_with_scene(testing::tiny_scene());
    edit(s);
    specs.emplace_back(field, s);
  };
  add("spec.mu[0] = nan", [&](auto& s) { s.add_mu(nan); });
  add("spec.mu[0] = -nan", [&](auto& s) { s.add_mu(-nan); });
  add("spec.mu[0] = inf", [&](auto& s) { s.add_mu(inf); });
  add("spec.mu[0] = -inf", [&](auto& s) { s.add_mu(-inf); });
  add("spec.mu[0] = 1e+308", [&](auto& s) { s.add_mu(1e308); });
  add("spec.polydispersity[0]", [&](auto& s) { s.add_polydispersity(-1e308); });
  add("spec.angularity[0]", [&](auto& s) { s.add_angularity(std::numeric_limits<double>::denorm_min() * -1); });
  add("spec.mu[1]", [&](auto& s) {  // -0.0 and 0.0 are one value
    s.add_mu(0.0);
    s.add_mu(-0.0);
  });
  add("spec.seeds", [](auto& s) { s.set_seeds(std::numeric_limits<int>::max()); });
  add("spec.seeds", [](auto& s) { s.set_seeds(std::numeric_limits<int>::min()); });
  add("spec.first_seed", [](auto& s) { s.set_first_seed(std::numeric_limits<std::int64_t>::max()); });
  add("spec.first_seed", [](auto& s) { s.set_first_seed(std::numeric_limits<std::int64_t>::min()); });
  add("spec.first_seed", [](auto& s) {  // the last seed would pass 2^53 - 1
    s.set_first_seed(9007199254740991);
    s.set_seeds(2);
  });
  add("spec.cycles", [](auto& s) { s.set_cycles(std::numeric_limits<int>::min()); });
  add("spec.cycles", [](auto& s) { s.set_cycles(std::numeric_limits<int>::max()); });
  add("--max-jobs-per-sweep", [](auto& s) {  // a million mu values: 8 MB of doubles
    for (int k = 0; k < 1000000; ++k) s.add_mu(1e-7 * k);
  });
  add("--max-jobs-per-sweep", [](auto& s) {
    for (int k = 0; k < 100; ++k) s.add_mu(0.001 * k);
    for (int k = 0; k < 10; ++k) s.add_polydispersity(0.01 * k);
    s.set_seeds(1000);
  });
  add("spec.rotation[1]", [](auto& s) {
    s.add_rotation(true);
    s.add_rotation(true);
  });
  // 8 MiB: far over each field's own limit, within the message limit.
  add("spec.name", [](auto& s) { s.set_name(std::string(8u << 20, 'n')); });
  add("spec.base_scene_json", [](auto& s) { s.set_base_scene_json(std::string(8u << 20, ' ')); });
  for (const auto& [field, spec] : specs) {
    grpc::Status s = submit(srv, spec);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << field << ": " << s.error_message();
    EXPECT_NE(s.error_message().find(field), std::string::npos) << field << ": " << s.error_message();
    EXPECT_LT(s.error_message().size(), 4096u) << field;
  }
  EXPECT_EQ(stored(srv), 0) << "a rejected sweep left rows behind";
  // The server is still fine.
  EXPECT_TRUE(submit(srv, spec_with_scene(testing::tiny_scene())).ok());
}

TEST(HostileInput, TruncatedAndGarbageProtobufsAreRejectedAndChangeNothing) {
  LiveServer srv;
  auto ch = grpc::CreateChannel("127.0.0.1:" + std::to_string(srv.port()), grpc::InsecureChannelCredentials());
  v1::SubmitSweepRequest good;
  *good.mutable_spec() = spec_with_scene(testing::tiny_scene());
  good.mutable_spec()->add_mu(0.3);
  const std::string wire = good.SerializeAsString();
  std::vector<std::string> garbage = {
      wire.substr(0, wire.size() / 2),                     // truncated inside the spec
      wire.substr(0, 3),                                   // truncated length prefix
      std::string("\x0a\xff\xff\xff\xff\x0f", 6),          // field 1, length 4 GiB
      std::string("\x0a\x80\x80\x80\x80\x80\x80\x80\x80\x80\x80", 11),  // overlong varint
      std::string("\x0b", 1),                              // start group, never ended
      std::string("\x0f", 1),                              // wire type 7
      std::string("\x0a\x02\x52\x03", 4),                  // base_scene_json longer than its container
      std::string("\x0a\x04\x0a\x02\xc3\x28", 6),          // name with invalid UTF-8
      std::string(1000, '\xff'),
      nested("\x0a\x02", "", 200, ""),
  };
  int i = 0;
  for (const std::string& g : garbage) {
    for (const char* m : {"/granlab.v1.Granlab/SubmitSweep", "/granlab.v1.Worker/Report",
                          "/granlab.v1.Worker/UploadCheckpoint", "/granlab.v1.Worker/Complete",
                          "/granlab.v1.Granlab/Cancel"}) {
      grpc::Status s = raw_call(ch, m, g);
      EXPECT_FALSE(s.ok()) << m << " #" << i;
      EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << m << " #" << i << ": " << s.error_message();
    }
    ++i;
  }
  EXPECT_EQ(stored(srv), 0);
  // The valid bytes are still accepted: the server survived.
  EXPECT_TRUE(raw_call(ch, "/granlab.v1.Granlab/SubmitSweep", wire).ok());
  EXPECT_EQ(stored(srv), 2);
}

TEST(HostileInput, MalformedWorkerRowsAreRejectedWithoutTouchingTheStore) {
  // One lease, no heartbeats, ~25 large hostile reports: a lease that cannot
  // expire even under a sanitizer on a loaded machine.
  ServerOptions o;
  o.queue.lease_seconds = 600;
  LiveServer srv(o);
  ASSERT_TRUE(submit(srv, spec_with_scene(testing::tiny_scene())).ok());
  v1::LeaseResponse lease;
  ASSERT_TRUE(srv.worker().Lease(LiveServer::ctx().get(), testing::worker_lease(), &lease).ok());
  ASSERT_TRUE(lease.has_job());
  const std::string good = testing::state_json(0);
  std::vector<std::string> rows = {
      "",
      "{",
      "null",
      "[]",
      good.substr(0, good.size() / 2),
      good + "x",
      good + std::string("\0garbage", 8),
      "{\"type\":\"state\",\"index\":0,\"angle_counts\":" + nested("[", "]", 50) + "}",
      "{\"type\":\"state\"}",
      "{\"type\":\"cycle\",\"cycle\":1}",
      nested("[", "]", 100000),
      "{\"type\":\"state\",\"index\":0,\"x\":\"" + std::string(2u << 20, 'x') + "\"}",  // over 1 MiB
      "\xff\xfe",
  };
  // The good row with one field made hostile.
  auto j = nlohmann::json::parse(good);
  for (const auto& [key, bad] : std::vector<std::pair<std::string, nlohmann::json>>{
           {"index", 1}, {"index", -1}, {"index", 1e308}, {"index", "0"}, {"eps_yy", "NaN"}, {"sigma_yy_mpa", true},
           {"eps_yy", nlohmann::json::array()}, {"cycle", 1e19}, {"steps", -0.5}, {"converged", "true"},
           {"phase", "sideways"}, {"type", "cycle"}}) {
    auto k = j;
    k[key] = bad;
    rows.push_back(k.dump());
  }
  int i = 0;
  for (const std::string& row : rows) {
    grpc::Status s = srv.report(lease, v1::ReportRequest::STATE, 0, row);
    // Invalid UTF-8 in a proto3 string is caught by the client library
    // before sending (INTERNAL on this side); the raw-bytes test covers the
    // server side of that.
    if (row == "\xff\xfe") {
      EXPECT_FALSE(s.ok());
      ++i;
      continue;
    }
    EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << "#" << i << ": " << s.error_message();
    EXPECT_LT(s.error_message().size(), 4096u) << "#" << i;
    ++i;
  }
  auto n = srv.store().tables().query("SELECT COUNT(*) FROM states");
  EXPECT_EQ(n->rows[0][0], "0");
  // The good row is then stored.
  grpc::Status s = srv.report(lease, v1::ReportRequest::STATE, 0, good);
  EXPECT_TRUE(s.ok()) << s.error_message();
}

}  // namespace
}  // namespace granlab::server
