// User text in the server log: control characters escaped, length bounded,
// so a sweep name or an error text cannot forge a log line.
#include "server/log_text.h"

#include <gtest/gtest.h>

#include "server_process.h"

namespace granlab::server {
namespace {

TEST(LogText, EscapesControlCharactersAndTheBackslashKeepsUtf8) {
  EXPECT_EQ(log_text("a\nb\tc\rd"), "a\\nb\\tc\\rd");
  EXPECT_EQ(log_text("\x1b[2J\x07\x7f"), "\\x1b[2J\\x07\\x7f");
  EXPECT_EQ(log_text(std::string("nul\0end", 7)), "nul\\x00end");
  EXPECT_EQ(log_text("C:\\x"), "C:\\\\x");  // so an escape in the log always came from us
  EXPECT_EQ(log_text("μ = 0.3 – β"), "μ = 0.3 – β");
}

TEST(LogText, BoundsTheLengthAndSaysHowMuchWasLeftOut) {
  EXPECT_EQ(log_text(std::string(10, 'x'), 4), "xxxx...(+6 bytes)");
  EXPECT_EQ(log_text(std::string(4, 'x'), 4), "xxxx");
  EXPECT_EQ(log_text(std::string(300, 'y')).size(), 200u + std::string("...(+100 bytes)").size());
}

// A real server: a sweep whose name carries a newline and a fake log line
// shows up as one escaped line.
TEST(LogText, ASweepNameCannotForgeAServerLogLine) {
  testing::TempDir dir;
  testing::ServerProcess server(dir, 0);
  ASSERT_GT(server.port(), 0) << server.log();
  const auto r = testing::run_cli(dir, server.port(),
                                  "submit --mu 0.3 --cycles 1 --quiet --name \"$(printf 'evil\\n[forged] job 9 done')\"");
  ASSERT_EQ(r.code, 0) << r.err;
  server.stop();
  const std::string log = server.log();
  EXPECT_NE(log.find("'evil\\n[forged] job 9 done'"), std::string::npos) << log;
  EXPECT_EQ(log.find("\n[forged]"), std::string::npos) << log;
}

}  // namespace
}  // namespace granlab::server
