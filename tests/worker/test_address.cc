// The one loopback rule (core/address.h) for the server's listen policy and
// the CLI's and the worker's warning about a token sent without TLS. The
// server's own cases are in tests/server/test_store.cc.
#include "core/address.h"

#include <gtest/gtest.h>

namespace granlab {
namespace {

TEST(Address, LoopbackFormsTheClientAndWorkerUse) {
  EXPECT_TRUE(is_loopback_address("127.0.0.1:50551"));
  EXPECT_FALSE(is_loopback_address("10.0.0.5:50551"));
  EXPECT_TRUE(is_loopback_address("ipv4:127.0.0.1:50551"));
  EXPECT_FALSE(is_loopback_address("lab-server:50551"));
  EXPECT_TRUE(is_loopback_address("dns:///localhost:50551"));
  EXPECT_FALSE(is_loopback_address("127.example.org:50551"));  // the CLI's and the worker's copies said yes
  EXPECT_TRUE(is_loopback_address("ipv6:[::1]:50551"));
  EXPECT_FALSE(is_loopback_address("[::]:50551"));
  EXPECT_TRUE(is_loopback_address("::1"));  // bare: the server's copy said no
  EXPECT_FALSE(is_loopback_address("[::1"));
  EXPECT_TRUE(is_loopback_address("localhost"));
  EXPECT_TRUE(is_loopback_address("unix:/run/granlab.sock"));  // the CLI's and the worker's copies said no
}

}  // namespace
}  // namespace granlab
