// Checkpoint round trips of the study's protocol (docs/physics.md, Protocol):
// resumed runs reproduce the uninterrupted one byte for byte; damaged or
// foreign checkpoints are rejected.
#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "dem/rng.h"
#include "protocol_fixture.h"

namespace granlab {
namespace {

using namespace protocol_test;

// --- 3. checkpoints ---------------------------------------------------------------

// Runs the tiny scene, interrupting it whenever `stop` says so: checkpoint,
// destroy, resume from the bytes, continue. Returns all rows and the number
// of interruptions.
struct Interrupted {
  std::vector<json> rows;
  int resumes = 0;
};
Interrupted run_interrupted(const std::function<bool(const Collector&)>& stop, const char* scene = kTiny) {
  const Scene sc = parse_or_die(scene);
  Interrupted out;
  std::string bytes;
  for (int round = 0; round < 1000; ++round) {
    auto p = round == 0 ? Protocol::create(sc) : Protocol::resume(sc, bytes);
    if (!p.ok()) {
      ADD_FAILURE() << p.status().ToString();
      return out;
    }
    if (round > 0) {
      ++out.resumes;
      // A resumed protocol checkpoints to the very same bytes.
      EXPECT_EQ(p->checkpoint(), bytes) << "round " << round;
    }
    Collector c;
    c.stop = stop;
    const Status st = p->run(c);
    EXPECT_TRUE(st.ok()) << st.ToString();
    out.rows.insert(out.rows.end(), c.rows.begin(), c.rows.end());
    if (p->finished()) return out;
    if (!c.states.empty()) {
      EXPECT_EQ(p->next_index(), c.states.back().index + 1);
    }
    bytes = p->checkpoint();
  }
  ADD_FAILURE() << "never finished";
  return out;
}

TEST(ProtocolCheckpoint, ResumeAtARandomStateReproducesTheRun) {
  const Collector& ref = tiny_reference();
  const auto want = dumps_without_wall(ref.rows);
  ASSERT_GT(ref.states.size(), 10u);
  Rng rng(20240611);
  const auto stop_at = static_cast<std::int64_t>(rng.next_u64() % ref.states.size());
  bool stopped = false;
  const Interrupted got = run_interrupted([&](const Collector& c) {
    if (stopped || c.states.empty() || c.states.back().index != stop_at) return false;
    stopped = true;
    return true;
  });
  EXPECT_EQ(got.resumes, stop_at + 1 == static_cast<std::int64_t>(ref.states.size()) ? 0 : 1) << "stop at " << stop_at;
  EXPECT_EQ(dumps_without_wall(got.rows), want) << "stopped at state " << stop_at;
}

TEST(ProtocolCheckpoint, ResumeAtACycleBoundaryReproducesTheRun) {
  const Collector& ref = tiny_reference();
  const auto want = dumps_without_wall(ref.rows);
  bool stopped = false;
  const Interrupted got = run_interrupted([&](const Collector& c) {
    if (stopped || !c.cycle_just_ended) return false;
    stopped = true;
    return true;
  });
  EXPECT_EQ(got.resumes, 1);
  EXPECT_EQ(dumps_without_wall(got.rows), want);
}

TEST(ProtocolCheckpoint, ResumeAfterEveryStateReproducesTheRun) {
  const Collector& ref = tiny_reference();
  const Interrupted got = run_interrupted([](const Collector&) { return true; });
  EXPECT_EQ(got.resumes, static_cast<int>(ref.states.size()) - 1);
  EXPECT_EQ(dumps_without_wall(got.rows), dumps_without_wall(ref.rows));
}

// A FIRE run resumed after every state is still the uninterrupted run.
TEST(ProtocolCheckpoint, FireResumesAfterEveryState) {
  const char* scene =
      R"({"width_rmax": 10, "height_rmax": 30, "polydispersity": 0.5, "mu": 0.3, "rotation": true, "seed": 3,
          "cycles": 2, "strain_step": 0.01, "eps_max": 0.05, "relax_max_steps": 40000,
          "relaxation": "fire", "relax_check_every": 50})";
  auto p = Protocol::create(parse_or_die(scene));
  ASSERT_TRUE(p.ok());
  Collector ref;
  ASSERT_TRUE(p->run(ref).ok());
  const Interrupted got = run_interrupted([](const Collector&) { return true; }, scene);
  EXPECT_EQ(got.resumes, static_cast<int>(ref.states.size()) - 1);
  EXPECT_EQ(dumps_without_wall(got.rows), dumps_without_wall(ref.rows));
}

