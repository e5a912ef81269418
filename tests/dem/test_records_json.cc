// The job row's integer fields must be JSON integers: the server checks their
// type (server/records.cc) and rejected every job that reached a limit cycle
// while limit_cycle was written as a double (found by the Slurm test).
#include <gtest/gtest.h>

#include "dem/records_json.h"

namespace granlab {

TEST(RecordsJson, JobRowLimitCycleIsAnInteger) {
  JobRecord r;
  r.cycles = 8;
  r.limit_cycle = 3;
  const nlohmann::json j = to_json(r);
  ASSERT_TRUE(j["limit_cycle"].is_number_integer()) << j.dump();
  EXPECT_EQ(j["limit_cycle"].get<int>(), 3);
  EXPECT_EQ(j["limit_cycle"].dump(), "3");
  r.limit_cycle.reset();
  EXPECT_TRUE(to_json(r)["limit_cycle"].is_null());
}

}  // namespace granlab
