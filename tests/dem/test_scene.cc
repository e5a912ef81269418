#include <gtest/gtest.h>

#include "dem/scene.h"

namespace granlab {
namespace {

TEST(Scene, DefaultsAreValidAndRoundTrip) {
  Scene s;
  ASSERT_TRUE(s.validate().ok()) << s.validate().ToString();
  auto back = Scene::from_json(s.to_json());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->canonical(), s.canonical());
  EXPECT_EQ(back->hash(), s.hash());
  // Re-encode the decoded value: bytes must be identical.
  EXPECT_EQ(Scene::parse(back->canonical())->canonical(), s.canonical());
}

TEST(Scene, HashIsStableAndSensitive) {
  auto a = Scene::parse(R"({"mu": 0.3, "seed": 7})");
  auto b = Scene::parse(R"({"seed": 7, "mu": 0.3})");  // key order must not matter
  auto c = Scene::parse(R"({"seed": 8, "mu": 0.3})");
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->hash(), b->hash());
  EXPECT_NE(a->hash(), c->hash());
  EXPECT_EQ(a->hash().size(), 64u);
}

TEST(Scene, CyclesUntilStationary) {
  auto s = Scene::parse(R"({"cycles": "until_stationary", "max_cycles": 12})");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(s->until_stationary);
  EXPECT_EQ(s->to_json()["cycles"], "until_stationary");
  auto bad = Scene::parse(R"({"cycles": "forever"})");
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("cycles"), std::string::npos);
}

struct BadCase {
  const char* json;
  const char* field;
};

class SceneRejects : public ::testing::TestWithParam<BadCase> {};

TEST_P(SceneRejects, NamesTheField) {
  auto r = Scene::parse(GetParam().json);
  ASSERT_FALSE(r.ok()) << GetParam().json;
  EXPECT_EQ(r.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(r.status().message().find(GetParam().field), std::string::npos)
      << "message '" << r.status().message() << "' does not name " << GetParam().field;
}

INSTANTIATE_TEST_SUITE_P(
    Invalid, SceneRejects,
    ::testing::Values(BadCase{R"({"polydispersity": 0.71})", "polydispersity"},
                      BadCase{R"({"polydispersity": -0.1})", "polydispersity"},
                      BadCase{R"({"angularity": 1.0})", "angularity"},
                      BadCase{R"({"angularity": -0.01})", "angularity"},
                      BadCase{R"({"mu": -0.1})", "mu"},
                      BadCase{R"({"width_rmax": 3.9})", "width_rmax"},
                      BadCase{R"({"rho": 0})", "rho"},
                      BadCase{R"({"kn": -1})", "kn"},
                      BadCase{R"({"r_av": 1e400})", "1e400"},
                      BadCase{R"({"dt_safety": 0.5})", "dt_safety"},
                      BadCase{R"({"mu": "0.3"})", "mu"},
                      BadCase{R"({"rotation": 1})", "rotation"},
                      BadCase{R"({"damping": "magic"})", "damping"},
                      BadCase{R"({"seed": 1.5})", "seed"},
                      BadCase{R"({"bogus_key": 1})", "bogus_key"},
                      BadCase{R"({"max_grains": 100})", "max_grains"},
                      BadCase{R"({"height_rmax": 20, "piston_rmax": 10})", "height_rmax"},
                      BadCase{R"({"angularity": 0.9, "width_rmax": 5})", "width_rmax"}));

TEST(Scene, RejectsNonObjectsAndGarbage) {
  EXPECT_FALSE(Scene::parse("[1,2]").ok());
  EXPECT_FALSE(Scene::parse("{\"mu\": ").ok());
  EXPECT_FALSE(Scene::parse("").ok());
}

TEST(Scene, HelpListsEveryField) {
  const std::string h = Scene::help();
  const auto j = Scene().to_json();
  for (auto it = j.begin(); it != j.end(); ++it) EXPECT_NE(h.find(it.key()), std::string::npos) << it.key();
}

}  // namespace
}  // namespace granlab