// Checkpoint bytes taken mid-run (after state 7) of the tiny scene.
std::string tiny_checkpoint() {
  auto p = Protocol::create(parse_or_die(kTiny));
  EXPECT_TRUE(p.ok());
  Collector c;
  c.stop = [](const Collector& o) { return !o.states.empty() && o.states.back().index == 7; };
  EXPECT_TRUE(p->run(c).ok());
  return p->checkpoint();
}

TEST(ProtocolCheckpoint, TruncatedCheckpointIsRejected) {
  const Scene sc = parse_or_die(kTiny);
  const std::string bytes = tiny_checkpoint();
  ASSERT_TRUE(Protocol::resume(sc, bytes).ok());
  for (std::size_t len : {std::size_t{0}, std::size_t{3}, std::size_t{8}, std::size_t{20}, bytes.size() / 3,
                          bytes.size() / 2, bytes.size() - 9, bytes.size() - 1}) {
    auto r = Protocol::resume(sc, std::string_view(bytes).substr(0, len));
    ASSERT_FALSE(r.ok()) << "truncated to " << len << " of " << bytes.size() << " bytes was accepted";
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
    EXPECT_NE(r.status().message().find("checkpoint"), std::string::npos) << r.status().message();
  }
  auto longer = Protocol::resume(sc, bytes + std::string(1, '\0'));
  EXPECT_FALSE(longer.ok()) << "trailing bytes accepted";
}

// Any flipped byte makes the checkpoint a different, unreadable one: it must
// be rejected (a silently different state or protocol position would break
// the bit-for-bit promise). Bytes in the header, the grain arrays (positions,
// velocities, history), and the protocol's tail are flipped one at a time.
TEST(ProtocolCheckpoint, CorruptedCheckpointIsRejected) {
  const Scene sc = parse_or_die(kTiny);
  const std::string bytes = tiny_checkpoint();
  const std::size_t n = bytes.size();
  for (std::size_t pos : {std::size_t{0}, std::size_t{5}, std::size_t{30}, n / 5, n / 3, n / 2, 2 * n / 3, n - 100,
                          n - 40, n - 1}) {
    std::string bad = bytes;
    bad[pos] = static_cast<char>(bad[pos] ^ 0x5a);
    auto r = Protocol::resume(sc, bad);
    if (r.ok()) {
      ADD_FAILURE() << "a checkpoint with byte " << pos << " of " << n << " flipped was accepted";
      continue;
    }
    EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument) << r.status().ToString();
    EXPECT_NE(r.status().message().find("checkpoint"), std::string::npos) << r.status().message();
  }
}

TEST(ProtocolCheckpoint, CheckpointOfAnotherSceneIsRejected) {
  const std::string bytes = tiny_checkpoint();
  Scene other = parse_or_die(kTiny);
  other.mu = 0.31;
  auto r = Protocol::resume(other, bytes);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find("different scene"), std::string::npos) << r.status().message();
  Scene seed = parse_or_die(kTiny);
  seed.seed = 4;
  EXPECT_FALSE(Protocol::resume(seed, bytes).ok());
}

TEST(ProtocolCheckpoint, FinishedJobResumesFinished) {
  const Scene sc = parse_or_die(kTiny);
  auto p = Protocol::create(sc);
  ASSERT_TRUE(p.ok());
  Collector c;
  ASSERT_TRUE(p->run(c).ok());
  auto q = Protocol::resume(sc, p->checkpoint());
  ASSERT_TRUE(q.ok()) << q.status().ToString();
  EXPECT_TRUE(q->finished());
  Collector more;
  ASSERT_TRUE(q->run(more).ok());
  EXPECT_TRUE(more.rows.empty()) << "a finished job must not emit more records";
}

}  // namespace
}  // namespace granlab

