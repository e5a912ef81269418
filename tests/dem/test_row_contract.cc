// The output contract in docs/architecture.md against the rows a real run
// writes: every key a row has is documented, and every documented key is in
// the rows (failure reasons excepted: the docs name them in one sentence).
#include <gtest/gtest.h>

#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

#include "dem/records_json.h"
#include "dem/snapshot_json.h"
#include "protocol_fixture.h"

namespace granlab {
namespace {

using nlohmann::json;
using Keys = std::map<std::string, std::set<std::string>>;  // row type -> keys

std::string read_docs() {
  std::ifstream f(std::string(GRANLAB_SOURCE_DIR) + "/docs/architecture.md");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// The keys of each row type in the code block after "## Output contract",
// and the failure keys named in the sentence "adds its reason instead: ...".
void docs_keys(Keys& rows, std::set<std::string>& reasons) {
  const std::string docs = read_docs();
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

TEST(RowContract, TheDocsListEveryKeyTheWorkerWrites) {
  Keys documented;
  std::set<std::string> reasons;
  docs_keys(documented, reasons);
  ASSERT_FALSE(reasons.empty());
  const auto& ref = protocol_test::tiny_reference();
  Keys written;
  for (const json& r : ref.rows)
    for (const auto& [k, v] : r.items()) written[r["type"].get<std::string>()].insert(k);
  auto p = Protocol::create(protocol_test::parse_or_die(protocol_test::kTiny));
  ASSERT_TRUE(p.ok());
  auto m = measure(p->system(), MeasureParams{});
  ASSERT_TRUE(m.ok());
  const json snapshot = to_json(take_snapshot(p->system(), *m, 1, 0, true, "start"));
  const json scene = scene_row(p->system().scene());
  for (const auto& [k, v] : snapshot.items()) written["snapshot"].insert(k);
  for (const auto& [k, v] : scene.items()) written["scene"].insert(k);

  for (const char* type : {"scene", "state", "cycle", "snapshot", "job"}) {
    const auto& doc = documented[type];
    ASSERT_FALSE(doc.empty()) << "the contract documents no " << type << " row";
    for (const auto& k : written[type])
      EXPECT_TRUE(doc.count(k) || reasons.count(k)) << "the " << type << " row's key '" << k << "' is not documented";
    for (const auto& k : doc)
      EXPECT_TRUE(written[type].count(k) || reasons.count(k))
          << "docs/architecture.md lists '" << k << "' in the " << type << " row, which no row has";
  }
}

}  // namespace
}  // namespace granlab
