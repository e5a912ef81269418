// Unit tests of the CLI's progress display (client/progress.h): bars,
// durations, job fractions and ETAs, the sweep ETA over workers, the lines and
// frame `granlab watch` draws. No server involved.
#include <gtest/gtest.h>

#include <string>

#include "client/progress.h"
#include "client/table_format.h"

namespace granlab::cli {
namespace {

bool starts_with(const std::string& s, const std::string& p) { return s.rfind(p, 0) == 0; }
bool contains(const std::string& s, const std::string& p) { return s.find(p) != std::string::npos; }

TEST(Progress, BarsAndDurations) {
  EXPECT_EQ(render_bar(0.5, 10), "[#####-----]");
  EXPECT_EQ(render_bar(0.0, 4), "[----]");
  EXPECT_EQ(render_bar(1.0, 4), "[####]");
  EXPECT_EQ(render_bar(1.7, 4), "[####]");
  EXPECT_EQ(render_bar(-1, 4), "[----]");
  EXPECT_EQ(render_bar(0.3, 10), "[###-------]");
  EXPECT_EQ(format_duration(-1), "?");
  EXPECT_EQ(format_duration(42), "42s");
  EXPECT_EQ(format_duration(185), "3m05s");
  EXPECT_EQ(format_duration(7500), "2h05m");
  EXPECT_EQ(format_duration(3 * 86400 + 4 * 3600), "3d04h");
}

TEST(Progress, FractionsAndEta) {
  JobView running;
  running.state = JobState::kRunning;
  running.cycle = 3;
  running.cycles_planned = 10;
  EXPECT_DOUBLE_EQ(job_fraction(running), 0.2);  // from cycles when the ETA is unknown
  running.wall_s = 30;
  running.eta_s = 90;
  EXPECT_DOUBLE_EQ(job_fraction(running), 0.25);  // from the server's ETA when known
  JobView done;
  done.state = JobState::kDone;
  done.wall_s = 100;
  JobView queued;
  queued.state = JobState::kQueued;
  SweepView s;
  s.jobs = 4;
  s.done = 1;
  s.running = 1;
  s.queued = 2;
  const std::vector<JobView> jobs = {running, done, queued, queued};
  EXPECT_DOUBLE_EQ(sweep_fraction(s, jobs), (1 + 0.25) / 4);
  // The running job is of the finished job's kind: it ends when that one did
  // (100 - 30 s), then the two queued run one after the other on its worker.
  EXPECT_DOUBLE_EQ(sweep_eta(s, jobs), 70 + 2 * 100.0);
  SweepView fresh = s;
  fresh.done = 0;
  EXPECT_LT(sweep_eta(fresh, {running, queued, queued}), 0);  // no finished job to time the queue by
}

namespace {
JobView eta_job(JobState state, double eta_s, double wall_s, const char* kind, int cycle = 2) {
  JobView v;
  v.state = state;
  v.eta_s = eta_s;
  v.wall_s = wall_s;
  v.kind = kind;
  v.cycle = cycle;
  return v;
}
}  // namespace

// The sweep ETA on a case computed by hand: 2 workers busy with jobs of a
// kind none of which has finished, whose server estimates say 60 s and 20 s
// left; 1 job of another kind done in 100 s; 3 queued of unknown kind, each
// priced at the finished job's 100 s and given to the earliest free worker:
// 20 -> 120, 60 -> 160, 120 -> 220 s.
TEST(Progress, SweepEtaHandComputed) {
  const JobView done = eta_job(JobState::kDone, 0, 100, "b"), queued = eta_job(JobState::kQueued, -1, 0, "", 0);
  SweepView s;
  s.jobs = 6, s.running = 2, s.done = 1, s.queued = 3;
  EXPECT_DOUBLE_EQ(sweep_eta(s, {eta_job(JobState::kRunning, 60, 5, "a"), eta_job(JobState::kRunning, 20, 5, "a"),
                                 done, queued, queued, queued}),
                   220);
  // Never sooner than the longest running job: the 500 s job still runs.
  const JobView a = eta_job(JobState::kRunning, 500, 5, "a"), b = eta_job(JobState::kRunning, 10, 5, "a");
  s.jobs = 4, s.queued = 1;
  EXPECT_DOUBLE_EQ(sweep_eta(s, {a, b, done, queued}), 500);
  // Nothing queued: the longest running job.
  s.jobs = 3, s.queued = 0;
  EXPECT_DOUBLE_EQ(sweep_eta(s, {a, b, done}), 500);
}

// The demo's case: 4 s in, one non-rotating job done in 4 s, the server's
// state-time estimates of the running jobs in their first cycle say 573 s
// ("ETA 9m33s"; the sweep ended 10 s later). The running non-rotating job
// ends when its finished twin did; the rotating one, in its first cycle with
// none of its kind finished, cannot be told yet: "estimating". Once it has
// finished a cycle its server estimate (from the previous cycle) is used.
TEST(Progress, SweepEtaIgnoresFirstCycleStateTimesWhenAJobOfTheKindHasFinished) {
  const JobView done = eta_job(JobState::kDone, 0, 4, "rot=off");
  const JobView off = eta_job(JobState::kRunning, 573, 3, "rot=off", 1);
  JobView on = eta_job(JobState::kRunning, 573, 3, "rot=on", 1);
  const JobView queued_off = eta_job(JobState::kQueued, -1, 0, "rot=off", 0);
  SweepView s;
  s.jobs = 4, s.running = 2, s.done = 1, s.queued = 1;
  EXPECT_LT(sweep_eta(s, {done, off, on, queued_off}), 0);
  on.cycle = 2, on.eta_s = 6;
  // off ends at 1 s and takes the queued job (4 s): 5 s; on ends at 6 s.
  EXPECT_DOUBLE_EQ(sweep_eta(s, {done, off, on, queued_off}), 6);
  s.running = 1, s.jobs = 3;
  EXPECT_DOUBLE_EQ(sweep_eta(s, {done, off, queued_off}), 1 + 4);
}

TEST(Progress, EstimatingBeforeAFigure) {
  SweepView s;
  s.id = 1;
  s.jobs = 6;
  s.queued = 6;
  const std::string first = render_sweep_line(s, {}, 20);
  EXPECT_TRUE(contains(first, "estimating")) << first;
  EXPECT_FALSE(contains(first, "ETA ?")) << first;
  // A running job on its first state: no ETA yet.
  JobView j;
  j.id = 1, j.state = JobState::kRunning, j.cycle = 1, j.cycles_planned = 1, j.states_done = 1;
  const std::string line = render_job_line(j, 10);
  EXPECT_TRUE(contains(line, "estimating")) << line;
  EXPECT_FALSE(contains(line, "ETA ?")) << line;
  EXPECT_EQ(eta_text(-1), "estimating");
  EXPECT_EQ(eta_text(185), "ETA 3m05s");
}

TEST(Progress, LinesAndFrame) {
  EXPECT_EQ(job_params_label(R"({"mu":0.1,"polydispersity":0.5,"angularity":0,"rotation":false,"seed":2})"),
            "mu=0.1 delta=0.5 beta=0 rot=off seed=2");
  JobView j;
  j.id = 17;
  j.state = JobState::kRunning;
  j.cycle = 3;
  j.cycles_planned = 15;
  j.states_done = 120;
  j.eta_s = 80;
  j.wall_s = 20;
  j.params = "mu=0.1";
  const std::string line = render_job_line(j, 10);
  EXPECT_TRUE(contains(line, "job 17")) << line;
  EXPECT_TRUE(contains(line, "running")) << line;
  EXPECT_TRUE(contains(line, "[##--------]")) << line;
  EXPECT_TRUE(contains(line, "cycle  3/15")) << line;
  EXPECT_TRUE(contains(line, "120 states")) << line;
  EXPECT_TRUE(contains(line, "ETA 1m20s")) << line;
  EXPECT_TRUE(contains(line, "mu=0.1")) << line;

  std::vector<JobView> two(2);
  two[0].param_list = job_params(R"({"mu":0.1,"polydispersity":0.5,"seed":1})");
  two[1].param_list = job_params(R"({"mu":0.2,"polydispersity":0.5,"seed":1})");
  label_varying_params(two);
  EXPECT_EQ(two[0].params, "mu=0.1");  // delta and seed are the same for both
  EXPECT_EQ(two[1].params, "mu=0.2");

  SweepView s;
  s.id = 3;
  s.jobs = 30;
  s.queued = 29;
  s.running = 1;
  std::vector<JobView> jobs(30);
  for (int i = 0; i < 30; ++i) jobs[i].id = i + 1, jobs[i].state = JobState::kQueued;
  jobs[20].state = JobState::kRunning;
  const auto frame = render_watch_frame(s, jobs, 5, 200);
  ASSERT_EQ(frame.size(), 1u + 5u);
  EXPECT_TRUE(starts_with(frame[0], "sweep 3")) << frame[0];
  bool running_shown = false;
  for (const auto& l : frame) running_shown |= contains(l, "job 21 ");
  EXPECT_TRUE(running_shown);
  EXPECT_TRUE(contains(frame.back(), "26 more jobs (26 queued)")) << frame.back();
  EXPECT_EQ(display_width(fit_width(std::string(50, 'x'), 20)), 20u);
}

}  // namespace
}  // namespace granlab::cli
