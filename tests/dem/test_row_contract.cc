// The row contract's table (dem/row_fields.h) against what depends on it:
// the rows a real run writes (every key in the table, with the table's type,
// and written when the table says), the output contract in
// docs/architecture.md (exactly the table's keys; failure reasons named in
// one sentence) and the keys python/granlab/records.py reads. The store's
// side is held to the table in tests/server/test_rows_rpc.cc.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "dem/records_json.h"
#include "dem/row_fields.h"
#include "dem/snapshot_json.h"
#include "protocol_fixture.h"

namespace granlab {
namespace {

using nlohmann::json;
using Keys = std::map<std::string, std::set<std::string>>;  // row type -> keys

std::string read_source(const std::string& path) {
  std::ifstream f(std::string(GRANLAB_SOURCE_DIR) + "/" + path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The table's keys of each row type written as `when`, or all of them.
Keys table_keys(std::optional<rows::Written> when = std::nullopt) {
  Keys out;
  for (const rows::Field& f : rows::kFields)
    if (!when || f.written == *when) out[std::string(f.row)].insert(std::string(f.key));
  return out;
}

std::set<std::string> union_of(const Keys& k) {
  std::set<std::string> out;
  for (const auto& [type, keys] : k) out.insert(keys.begin(), keys.end());
  return out;
}

// The keys of each row type in the code block after "## Output contract",
// and the failure keys named in the sentence "adds its reason instead: ...".
void docs_keys(Keys& rows, std::set<std::string>& reasons) {
  const std::string docs = read_source("docs/architecture.md");
  const auto at = docs.find("## Output contract");
  ASSERT_NE(at, std::string::npos) << "docs/architecture.md has no Output contract";
  const auto open = docs.find("```", at), close = docs.find("```", open + 3);
  ASSERT_NE(close, std::string::npos);
  const std::string block = docs.substr(open + 3, close - open - 3);
  const std::regex type_re(R"re(\{"type":"(\w+)")re"), key_re(R"re("([a-z_0-9]+)":)re");
  std::string type;
  std::istringstream lines(block);
  for (std::string line; std::getline(lines, line);) {
    std::smatch m;
    if (std::regex_search(line, m, type_re)) type = m[1];
    for (auto it = std::sregex_iterator(line.begin(), line.end(), key_re); it != std::sregex_iterator(); ++it)
      if (!type.empty()) rows[type].insert((*it)[1]);
  }
  const auto r = docs.find("adds its reason instead:", close);
  ASSERT_NE(r, std::string::npos);
  const std::string sentence = docs.substr(r, docs.find("\n\n", r) - r);
  const std::regex name_re("`([a-z_0-9]+)`");
  for (auto it = std::sregex_iterator(sentence.begin(), sentence.end(), name_re); it != std::sregex_iterator(); ++it)
    reasons.insert((*it)[1]);
}

const rows::Field* field(std::string_view type, std::string_view key) {
  for (const rows::Field& f : rows::row_fields(type))
    if (f.key == key) return &f;
  return nullptr;
}

// Strict: a number written from a double is a float even when integral, so
// an integer written as a double (the job row's limit_cycle once) shows.
bool has_type(const json& v, rows::Json t) {
  using enum rows::Json;
  switch (t) {
    case kString: return v.is_string();
    case kInteger: return v.is_number_integer();
    case kIntegerOrNull: return v.is_null() || v.is_number_integer();
    case kNumber: return v.is_number_float();
    case kNumberOrNull: return v.is_null() || v.is_number_float();
    case kBoolean: return v.is_boolean();
    case kCounts:
      return v.is_array() && std::all_of(v.begin(), v.end(), [](const json& c) { return c.is_number_unsigned(); });
    case kArray: return v.is_array();
    case kObject: return v.is_object();
  }
  return false;
}

// Every key of `row` is the table's, of its type; every kAlways key is there.
void expect_row_in_table(const json& row) {
  const std::string type = row.value("type", "");
  ASSERT_TRUE(field(type, "type")) << "the table has no row type '" << type << "': " << row.dump().substr(0, 200);
  for (const auto& [k, v] : row.items()) {
    const rows::Field* f = field(type, k);
    if (!f) {
      ADD_FAILURE() << "the " << type << " row's key '" << k << "' is not in dem/row_fields.h";
      continue;
    }
    EXPECT_TRUE(has_type(v, f->json)) << "the " << type << " row's '" << k << "' = " << v.dump().substr(0, 80)
                                      << " is not of the table's type";
  }
  const Keys always = table_keys(rows::kAlways);
  for (const auto& k : always.at(type))
    EXPECT_TRUE(row.contains(k)) << "the " << type << " row lacks '" << k << "', which the table says is always there";
}

// Every row a tiny real run writes: its scene, states, cycles, job and a snapshot.
std::vector<json> real_rows() {
  std::vector<json> out = protocol_test::tiny_reference().rows;
  auto p = Protocol::create(protocol_test::parse_or_die(protocol_test::kTiny));
  EXPECT_TRUE(p.ok());
  if (!p.ok()) return out;
  auto m = measure(p->system(), MeasureParams{});
  EXPECT_TRUE(m.ok());
  if (!m.ok()) return out;
  out.push_back(to_json(take_snapshot(p->system(), *m, 1, 0, true, "start")));
  out.push_back(scene_row(p->system().scene()));
  return out;
}

TEST(RowContract, TheDocsListEveryKeyTheWorkerWrites) {
  Keys documented;
  std::set<std::string> doc_reasons;
  docs_keys(documented, doc_reasons);
  Keys table = table_keys(), reasons = table_keys(rows::kReason);
  // The sentence names every reason, and the keys a failure drops.
  const std::set<std::string> reason_keys = union_of(reasons), dropped = union_of(table_keys(rows::kIfComputed));
  for (const auto& k : reason_keys)
    EXPECT_TRUE(doc_reasons.count(k)) << "docs/architecture.md does not name the failure reason '" << k << "'";
  for (const auto& k : doc_reasons)
    EXPECT_TRUE(reason_keys.count(k) || dropped.count(k))
        << "docs/architecture.md names '" << k << "' as written only on a failure or a success; the table does not";
  for (std::string_view t : rows::kRowTypes) {
    const std::string type(t);
    std::set<std::string> expected;
    std::set_difference(table[type].begin(), table[type].end(), reasons[type].begin(), reasons[type].end(),
                        std::inserter(expected, expected.end()));
    for (const auto& k : expected)
      EXPECT_TRUE(documented[type].count(k)) << "docs/architecture.md's " << type << " row lacks '" << k << "'";
    for (const auto& k : documented[type])
      EXPECT_TRUE(expected.count(k)) << "docs/architecture.md lists '" << k << "' in the " << type
                                     << " row, which dem/row_fields.h does not (or lists as a failure reason)";
  }
  for (const auto& [type, keys] : documented)
    EXPECT_TRUE(table.count(type)) << "docs/architecture.md documents a " << type << " row the table lacks";

  Keys written;
  for (const json& r : real_rows()) {
    expect_row_in_table(r);
    for (const auto& [k, v] : r.items()) written[r.value("type", "")].insert(k);
  }
  // A key the table keeps that no row ever has is a stale key (failure
  // reasons excepted: a tiny run's fits succeed).
  for (const rows::Field& f : rows::kFields)
    if (f.written != rows::kReason) {
      EXPECT_TRUE(written[std::string(f.row)].count(std::string(f.key)))
          << "dem/row_fields.h lists '" << f.key << "' in the " << f.row << " row, which no row of a run has";
    }
}

std::set<std::string> keys_of(const json& j) {
  std::set<std::string> out;
  for (const auto& [k, v] : j.items()) out.insert(k);
  return out;
}

// The Written column: with every fit there, the kAlways and kIfComputed keys;
// with none, the kAlways keys and every reason.
TEST(RowContract, TheTableSaysWhenAKeyIsWritten) {
  const Keys always = table_keys(rows::kAlways), computed = table_keys(rows::kIfComputed),
             reasons = table_keys(rows::kReason);
  auto with = [](std::set<std::string> a, const std::set<std::string>& b) {
    a.insert(b.begin(), b.end());
    return a;
  };
  CycleRecord fitted;
  fitted.cycle = 1;
  fitted.mohr = fitted.mohr_lw = fitted.mohr_c0 = MohrFit{};
  fitted.bulk = BulkModulusAnalysis{};
  fitted.bulk->fit = BulkPowerLawFit{};
  EXPECT_EQ(keys_of(to_json(fitted)), with(always.at("cycle"), computed.at("cycle")));
  CycleRecord failed;
  failed.cycle = 1;
  EXPECT_EQ(keys_of(to_json(failed)), with(always.at("cycle"), reasons.at("cycle")));
  expect_row_in_table(to_json(fitted));
  expect_row_in_table(to_json(failed));

  JobRecord job;
  job.phi_min_deg = 21.0;
  job.limit_cycle = 3;
  EXPECT_EQ(keys_of(to_json(job)), always.at("job"));
  job.phi_min_deg.reset();
  EXPECT_EQ(keys_of(to_json(job)), with(always.at("job"), reasons.at("job")));
  expect_row_in_table(to_json(job));
}

// ROW_KEYS in python/granlab/records.py: each a key of the table, and each
// row key the module reads (row["k"], row.get("k")) listed there.
TEST(RowContract, ThePythonReaderReadsTheTablesKeys) {
  const std::string py = read_source("python/granlab/records.py");
  const auto at = py.find("\nROW_KEYS = {");
  ASSERT_NE(at, std::string::npos) << "python/granlab/records.py has no ROW_KEYS";
  const std::string decl = py.substr(at, py.find("\n}", at) - at);
  const std::regex type_re(R"re("(\w+)": \(([^)]*)\))re"), name_re(R"re("(\w+)")re");
  std::set<std::string> listed;
  int types = 0;
  for (auto t = std::sregex_iterator(decl.begin(), decl.end(), type_re); t != std::sregex_iterator(); ++t, ++types) {
    const std::string type = (*t)[1], names = (*t)[2];
    for (auto n = std::sregex_iterator(names.begin(), names.end(), name_re); n != std::sregex_iterator(); ++n) {
      EXPECT_TRUE(field(type, (*n)[1].str())) << "records.py reads '" << (*n)[1] << "' of the " << type
                                              << " row, which dem/row_fields.h does not list";
      listed.insert((*n)[1]);
    }
  }
  EXPECT_EQ(types, 2) << "ROW_KEYS as this test reads it: " << decl;
  const std::regex read_re(R"re(row(?:\.get\(|\[)"(\w+)")re");
  std::set<std::string> read;
  for (auto it = std::sregex_iterator(py.begin(), py.end(), read_re); it != std::sregex_iterator(); ++it)
    read.insert((*it)[1]);
  ASSERT_FALSE(read.empty());
  EXPECT_EQ(read, listed) << "the row keys records.py reads against its ROW_KEYS";
}

}  // namespace
}  // namespace granlab
