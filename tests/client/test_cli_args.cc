// Unit tests of the CLI's pure logic: value parsing (ranges, lists, rotation,
// cycles, --set), sweep files and local validation, table formatting (text
// alignment, CSV quoting, JSON typing), exit-code mapping and config
// resolution (the progress display: test_progress.cc). No server involved.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include <grpcpp/support/status.h>

#include "client/args.h"
#include "client/config.h"
#include "client/status_map.h"
#include "client/sweep_input.h"
#include "client/table_format.h"
#include "proto/status_names.h"

namespace granlab::cli {
namespace {

// The message of the UsageError `f` throws ("" if it does not throw).
template <class F>
std::string usage_error(F&& f) {
  try {
    f();
  } catch (const UsageError& e) {
    return e.what();
  }
  return "";
}

bool starts_with(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }
bool contains(const std::string& s, const std::string& p) { return s.find(p) != std::string::npos; }

// ------------------------------------------------------------ ranges, lists

TEST(ParseValues, RangeIncludesEndWithinRoundOff) {
  const auto v = parse_values("--mu", "0.1:1.0:0.1");
  ASSERT_EQ(v.size(), 10u);
  const double expected[] = {0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  for (std::size_t i = 0; i < 10; ++i) EXPECT_EQ(v[i], expected[i]) << "i = " << i;  // exact: same doubles as typed
  EXPECT_EQ(v.back(), 1.0);
}

TEST(ParseValues, RangeValuesEqualTypedLiterals) {
  // 0.1 + 2*0.1 = 0.30000000000000004 in floating point; the range gives 0.3
  // so the scene (and its hash) is the same as for "--mu 0.3".
  const auto v = parse_values("--mu", "0.1:0.3:0.1");
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[2], 0.3);
  const auto w = parse_values("--delta", "0:0.7:0.05");
  ASSERT_EQ(w.size(), 15u);
  EXPECT_EQ(w[3], 0.15);
  EXPECT_EQ(w.back(), 0.7);
}

TEST(ParseValues, RangeNotReachingEndStopsBelowIt) {
  const auto v = parse_values("--mu", "0:0.95:0.1");
  ASSERT_EQ(v.size(), 10u);
  EXPECT_EQ(v.front(), 0.0);
  EXPECT_EQ(v.back(), 0.9);
}

TEST(ParseValues, DescendingRangeAndSinglePointRange) {
  const auto v = parse_values("--mu", "1:0:-0.25");
  ASSERT_EQ(v.size(), 5u);
  EXPECT_EQ(v[0], 1.0);
  EXPECT_EQ(v[4], 0.0);
  const auto one = parse_values("--mu", "0.5:0.5:0.1");
  ASSERT_EQ(one.size(), 1u);
  EXPECT_EQ(one[0], 0.5);
}

TEST(ParseValues, ExponentNotationRange) {
  const auto v = parse_values("--mu", "1e-3:5e-3:1e-3");
  ASSERT_EQ(v.size(), 5u);
  EXPECT_EQ(v[2], 0.003);
  EXPECT_EQ(v.back(), 5e-3);
}

TEST(ParseValues, ListsSingleValuesAndMixedItems) {
  EXPECT_EQ(parse_values("--mu", "0.5"), (std::vector<double>{0.5}));
  EXPECT_EQ(parse_values("--mu", "0.1,0.5,0.9"), (std::vector<double>{0.1, 0.5, 0.9}));
  EXPECT_EQ(parse_values("--mu", " 0.1 , 0.5 "), (std::vector<double>{0.1, 0.5}));
  EXPECT_EQ(parse_values("--mu", "0:0.2:0.1,0.9"), (std::vector<double>{0.0, 0.1, 0.2, 0.9}));
  EXPECT_EQ(parse_values("--mu", "+1,-2,3e-1"), (std::vector<double>{1.0, -2.0, 0.3}));
}

TEST(ParseValues, BadInputsNameTheOptionAndTheValue) {
  EXPECT_EQ(usage_error([] { parse_values("--mu", "0.1:x"); }),
            "--mu: '0.1:x' is not a range a:b:step (e.g. 0.1:1.0:0.1)");
  const std::string not_num = usage_error([] { parse_values("--delta", "abc"); });
  EXPECT_TRUE(starts_with(not_num, "--delta: 'abc' is not a number")) << not_num;
  for (const char* bad : {"0.1:1", "1:2:3:4", ":1:0.1", "0.1::0.1"}) {
    const std::string e = usage_error([&] { parse_values("--mu", bad); });
    EXPECT_TRUE(starts_with(e, "--mu: '" + std::string(bad) + "' is not a range")) << bad << " -> " << e;
  }
  const std::string empty_range = usage_error([] { parse_values("--mu", "1:0:0.1"); });
  EXPECT_TRUE(starts_with(empty_range, "--mu: range '1:0:0.1' is empty")) << empty_range;
  const std::string zero_step = usage_error([] { parse_values("--mu", "0:1:0"); });
  EXPECT_EQ(zero_step, "--mu: range '0:1:0' has step 0");
  const std::string huge = usage_error([] { parse_values("--mu", "0:1:1e-9"); });
  EXPECT_TRUE(starts_with(huge, "--mu: range '0:1:1e-9' gives more than")) << huge;
  EXPECT_TRUE(starts_with(usage_error([] { parse_values("--mu", ""); }), "--mu: needs a value"));
  EXPECT_TRUE(starts_with(usage_error([] { parse_values("--mu", "0.1,,0.2"); }), "--mu: '0.1,,0.2' has an empty"));
  EXPECT_TRUE(starts_with(usage_error([] { parse_values("--mu", "0.1,"); }), "--mu: '0.1,' has an empty"));
  EXPECT_TRUE(starts_with(usage_error([] { parse_values("--mu", "nan"); }), "--mu: 'nan' is not a number"));
  EXPECT_TRUE(starts_with(usage_error([] { parse_values("--mu", "inf"); }), "--mu: 'inf' is not a number"));
  EXPECT_TRUE(starts_with(usage_error([] { parse_values("--mu", "1e999"); }), "--mu: '1e999' is not a number"));
  EXPECT_EQ(usage_error([] { parse_values("--mu", "0.1,0.1"); }), "--mu: value 0.1 is given twice in '0.1,0.1'");
  EXPECT_TRUE(contains(usage_error([] { parse_values("--mu", "0:0.2:0.1,0.1"); }), "value 0.1 is given twice"));
}

TEST(ParseOther, RotationCyclesSetAndIds) {
  EXPECT_EQ(parse_rotation("--rotation", "on"), (std::vector<bool>{true}));
  EXPECT_EQ(parse_rotation("--rotation", "off"), (std::vector<bool>{false}));
  EXPECT_EQ(parse_rotation("--rotation", "both"), (std::vector<bool>{false, true}));
  EXPECT_EQ(usage_error([] { parse_rotation("--rotation", "maybe"); }),
            "--rotation: 'maybe' is not one of on, off, both");

  EXPECT_EQ(parse_cycles("--cycles", "15").count, 15);
  EXPECT_TRUE(parse_cycles("--cycles", "until_stationary").until_stationary);
  for (const char* bad : {"0", "-3", "1.5", "forever", ""})
    EXPECT_TRUE(starts_with(usage_error([&] { parse_cycles("--cycles", bad); }), "--cycles: '" + std::string(bad)))
        << bad;

  auto [k1, v1] = parse_set("--set", "width_rmax=8");
  EXPECT_EQ(k1, "width_rmax");
  EXPECT_TRUE(v1.is_number());
  EXPECT_EQ(v1.get<double>(), 8.0);
  auto [k2, v2] = parse_set("--set", "damping=restitution");
  EXPECT_EQ(v2, "restitution");
  auto [k3, v3] = parse_set("--set", "rotation=false");
  EXPECT_TRUE(v3.is_boolean());
  auto [k4, v4] = parse_set("--set", "cycles=until_stationary");
  EXPECT_EQ(v4, "until_stationary");
  EXPECT_EQ(usage_error([] { parse_set("--set", "width_rmax"); }),
            "--set: 'width_rmax' is not key=value (e.g. --set width_rmax=8)");
  EXPECT_TRUE(starts_with(usage_error([] { parse_set("--set", "=3"); }), "--set: '=3' has no key"));
  EXPECT_TRUE(starts_with(usage_error([] { parse_set("--set", "mu="); }), "--set: 'mu=' has no value"));
  EXPECT_TRUE(contains(usage_error([] { parse_set("--set", "a-b=1"); }), "key 'a-b'"));

  EXPECT_EQ(parse_id("--sweep", "17"), 17);
  EXPECT_EQ(usage_error([] { parse_id("--sweep", "x"); }), "--sweep: 'x' is not an ID (a positive integer)");
  EXPECT_FALSE(usage_error([] { parse_id("--job", "0"); }).empty());
}

TEST(FormatDouble, ShortestRoundTrip) {
  EXPECT_EQ(format_double(0.3), "0.3");
  EXPECT_EQ(format_double(0.1 + 0.2), "0.30000000000000004");
  EXPECT_EQ(format_double(1.0), "1");
  EXPECT_EQ(format_double(1e-7), "1e-07");
}

// ---------------------------------------------------------- sweeps

TEST(Sweep, FileFieldsAxesAndErrors) {
  const auto j = nlohmann::json::parse(R"({"name": "pilot", "mu": "0.1:0.3:0.1", "polydispersity": [0.2, 0.5],
      "angularity": 0, "rotation": "both", "seeds": 2, "cycles": "until_stationary",
      "base_scene_json": {"width_rmax": 8}})");
  const SweepInput in = sweep_from_json(j, "sweep.json");
  EXPECT_EQ(in.name, "pilot");
  EXPECT_EQ(in.mu, (std::vector<double>{0.1, 0.2, 0.3}));
  EXPECT_EQ(in.polydispersity.size(), 2u);
  EXPECT_EQ(in.rotation.size(), 2u);
  EXPECT_TRUE(in.cycles.until_stationary);
  EXPECT_EQ(in.base_scene["width_rmax"], 8);
  EXPECT_EQ(job_count(in), 3 * 2 * 1 * 2 * 2);

