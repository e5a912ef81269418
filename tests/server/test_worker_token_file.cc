// `granlab-worker serve --token-file` / GRANLAB_TOKEN_FILE: the way
// Slurm, Kubernetes and systemd hand the worker its token without putting it
// on a command line. Real server and worker processes on loopback.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "server_process.h"

namespace granlab::server {
namespace {

using testing::ServerProcess;
using testing::TempDir;

int exit_status(const std::string& cmd) {
  const int rc = std::system(cmd.c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(WorkerTokenFile, AValidFileServesABadOneIsRefusedAMissingOneIsAUsageError) {
  TempDir dir;
  ServerProcess server(dir, 0, "", "tok.db");
  ASSERT_GT(server.port(), 0) << server.log();
  const std::string good = dir.file("worker.token"), bad = dir.file("bad.token"), log = dir.file("w.log");
  ASSERT_EQ(exit_status(std::string(GRANLAB_SERVER_BIN) + " token add w --worker --db " + server.db() + " > " + good +
                        " 2>/dev/null"),
            0);
  std::ofstream(bad) << "not-a-token\n";
  const std::string worker = std::string(GRANLAB_WORKER_BIN) + " serve --server 127.0.0.1:" +
                             std::to_string(server.port()) + " --max-idle-s 2";  // room for a slow start
  // A valid token file: the worker connects with it and exits 0 when idle.
  EXPECT_EQ(exit_status("GRANLAB_TOKEN_FILE=" + good + " " + worker + " 2> " + log), 0) << testing::slurp(log);
  EXPECT_NE(testing::slurp(log).find("(plaintext, token)"), std::string::npos) << testing::slurp(log);
  EXPECT_EQ(exit_status(worker + " --token-file " + good + " 2>/dev/null"), 0);
  // A file with a wrong token: the server refuses the credential (exit 3).
  EXPECT_EQ(exit_status("GRANLAB_TOKEN_FILE=" + bad + " " + worker + " 2>/dev/null"), 3);
  // The file wins over GRANLAB_TOKEN; an explicit --token wins over the file.
  EXPECT_EQ(exit_status("GRANLAB_TOKEN=wrong GRANLAB_TOKEN_FILE=" + good + " " + worker + " 2>/dev/null"), 0);
  EXPECT_EQ(exit_status("GRANLAB_TOKEN_FILE=" + bad + " " + worker + " --token \"$(cat " + good + ")\" 2>/dev/null"),
            0);
  // Missing or empty file: a usage error before any connection (exit 2).
  EXPECT_EQ(exit_status(worker + " --token-file " + dir.file("missing") + " 2>/dev/null"), 2);
  std::ofstream(dir.file("empty"));
  EXPECT_EQ(exit_status("GRANLAB_TOKEN_FILE=" + dir.file("empty") + " " + worker + " 2>/dev/null"), 2);
}

// A worker token in clear text to a server off this machine is refused
// (exit 2, before any call) unless --insecure; TEST-NET-1 is never reached.
TEST(WorkerTokenFile, AClearTextTokenToARemoteServerNeedsInsecure) {
  TempDir dir;
  const std::string log = dir.file("w.log");
  const std::string worker = std::string(GRANLAB_WORKER_BIN) + " serve --server 192.0.2.1:50551 --max-idle-s 0.5";
  EXPECT_EQ(exit_status("GRANLAB_TOKEN=glt_x " + worker + " 2> " + log), 2);
  EXPECT_NE(testing::slurp(log).find("refusing to send the token in clear text to 192.0.2.1:50551"),
            std::string::npos)
      << testing::slurp(log);
  // With --insecure it serves (here: finds nothing and idles out, exit 0).
  EXPECT_EQ(exit_status("GRANLAB_TOKEN=glt_x " + worker + " --insecure 2> " + log), 0) << testing::slurp(log);
  EXPECT_NE(testing::slurp(log).find("--insecure: the token is sent in clear text"), std::string::npos);
  // Without a token there is nothing to protect.
  EXPECT_EQ(exit_status(worker + " 2>/dev/null"), 0);
}

}  // namespace
}  // namespace granlab::server
