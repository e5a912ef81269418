#include "server/store_fault.h"

#include <sqlite3.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <iterator>
#include <random>
#include <string_view>

namespace granlab::server {
namespace {

// One row per class, in the order of the table in store_fault.h: the
// primary SQLite codes that fall in it (an extended code shares its
// primary's low byte; 0 ends the list), and what a client is told.
struct FaultClass {
  StatusCode code;
  const char* tag;    // the start of the Status message, which names the class
  const char* fault;  // what a client is told, after the tag
  const char* todo;   // and then what helps
  int primaries[4];
};

constexpr const char* kAdmin = "nothing was stored; an administrator must fix it";
constexpr FaultClass kClasses[] = {
    {StatusCode::kUnavailable, "store busy",
     "the server's database is locked by another process beyond the busy timeout", "nothing was stored, retry later",
     {SQLITE_BUSY, SQLITE_LOCKED}},
    {StatusCode::kResourceExhausted, "store full", "the server's database or its disk is full",
     "nothing was stored, retry after space is freed", {SQLITE_FULL}},
    {StatusCode::kIoError, "store read-only",
     "the server's store cannot be written (file permissions, a read-only mount)", kAdmin, {SQLITE_READONLY}},
    {StatusCode::kIoError, "store I/O error", "the server's disk failed to read or write its store", kAdmin,
     {SQLITE_IOERR, SQLITE_NOLFS}},
    {StatusCode::kIoError, "store cannot be opened",
     "the server cannot open its store file (moved, removed, not permitted, or its disk failed)", kAdmin,
     {SQLITE_CANTOPEN, SQLITE_PERM, SQLITE_AUTH}},
    // SQLite also reads a failing disk's EIO as a malformed file: say both.
    {StatusCode::kDataLoss, "store damaged",
     "the server's store reads as corrupt (a damaged file or a failing disk)", kAdmin,
     {SQLITE_CORRUPT, SQLITE_NOTADB}},
    // Last: every other code.
    {StatusCode::kInternal, "store error", "the server could not complete the request", nullptr, {}},
};

const FaultClass& class_of(int rc) {
  for (const FaultClass& c : kClasses)
    for (int p : c.primaries)
      if (p != 0 && p == (rc & 0xff)) return c;
  return std::end(kClasses)[-1];
}

// Short, unique enough to find one line in a day's log; random so that ids
// do not repeat across restarts.
std::string new_error_id() {
  static std::atomic<unsigned> counter{0};
  static const unsigned start = std::random_device{}();
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", start + 0x9e3779b9u * ++counter);
  return buf;
}

}  // namespace

Status sqlite_error(int rc, const std::string& what) {
  const FaultClass& c = class_of(rc);
  return Status::WithCode(c.code, std::string(c.tag) + ": " + what + " [" + sqlite3_errstr(rc) + ", code " +
                            std::to_string(rc) + "]");
}

ClientError client_error(const Status& s) {
  switch (s.code()) {
    case StatusCode::kOk:
    case StatusCode::kInvalidArgument:
    case StatusCode::kFailedPrecondition: return {s.code(), s.message()};
    default: break;
  }
  const FaultClass* c = nullptr;
  for (const FaultClass& k : kClasses)
    if (k.code == s.code() && std::string_view(s.message()).starts_with(k.tag)) c = &k;
  const std::string id = new_error_id();
  const bool passing = is_store_busy(s) || is_store_full(s);
  if (passing) spdlog::warn("error id {}: {}", id, s.ToString());
  else spdlog::error("error id {}: {}", id, s.ToString());
  std::string text = "internal server error: the server could not complete the request";
  if (c) text = std::string(c->tag) + ": " + c->fault + (c->todo ? std::string("; ") + c->todo : "");
  return {s.code(), text + " (error id " + id + "; the server log has the details)"};
}

}  // namespace granlab::server