  const auto spec = to_spec(in);
  EXPECT_TRUE(spec.until_stationary());
  EXPECT_EQ(spec.cycles(), 0);
  EXPECT_EQ(spec.mu_size(), 3);
  EXPECT_EQ(spec.seeds(), 2);
  EXPECT_EQ(spec.first_seed(), 1);
  EXPECT_EQ(nlohmann::json::parse(spec.base_scene_json())["width_rmax"], 8);

  // The base scene may also come as a JSON string, as in SweepSpec.
  const SweepInput s2 = sweep_from_json(nlohmann::json::parse(R"({"base_scene_json": "{\"mu\": 0.2}"})"), "f");
  EXPECT_EQ(s2.base_scene["mu"], 0.2);

  EXPECT_TRUE(contains(usage_error([] { sweep_from_json(nlohmann::json::parse(R"({"mus": [1]})"), "f.json"); }),
                       "f.json: unknown field 'mus'"));
  EXPECT_EQ(usage_error([] { sweep_from_json(nlohmann::json::parse(R"({"mu": "0.1:x"})"), "f.json"); }),
            "f.json: mu: '0.1:x' is not a range a:b:step (e.g. 0.1:1.0:0.1)");
  EXPECT_TRUE(starts_with(usage_error([] { sweep_from_json(nlohmann::json::parse(R"({"mu": [0.1, "a"]})"), "f"); }),
                          "f: mu[1]: \"a\" is not a number"));
}

TEST(Sweep, SweepFileRoundTrip) {
  SweepInput in;
  in.mu = {0.1, 0.2};
  in.rotation = {true};
  in.seeds = 3;
  in.cycles.count = 4;
  in.base_scene = {{"width_rmax", 8}};
  const SweepInput back = sweep_from_json(sweep_to_json(in), "x");
  EXPECT_EQ(back.mu, in.mu);
  EXPECT_EQ(back.rotation, in.rotation);
  EXPECT_EQ(back.seeds, 3);
  EXPECT_EQ(back.cycles.count, 4);
  EXPECT_EQ(back.base_scene, in.base_scene);
}

TEST(Sweep, CyclesFromBaseSceneOrDefault) {
  SweepInput in;
  EXPECT_EQ(to_spec(in).cycles(), 15);  // the scene default
  in.base_scene = {{"cycles", 3}};
  EXPECT_EQ(to_spec(in).cycles(), 3);
  EXPECT_FALSE(nlohmann::json::parse(to_spec(in).base_scene_json().empty() ? "{}" : to_spec(in).base_scene_json())
                   .contains("cycles"));
  in.cycles.count = 7;  // --cycles wins
  EXPECT_EQ(to_spec(in).cycles(), 7);
}

TEST(Sweep, LocalValidationNamesTheOption) {
  SweepInput in;
  in.mu = {0.5, -1};
  in.source["mu"] = "--mu";
  const std::string e = usage_error([&] { validate_locally(in); });
  EXPECT_TRUE(starts_with(e, "--mu: scene field 'mu' = -1")) << e;

  SweepInput d;
  d.polydispersity = {0.9};
  EXPECT_TRUE(starts_with(usage_error([&] { validate_locally(d); }), "--delta: ")) << usage_error([&] {
    validate_locally(d);
  });

  SweepInput s;
  s.base_scene = {{"no_such_key", 1}};
  s.source["scene:no_such_key"] = "--set no_such_key=1";
  const std::string se = usage_error([&] { validate_locally(s); });
  EXPECT_TRUE(starts_with(se, "--set no_such_key=1: unknown scene field 'no_such_key'")) << se;
  EXPECT_TRUE(contains(se, "granlab fields")) << se;

  SweepInput seeds;
  seeds.seeds = 1001;
  seeds.source["seeds"] = "--seeds";
  EXPECT_EQ(usage_error([&] { validate_locally(seeds); }), "--seeds: 1001 is not in [1, 1000]");

  SweepInput ok;
  ok.mu = parse_values("--mu", "0.1:1.0:0.1");
  ok.base_scene = {{"width_rmax", 8}, {"height_rmax", 28}, {"piston_rmax", 4}};
  EXPECT_EQ(usage_error([&] { validate_locally(ok); }), "");
}

// ------------------------------------------------------------------ tables

TEST(Table, TextIsAlignedNumbersRight) {
  TextTable t;
  t.columns = {"id", "name", "value"};
  t.rows = {{"1", "alpha", "0.5"}, {"12", "b", "10.25"}, {"3", "gamma ray", "-1"}};
  const std::string out = format_text(t);
  const std::string expected =
      "id  name       value\n"
      "--  ---------  -----\n"
      " 1  alpha        0.5\n"
      "12  b          10.25\n"
      " 3  gamma ray     -1\n";
  EXPECT_EQ(out, expected);
}

TEST(Table, PlusMinusCountsAsOneColumn) {
  TextTable t;
  t.columns = {"x_mean", "x_std", "label"};
  t.rows = {{"0.35123456", "0.0123", "a"}, {"1", "", "bb"}};
  const TextTable h = humanize(t);
  ASSERT_EQ(h.columns, (std::vector<std::string>{"x", "label"}));
  EXPECT_EQ(h.rows[0][0], "0.351 \u00b1 0.012");
  EXPECT_EQ(h.rows[1][0], "1");  // one seed: no std
  const std::string out = format_text(h);
  // Every line has the same display width up to the last column's start.
  std::istringstream lines(out);
  std::string l;
  std::vector<std::size_t> label_col;
  while (std::getline(lines, l)) {
    const auto pos = l.rfind("  ");
    label_col.push_back(display_width(l.substr(0, pos)));
  }
  ASSERT_EQ(label_col.size(), 4u);
  for (auto c : label_col) EXPECT_EQ(c, label_col[0]) << out;
}

TEST(Table, HumanizeMohrColumns) {
  TextTable t;
  t.columns = {"mu", "polydispersity", "angularity", "rotation", "jobs_done", "jobs_total", "mu_m_mean", "mu_m_std",
               "k_final_mpa_mean", "k_final_mpa_std"};
  t.rows = {{"0.1", "0.5", "0", "false", "2", "3", "0.2512345678", "0.01", "1234.56789", "12.3"}};
  const TextTable h = humanize(t);
  EXPECT_EQ(h.columns, (std::vector<std::string>{"mu", "delta", "beta", "rotation", "mu_M", "K_final [MPa]",
                                                 "jobs done/total"}));
  EXPECT_EQ(h.rows[0], (std::vector<std::string>{"0.1", "0.5", "0", "off", "0.251 \u00b1 0.010", "1235 \u00b1 12",
                                                 "2/3"}));
}

TEST(Table, MeanPlusMinusStdRounding) {
  EXPECT_EQ(mean_pm_std("0.2356", "0.019"), "0.236 \u00b1 0.019");
  EXPECT_EQ(mean_pm_std("9112", "1020"), "9100 \u00b1 1000");
  EXPECT_EQ(mean_pm_std("-0.05628", "1.8"), "-0.1 \u00b1 1.8");
  EXPECT_EQ(mean_pm_std("-0.01", "1.8"), "0.0 \u00b1 1.8");  // no "-0.0"
  EXPECT_EQ(mean_pm_std("3.5", "0"), "3.5 \u00b1 0");
  EXPECT_EQ(mean_pm_std("2e-9", "1e-10"), "2e-09 \u00b1 1e-10");
}

TEST(Table, CsvQuoting) {
  EXPECT_EQ(csv_field("plain"), "plain");
  EXPECT_EQ(csv_field("0.25"), "0.25");
  EXPECT_EQ(csv_field(""), "");
  EXPECT_EQ(csv_field("a,b"), "\"a,b\"");
  EXPECT_EQ(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
  EXPECT_EQ(csv_field("two\nlines"), "\"two\nlines\"");
  EXPECT_EQ(csv_field(" padded"), "\" padded\"");
  TextTable t;
  t.columns = {"name", "n"};
  t.rows = {{"a, b", "1"}, {"x", "2"}};
  EXPECT_EQ(format_csv(t), "name,n\n\"a, b\",1\nx,2\n");
}

TEST(Table, JsonTypesCells) {
  TextTable t;
  t.columns = {"i", "d", "s", "e", "b", "n"};
  t.rows = {{"3", "0.5", "abc", "", "true", "nan"}};
  const auto j = format_json(t);
  ASSERT_EQ(j.size(), 1u);
  EXPECT_TRUE(j[0]["i"].is_number_integer());
  EXPECT_EQ(j[0]["d"], 0.5);
  EXPECT_EQ(j[0]["s"], "abc");
  EXPECT_TRUE(j[0]["e"].is_null());
  EXPECT_EQ(j[0]["b"], true);
  EXPECT_TRUE(j[0]["n"].is_null());
}

TEST(Table, FormatOption) {
  EXPECT_EQ(parse_format("--format", "csv"), Format::kCsv);
  EXPECT_EQ(usage_error([] { parse_format("--format", "xml"); }), "--format: 'xml' is not one of text, csv, json");
}

// -------------------------------------------------------------- exit codes

TEST(ExitCodes, GrpcStatusMapping) {
  using C = grpc::StatusCode;
  EXPECT_EQ(exit_code_for_grpc(C::OK), 0);
  EXPECT_EQ(exit_code_for_grpc(C::INVALID_ARGUMENT), 1);
  EXPECT_EQ(exit_code_for_grpc(C::NOT_FOUND), 1);
  EXPECT_EQ(exit_code_for_grpc(C::FAILED_PRECONDITION), 1);
  EXPECT_EQ(exit_code_for_grpc(C::INTERNAL), 1);
  EXPECT_EQ(exit_code_for_grpc(C::UNAVAILABLE), 3);
  EXPECT_EQ(exit_code_for_grpc(C::DEADLINE_EXCEEDED), 3);
  EXPECT_EQ(exit_code_for_grpc(C::UNAUTHENTICATED), 4);
  EXPECT_EQ(exit_code_for_grpc(C::PERMISSION_DENIED), 4);
}

TEST(ExitCodes, FailureTextKeepsServerMessage) {
  const std::string bad = describe_failure(grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "spec.mu[2] = -1: x"), "h:1");
  EXPECT_TRUE(contains(bad, "spec.mu[2] = -1: x")) << bad;
  const std::string down = describe_failure(grpc::Status(grpc::StatusCode::UNAVAILABLE, "refused"), "10.0.0.1:50551");
  EXPECT_TRUE(contains(down, "10.0.0.1:50551")) << down;
  EXPECT_TRUE(contains(down, "--server")) << down;
  const std::string auth = describe_failure(grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "bad token"), "h:1");
  EXPECT_TRUE(contains(auth, "bad token") && contains(auth, "GRANLAB_TOKEN")) << auth;
  EXPECT_EQ(granlab::v1::grpc_code_name(3), "INVALID_ARGUMENT");
  EXPECT_EQ(granlab::v1::grpc_code_name(16), "UNAUTHENTICATED");
  EXPECT_EQ(granlab::v1::grpc_code_name(17), "code 17");
  const std::string cert = describe_failure(
      grpc::Status(grpc::StatusCode::UNAVAILABLE, "Ssl handshake failed: certificate verify failed"), "h:1", true);
  EXPECT_TRUE(contains(cert, "--ca-cert")) << cert;
  const std::string plain =
      describe_failure(grpc::Status(grpc::StatusCode::UNAVAILABLE, "ipv4:127.0.0.1:1: Socket closed"), "h:1", false);
  EXPECT_TRUE(contains(plain, "--tls")) << plain;
}

// ------------------------------------------------------------------ config

TEST(Config, PrecedenceFlagEnvFileDefault) {
  const std::string path = testing::TempDir() + "granlab_cli_config.json";
  {
    std::ofstream f(path);
    f << R"({"server": "file:1", "token": "filetok", "ca_cert": "/ca.pem"})";
  }
  std::map<std::string, std::string> env;
  auto lookup = [&](const char* n) -> const char* {
    auto it = env.find(n);
    return it == env.end() ? nullptr : it->second.c_str();
  };
  ConnectionFlags flags;
  Connection c = resolve_connection(flags, lookup, path);
  EXPECT_EQ(c.server, "file:1");
  EXPECT_EQ(c.token, "filetok");
  EXPECT_TRUE(c.tls);  // a CA cert turns TLS on
  env["GRANLAB_SERVER"] = "env:2";
  env["GRANLAB_TOKEN"] = "envtok";
  c = resolve_connection(flags, lookup, path);
  EXPECT_EQ(c.server, "env:2");
  EXPECT_EQ(c.token, "envtok");
  flags.server = "flag:3";
  flags.token = "flagtok";
  c = resolve_connection(flags, lookup, path);
  EXPECT_EQ(c.server, "flag:3");
  EXPECT_EQ(c.token, "flagtok");
  c = resolve_connection(ConnectionFlags{}, [](const char*) -> const char* { return nullptr; }, "/nonexistent/x");
  EXPECT_EQ(c.server, kDefaultServer);
  EXPECT_TRUE(c.token.empty());
  EXPECT_FALSE(c.tls);

  {
    std::ofstream f(path);
    f << R"({"server": "a", "tokn": "x"})";
  }
  const std::string e = usage_error([&] { resolve_connection(ConnectionFlags{}, lookup, path); });
  EXPECT_TRUE(contains(e, path) && contains(e, "unknown key \"tokn\"")) << e;
  {
    std::ofstream f(path);
    f << "{not json";
  }
  EXPECT_TRUE(contains(usage_error([&] { resolve_connection(ConnectionFlags{}, lookup, path); }), "not valid JSON"));
  std::remove(path.c_str());

  std::map<std::string, std::string> home = {{"HOME", "/home/u"}};
  auto hl = [&](const char* n) -> const char* {
    auto it = home.find(n);
    return it == home.end() ? nullptr : it->second.c_str();
  };
  EXPECT_EQ(default_config_path(hl), "/home/u/.config/granlab/config.json");
  home["XDG_CONFIG_HOME"] = "/x";
  EXPECT_EQ(default_config_path(hl), "/x/granlab/config.json");
}

// A token crosses the network in clear text only when the user says so.
TEST(Config, ClearTextTokenToARemoteServerNeedsInsecure) {
  auto none = [](const char*) -> const char* { return nullptr; };
  ConnectionFlags f;
  f.server = "lab.example.org:50551";
  f.token = "tok";
  const std::string e = usage_error([&] { resolve_connection(f, none, "/nonexistent/x"); });
  EXPECT_TRUE(contains(e, "lab.example.org:50551") && contains(e, "--insecure") && contains(e, "--token")) << e;
  f.insecure = true;
  EXPECT_EQ(resolve_connection(f, none, "/nonexistent/x").token, "tok");
  f.insecure = false;
  f.tls = true;
  EXPECT_TRUE(resolve_connection(f, none, "/nonexistent/x").tls);
  f.tls = false;
  for (const char* local : {"127.0.0.1:50551", "localhost:1", "[::1]:2", "unix:/run/granlab.sock"}) {
    f.server = local;
    EXPECT_EQ(resolve_connection(f, none, "/nonexistent/x").server, local);
  }
  f.server = "lab.example.org:50551";
  f.token.clear();
  EXPECT_TRUE(resolve_connection(f, none, "/nonexistent/x").token.empty());  // nothing secret to send
}

}  // namespace
}  // namespace granlab::cli
