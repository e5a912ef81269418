// The gnuplot driver: the script it writes and the images gnuplot makes.
#include "client/gnuplot.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "tests/client/image_check.h"

namespace granlab::plot {
namespace {

Figure two_series() {
  // Built in one aggregate initialisation: assigning short literals to the
  // strings one by one trips a false -Wrestrict in GCC 12's inlined memcpy.
  Figure f{.title = "it's a test", .xlabel = "x", .ylabel = "y"};
  f.width = 640;
  f.height = 480;
  Series a{"squares", "linespoints", "1:2", {}};
  Series b{"", "points pt 7", "1:2", {}};
  for (int i = 0; i < 5; ++i) {
    a.rows.push_back({double(i), double(i * i)});
    b.rows.push_back({double(i), i == 2 ? NAN : double(i)});
  }
  f.series = {a, b};
  return f;
}

TEST(Gnuplot, ScriptHoldsDataInlineAndQuotesTitles) {
  const std::string s = script(two_series());
  EXPECT_NE(s.find("$d0 << EOD\n0 0\n1 1\n2 4\n"), std::string::npos) << s;
  EXPECT_NE(s.find("2 NaN\n"), std::string::npos) << "NaN must stay a gap, not a number";
  EXPECT_NE(s.find("set title 'it''s a test'"), std::string::npos) << s;
  EXPECT_NE(s.find("$d1 using 1:2 with points pt 7 notitle"), std::string::npos) << s;
}

TEST(Gnuplot, RendersPngOfTheAskedSizeAndSvgWithEverySeries) {
  const auto dir = std::filesystem::temp_directory_path() / ("granlab-gnuplot-" + std::to_string(getpid()));
  const auto base = dir / "fig";
  ASSERT_TRUE(render(two_series(), base).ok());
  const auto size = png_size(base.string() + ".png");
  ASSERT_TRUE(size.has_value());
  EXPECT_EQ(size->first, 640);
  EXPECT_EQ(size->second, 480);
  EXPECT_EQ(svg_series_count(base.string() + ".svg"), 2);
  EXPECT_TRUE(std::filesystem::exists(base.string() + ".gp"));
  std::filesystem::remove_all(dir);
}

TEST(Gnuplot, ErrorsNameGnuplotsComplaint) {
  Figure f = two_series();
  f.preamble = {"set nonsense_option 3"};
  const auto base = std::filesystem::temp_directory_path() / ("granlab-gnuplot-bad-" + std::to_string(getpid()));
  Status st = render(f, base, {Format::kPng});
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("nonsense_option"), std::string::npos) << st.message();
  std::filesystem::remove(base.string() + ".gp");
  std::filesystem::remove(base.string() + ".png");
}

// The script gnuplot runs sits in a directory of mode 0700 (no other user
// can swap it for one of theirs between writing and running) that is gone
// afterwards. The script reports its own path and that mode, then fails on
// purpose so both come back in the error.
TEST(Gnuplot, RunsTheScriptFromAPrivateDirectoryItRemoves) {
  const std::string probe =
      "print 'path=' . ARG0\n"
      "print system(\"stat -c mode=%a \\\"$(dirname '\" . ARG0 . \"')\\\"\")\n"
      "exit status 3\n";
  const Status st = run_gnuplot("set terminal dumb", probe);
  ASSERT_FALSE(st.ok());
  const std::string& m = st.message();
  EXPECT_NE(m.find("mode=700"), std::string::npos) << m;
  const auto at = m.find("path=");
  ASSERT_NE(at, std::string::npos) << m;
  const std::filesystem::path script = m.substr(at + 5, m.find('\n', at) - at - 5);
  EXPECT_NE(script.string().find("/granlab-plot-"), std::string::npos) << script;
  EXPECT_FALSE(std::filesystem::exists(script.parent_path())) << script.parent_path() << " should be removed";
}

TEST(Gnuplot, RejectsAbsurdSizes) {
  Figure f = two_series();
  f.width = 0;
  EXPECT_EQ(render(f, "/tmp/never").code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace granlab::plot
