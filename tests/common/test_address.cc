// The one loopback rule (common/address.h) for the server's listen policy and
// the CLI's and the worker's warning about a token sent without TLS.
#include "common/address.h"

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

TEST(Address, TheServersListenAddresses) {
  EXPECT_TRUE(is_loopback_address("127.1.2.3:0"));  // all of 127/8
  EXPECT_TRUE(is_loopback_address("localhost:1"));
  EXPECT_TRUE(is_loopback_address("[::1]:50551"));
  EXPECT_FALSE(is_loopback_address("0.0.0.0:50551"));  // every interface
  EXPECT_FALSE(is_loopback_address("192.168.1.5:50551"));
}

}  // namespace
}  // namespace granlab
