// Child processes and /proc readings for granlab-service-bench.
#pragma once

#include <sys/resource.h>
#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace granlab::bench {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0);
void fail_msg(const std::string& m);

// fork/exec argv with stdout/stderr redirected to files ("" = inherit).
pid_t spawn(const std::vector<std::string>& argv, const std::string& out, const std::string& err);

// utime + stime of a live process, seconds.
std::optional<double> proc_cpu_s(pid_t pid);

// A "Key:" line's value in /proc/PID/status ("" when absent).
std::string proc_status_field(pid_t pid, const std::string& key);

// Waits for a child up to timeout_s; returns its wait status or nullopt.
std::optional<int> wait_child(pid_t pid, double timeout_s, struct rusage* ru = nullptr);

std::string read_file(const std::filesystem::path& p);

// The directory of this executable (the current one when it cannot be told).
std::filesystem::path self_dir();

// The type of the filesystem that holds dir ("?" when /proc/mounts does not say).
std::string filesystem_type(const std::filesystem::path& dir);

}  // namespace granlab::bench
