#include "server/store_fault.h"

#include <sqlite3.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <random>
#include <string_view>

namespace granlab::server {
namespace {

struct FaultClass {
  StatusCode code;
  const char* tag;   // the start of the Status message, which names the class
  const char* user;  // what a client is told, after the tag
};

// The order is the order of the table in store_fault.h.
constexpr FaultClass kBusy{StatusCode::kUnavailable, "store busy",
                           "the server's database is locked by another process beyond the busy timeout; nothing was "
                           "stored, retry later"};
constexpr FaultClass kFull{StatusCode::kResourceExhausted, "store full",
                           "the server's database or its disk is full; nothing was stored, retry after space is freed"};
constexpr FaultClass kReadOnly{StatusCode::kIoError, "store read-only",
                               "the server's store cannot be written; nothing was stored; an administrator must fix "
                               "it (file permissions, a read-only mount)"};
constexpr FaultClass kIo{StatusCode::kIoError, "store I/O error",
                         "the server's disk failed to read or write its store; nothing was stored; an administrator "
                         "must fix it"};
constexpr FaultClass kCantOpen{StatusCode::kIoError, "store cannot be opened",
                               "the server cannot open its store file (moved, removed or not permitted); nothing was "
                               "stored; an administrator must fix it"};
// SQLite also reads a failing disk's EIO as a malformed file: say both.
constexpr FaultClass kDamaged{StatusCode::kDataLoss, "store damaged",
                              "the server's store reads as corrupt (a damaged file or a failing disk); nothing was "
                              "stored; an administrator must fix it"};
constexpr FaultClass kOther{StatusCode::kInternal, "store error", "the server could not complete the request"};
constexpr const FaultClass* kAll[] = {&kBusy, &kFull, &kReadOnly, &kIo, &kCantOpen, &kDamaged, &kOther};

const FaultClass& class_of(int rc) {
  switch (rc & 0xff) {
    case SQLITE_BUSY:
    case SQLITE_LOCKED: return kBusy;
    case SQLITE_FULL: return kFull;
    case SQLITE_READONLY: return kReadOnly;
    case SQLITE_IOERR:
    case SQLITE_NOLFS: return kIo;
    case SQLITE_CANTOPEN:
    case SQLITE_PERM:
    case SQLITE_AUTH: return kCantOpen;
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB: return kDamaged;
    default: return kOther;
  }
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
  for (const FaultClass* k : kAll)
    if (k->code == s.code() && std::string_view(s.message()).starts_with(k->tag)) c = k;
  const std::string id = new_error_id();
  const bool passing = is_store_busy(s) || is_store_full(s);
  if (passing) spdlog::warn("error id {}: {}", id, s.ToString());
  else spdlog::error("error id {}: {}", id, s.ToString());
  const std::string text = c ? std::string(c->tag) + ": " + c->user : "internal server error: the server could not "
                                                                        "complete the request";
  return {s.code(), text + " (error id " + id + "; the server log has the details)"};
}

}  // namespace granlab::server
