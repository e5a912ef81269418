#include "server/http/read_pool.h"

namespace granlab::server::http {

Result<ReadPool::Lease> ReadPool::lease() {
  {
    std::lock_guard<std::mutex> lk(mu_);
    if (!idle_.empty()) {
      auto db = std::move(idle_.back());
      idle_.pop_back();
      return Lease(*this, std::move(db));
    }
  }
  GL_ASSIGN(auto db, Db::open(path_, /*read_only=*/true, busy_ms_));
  // Belt and braces: SQLITE_OPEN_READONLY already refuses writes; query_only
  // also refuses them through any attached database or pragma.
  GL_TRY(db->exec("PRAGMA query_only=1"));
  return Lease(*this, std::move(db));
}

void ReadPool::give_back(std::unique_ptr<Db> db) {
  std::lock_guard<std::mutex> lk(mu_);
  // More idle connections than HTTP threads would never be used.
  if (idle_.size() < 16) idle_.push_back(std::move(db));
}

}  // namespace granlab::server::http
