#include "server/store.h"

namespace granlab::server {

Result<std::unique_ptr<Store>> Store::open(const std::string& path, Options opt) {
  GL_ASSIGN(auto db, Database::open(path, std::move(opt)));
  return std::unique_ptr<Store>(new Store(std::move(db)));
}

Store::Store(std::unique_ptr<Database> db)
    : db_(std::move(db)), tokens_(*db_), sweeps_(*db_), reports_(*db_), tables_(*db_) {}

Store::~Store() = default;

}  // namespace granlab::server
