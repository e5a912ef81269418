// The store's schema as an ordered list of migrations. A database records the
// last migration applied in schema_version; Store::open applies the rest, each
// in its own transaction. Never edit a released migration: append a new one.
#pragma once

#include <vector>

namespace granlab::server {

struct Migration {
  int version;
  const char* description;
  const char* sql;
  // A table rebuild (SQLite's way to change a constraint): run with foreign
  // keys off, checked with foreign_key_check before the commit.
  bool rebuilds_tables = false;
};

const std::vector<Migration>& migrations();

// The measures the states and cycles tables read from each row's JSON
// (migrations 7 and 8), in their column order.
const std::vector<const char*>& state_json_columns();
const std::vector<const char*>& cycle_json_columns();

}  // namespace granlab::server