namespace granlab {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  EXPECT_TRUE(f.good()) << path;
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// The rows a checkpoint of the 10 x 20 test scene gives when resumed, beside
// the uninterrupted run's from the same state and cycle on (snapshots left
// out: the resumed run has no earlier states to picture).
struct ResumedRows {
  std::vector<json> got, tail;
};
ResumedRows resume_beside_full(const std::string& checkpoint, std::int64_t index, int cycle) {
  const std::string dir = GRANLAB_TEST_DATA_DIR;
  const Scene sc = protocol_test::parse_or_die(read_file(dir + "/protocol-v3-cycle2.scene.json"));
  ResumedRows out;
  auto resumed = Protocol::resume(sc, read_file(dir + "/" + checkpoint));
  EXPECT_TRUE(resumed.ok()) << resumed.status().ToString();
  if (!resumed.ok()) return out;
  EXPECT_EQ(resumed->next_index(), index);
  protocol_test::Collector got, ref;
  EXPECT_TRUE(resumed->run(got).ok());
  auto full = Protocol::create(sc);
  EXPECT_TRUE(full.ok());
  EXPECT_TRUE(full->run(ref).ok());
  for (const json& r : ref.rows)
    if ((r["type"] == "state" && r["index"].get<std::int64_t>() >= index) ||
        (r["type"] == "cycle" && r["cycle"] >= cycle) || r["type"] == "job")
      out.tail.push_back(r);
  for (const json& r : got.rows)
    if (r["type"] != "snapshot") out.got.push_back(r);
  return out;
}

// Nulls the fields of cycle `cycle` that a resumed run cannot know, after
// checking that the uninterrupted run has numbers there.
bool null_in_cycle(std::vector<json>& rows, int cycle, std::initializer_list<const char*> keys) {
  bool seen = false;
  for (json& r : rows)
    if (r["type"] == "cycle" && r["cycle"] == cycle) {
      seen = true;
      for (const char* k : keys) {
        EXPECT_TRUE(r[k].is_number()) << k;
        r[k] = nullptr;
      }
    }
  return seen;
}

// A checkpoint written by the build before the stationarity history (protocol
// version 3, commit 28fdae3, stopped after 300 states, in cycle 2) resumes:
// its states are the uninterrupted run's, and its cycle rows too, since
// version 3's previous-cycle values are the history of one the rule needs
// at cycle 2. Only the path of the cycle under way (loop work and ratchet,
// kept from version 5) is unknown: null in that cycle's row, not a number
// from half a path.
TEST(ProtocolCheckpoint, AVersion3CheckpointResumesWithTheSameRows) {
  ResumedRows r = resume_beside_full("protocol-v3-cycle2.ckpt", 300, 2);
  ASSERT_TRUE(null_in_cycle(r.tail, 2, {"loop_work_mj_m3", "strain_ratchet"}));
  EXPECT_EQ(protocol_test::dumps_without_wall(r.got), protocol_test::dumps_without_wall(r.tail));
}

// The same scene's version 3 checkpoint stopped after 400 states, in cycle
// 2's unloading (28fdae3 again): the cycle's final loading state came before
// it, and version 3 did not keep that state's anisotropies. They are null in
// the cycle's row, with the path's loop work and ratchet; every other field
// and every other row is the uninterrupted run's.
TEST(ProtocolCheckpoint, AVersion3CheckpointInUnloadingLeavesTheCyclesAnisotropiesUnknown) {
  ResumedRows r = resume_beside_full("protocol-v3-cycle2-unloading.ckpt", 400, 2);
  ASSERT_TRUE(null_in_cycle(r.tail, 2, {"loop_work_mj_m3", "strain_ratchet", "a_c", "a_n", "a_t", "q_over_p_sff"}));
  EXPECT_EQ(protocol_test::dumps_without_wall(r.got), protocol_test::dumps_without_wall(r.tail));
}

}  // namespace
}  // namespace granlab
