// The channel credentials the CLI and the worker share (rpc/channel.h).
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "rpc/channel.h"

namespace granlab::rpc {
namespace {

TEST(Channel, PlaintextWithoutTlsOrCaFile) {
  auto c = channel_credentials(false, "");
  ASSERT_TRUE(c.ok());
  EXPECT_NE(*c, nullptr);
}

TEST(Channel, AMissingCaFileIsNamed) {
  auto c = channel_credentials(true, "/nonexistent/ca.pem");
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().message(), "--ca-cert: cannot read '/nonexistent/ca.pem'");
}

TEST(Channel, ACaFileWithoutACertificateIsRefused) {
  const std::string path = ::testing::TempDir() + "not-a-cert.pem";
  std::ofstream(path) << "-----BEGIN PRIVATE KEY-----\nAAAA\n-----END PRIVATE KEY-----\n";
  auto c = channel_credentials(true, path);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("holds no PEM certificate"), std::string::npos);
  // A CA file alone asks for TLS too (the worker's --ca-cert without --tls).
  EXPECT_FALSE(channel_credentials(false, path).ok());
  std::remove(path.c_str());
}

}  // namespace
}  // namespace granlab::rpc
