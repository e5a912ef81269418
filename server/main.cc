// granlab-server: the job server (gRPC + SQLite + local worker pool) and its
// token administration.
//
//   granlab-server serve [--listen 127.0.0.1:50551] [--db granlab.db] [--workers N] ...
//   granlab-server token add NAME [--admin|--worker] [--db FILE]
//   granlab-server token list [--db FILE]
//   granlab-server token revoke NAME [--db FILE]
//
// Exit codes: 0 success, 1 runtime failure, 2 refused configuration (bad
// flag values, a non-loopback address without TLS, a missing worker binary),
// 4 a --db file that is damaged or not a granlab store (refused unchanged;
// the message says how to recover).
#include <CLI/CLI.hpp>

#include <pthread.h>
#include <signal.h>
#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <iostream>
#include <thread>

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "common/version.h"
#include "server/http/dashboard.h"
#include "server/pool.h"
#include "server/server.h"
#include "server/store.h"

namespace {

using namespace granlab;
using namespace granlab::server;

constexpr const char* kPoolUser = "local-pool";

int fail(int code, const std::string& msg) {
  std::fprintf(stderr, "granlab-server: %s\n", msg.c_str());
  return code;
}

// A refused configuration is exit 2; an unusable store file exit 4 (a
// service manager should not restart on it: it stays unusable until an
// administrator acts); a failure while running is exit 1.
int exit_code(const granlab::Status& s) {
  if (s.code() == granlab::StatusCode::kDataLoss) return 4;
  return s.code() == granlab::StatusCode::kInvalidArgument || s.code() == granlab::StatusCode::kFailedPrecondition
             ? 2
             : 1;
}

struct ServeArgs {
  std::string listen = "127.0.0.1:50551";
  std::string db = "granlab.db";
  int workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  std::string worker_bin;
  int lease_seconds = 30;
  int max_attempts = 3;
  int max_jobs = 10000;
  int max_watches = 256;
  int max_watches_per_user = 32;
  int max_memory_mib = 1024;
  int max_threads = 0;
  std::string tls_cert, tls_key;
  std::string auth = "auto";
  std::string port_file;
  std::string log_level = "info";
  std::string http;  // dashboard address; empty: no dashboard
  int http_threads = 8;
  int http_max_connections = 256;
  int http_max_per_client = 32;
  std::string http_port_file;
  std::string reports;  // programme reports served at /reports
  std::string physics_version = granlab::kPhysicsVersion;
  double stats_every_s = 60;
};

void write_port_file(const std::string& path, int port) {
  // Renamed into place so a script polling for it never reads half a number.
  std::ofstream pf(path + ".tmp");
  pf << port << "\n";
  pf.close();
  if (!pf || std::rename((path + ".tmp").c_str(), path.c_str()) != 0) spdlog::error("cannot write {}", path);
}

// A store made before the server's umask, or copied, may be open to other
// users: said at start, with the command that closes it.
void warn_if_readable_by_others(const std::string& db) {
  for (const std::string& f : {db, db + "-wal", db + "-shm"}) {
    struct stat st {};
    if (stat(f.c_str(), &st) != 0 || (st.st_mode & 077) == 0) continue;
    spdlog::warn("{} is readable or writable by other users (mode {:04o}): it holds every sweep and the token "
                 "hashes; run `chmod 600 {}*`",
                 f, st.st_mode & 07777, db);
  }
}

ServerOptions server_options(const ServeArgs& a, AuthMode mode) {
  ServerOptions so;
  so.listen = a.listen;
  so.auth = mode;
  so.tls_cert_file = a.tls_cert;
  so.tls_key_file = a.tls_key;
  so.queue.lease_seconds = a.lease_seconds;
  so.queue.max_attempts = a.max_attempts;
  so.limits.max_jobs = a.max_jobs;
  so.max_watch_streams = a.max_watches;
  so.max_watch_streams_per_user = a.max_watches_per_user;
  so.memory_quota_bytes = static_cast<std::size_t>(a.max_memory_mib) << 20;
  so.max_threads = a.max_threads;
  so.physics_version = a.physics_version;
  so.stats_every_s = a.stats_every_s;
  so.local_plaintext_port = a.workers > 0;
  return so;
}

// What serve() started, stopped in the one order that loses nothing.
struct Running {
  Store* store = nullptr;
  std::unique_ptr<Server> server;
  std::unique_ptr<Pool> pool;
  std::unique_ptr<http::Dashboard> dashboard;

  // The workers checkpoint over gRPC while they stop, so the server keeps
  // serving until the pool is gone. The dashboard only reads: it goes first.
  void stop() {
    if (dashboard) dashboard->stop();
    if (pool) {
      pool->stop();
      auto released = server->queue().release_leases(kPoolUser);
      if (released.ok() && *released > 0)
        spdlog::info("requeued {} job(s) of the local pool from their last checkpoints", *released);
      (void)store->tokens().delete_tokens_of(kPoolUser);
    }
    if (server) server->shutdown();
  }
};

Status start_pool(const ServeArgs& a, Running& r) {
  if (a.workers <= 0) {
    spdlog::info("no local pool (--workers 0): start workers with `granlab-worker serve --server ADDR`");
    return Status::Ok();
  }
  // A fresh worker credential per start; the previous run's is dead.
  GL_TRY(r.store->tokens().delete_tokens_of(kPoolUser).status());
  GL_ASSIGN(std::string token, r.store->tokens().create_token(kPoolUser, Role::kWorker));
  PoolOptions po;
  po.workers = a.workers;
  po.worker_bin = a.worker_bin.empty() ? default_worker_bin() : a.worker_bin;
  // On a plaintext unix socket there is no TCP port: the pool dials the
  // socket itself (its workers' token is checked there like anywhere).
  const bool plain_unix = a.listen.starts_with("unix:") && a.tls_cert.empty();
  po.server_address = plain_unix ? a.listen : "127.0.0.1:" + std::to_string(r.server->local_port());
  po.token = token;
  GL_ASSIGN(r.pool, Pool::start(po));
  spdlog::info("local pool: {} worker(s) of {}", a.workers, po.worker_bin);
  return Status::Ok();
}

Status start_dashboard(const ServeArgs& a, AuthMode mode, Running& r) {
  if (a.http.empty()) return Status::Ok();
  http::DashboardOptions dopt;
  dopt.listen = a.http;
  dopt.db_path = a.db;
  dopt.tls_cert_file = a.tls_cert;
  dopt.tls_key_file = a.tls_key;
  dopt.auth = mode;
  dopt.reports_dir = a.reports;
  dopt.activity = &r.server->activity();
  dopt.limits.threads = a.http_threads;
  dopt.limits.max_connections = a.http_max_connections;
  dopt.limits.max_connections_per_client = a.http_max_per_client;
  // Tokenless loopback callers are the local admin on gRPC only on a
  // loopback TCP address in auto mode (a unix socket checks its peer's uid,
  // which a TCP dashboard cannot): the dashboard follows gRPC.
  const bool tls = !a.tls_cert.empty() || !a.tls_key.empty();
  auto grpc_required = check_listen_policy(a.listen, tls, mode);
  dopt.loopback_is_local = grpc_required.ok() && !*grpc_required && !a.listen.starts_with("unix");
  // HTTP clients may hold at most a quarter of the descriptors.
  const long fds = http::raise_descriptor_limit();
  if (fds > 0 && dopt.limits.max_connections > fds / 4) {
    spdlog::warn("--http-max-connections {} lowered to {}: a quarter of the {} descriptors this process may open",
                 dopt.limits.max_connections, fds / 4, fds);
    dopt.limits.max_connections = static_cast<int>(fds / 4);
  }
  GL_ASSIGN(r.dashboard, http::Dashboard::start(*r.store, dopt));
  if (!a.http_port_file.empty()) write_port_file(a.http_port_file, r.dashboard->port());
  return Status::Ok();
}

int serve(const ServeArgs& a) {
  // Block the stop signals in every thread (threads inherit the mask) and
  // take them synchronously below with sigwait: no async handler, no races.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);

  const AuthMode mode = a.auth == "required" ? AuthMode::kRequired : AuthMode::kAuto;
  const bool tls = !a.tls_cert.empty() || !a.tls_key.empty();
  // Policy first, before touching the database: refusing must change nothing.
  if (auto p = check_listen_policy(a.listen, tls, mode); !p.ok()) return fail(2, p.status().message());
  if (!a.http.empty())
    if (auto p = check_listen_policy(a.http, tls, mode); !p.ok()) return fail(2, "--http: " + p.status().message());

  warn_if_readable_by_others(a.db);
  // Room for gRPC, the store and the dashboard's capped clients together.
  spdlog::debug("descriptor limit {}", http::raise_descriptor_limit());
  auto store = Store::open(a.db);
  if (!store.ok()) return fail(exit_code(store.status()), store.status().message());
  spdlog::info("database {} (schema version {})", a.db, Store::latest_schema_version());
  spdlog::info("build {}, physics version {}{}", granlab::kGitDescribe, granlab::kPhysicsVersion,
               a.physics_version == granlab::kPhysicsVersion
                   ? std::string()
                   : "; new jobs are queued for physics version " + a.physics_version + " (--physics-version)");

  Running r;
  r.store = store->get();
  auto server = Server::start(**store, server_options(a, mode));
  if (!server.ok()) return fail(exit_code(server.status()), server.status().message());
  r.server = std::move(*server);
  Status started = start_pool(a, r);
  if (started.ok()) started = start_dashboard(a, mode, r);
  if (!started.ok()) {
    r.stop();
    return fail(exit_code(started), started.message());
  }
  // Written after the pool starts so a script that waits for it can submit at once.
  if (!a.port_file.empty()) write_port_file(a.port_file, r.server->port());
  std::printf("granlab-server: listening on %s (port %d)\n", a.listen.c_str(), r.server->port());
  if (r.dashboard)
    std::printf("granlab-server: dashboard on %s://%s/ (port %d)\n", a.tls_cert.empty() ? "http" : "https",
                a.http.c_str(), r.dashboard->port());
  std::fflush(stdout);

  int sig = 0;
  sigwait(&stop_signals, &sig);
  spdlog::info("{}: shutting down", sig == SIGINT ? "SIGINT" : "SIGTERM");
  r.stop();
  spdlog::info("stopped");
  return 0;
}

int token_add(const std::string& db, const std::string& name, bool admin, bool worker) {
  if (name == "local" || name == kPoolUser)
    return fail(2, "name '" + name + "' is reserved (the tokenless loopback admin and the local pool)");
  auto store = Store::open(db);
  if (!store.ok()) return fail(exit_code(store.status()), store.status().message());
  const Role role = admin ? Role::kAdmin : worker ? Role::kWorker : Role::kUser;
  auto tok = (*store)->tokens().create_token(name, role);
  if (!tok.ok()) return fail(exit_code(tok.status()), tok.status().message());
  std::fprintf(stderr, "granlab-server: new %s token for '%s' (shown once; only its SHA-256 is stored):\n",
               role_name(role), name.c_str());
  std::printf("%s\n", tok->c_str());
  return 0;
}

int token_list(const std::string& db) {
  auto store = Store::open(db);
  if (!store.ok()) return fail(exit_code(store.status()), store.status().message());
  auto list = (*store)->tokens().list_tokens();
  if (!list.ok()) return fail(1, list.status().message());
  std::printf("%-5s %-24s %-7s %-21s %-21s %s\n", "id", "name", "role", "created", "last used", "sha256");
  for (const TokenInfo& t : *list)
    std::printf("%-5lld %-24s %-7s %-21s %-21s %s...\n", static_cast<long long>(t.id), t.name.c_str(),
                role_name(t.role), t.created_at.c_str(), t.last_used_at.empty() ? "-" : t.last_used_at.c_str(),
                t.sha256_prefix.c_str());
  return 0;
}

int token_revoke(const std::string& db, const std::string& name) {
  auto store = Store::open(db);
  if (!store.ok()) return fail(exit_code(store.status()), store.status().message());
  auto n = (*store)->tokens().delete_tokens_of(name);
  if (!n.ok()) return fail(1, n.status().message());
  std::fprintf(stderr, "granlab-server: revoked %d token(s) of '%s'\n", *n, name.c_str());
  return *n > 0 ? 0 : 1;
}

CLI::App* add_serve_command(CLI::App& app, ServeArgs& sa) {
  auto* serve_cmd = app.add_subcommand("serve", "run the server");
  // A whole-number option that shows its default and refuses values outside [lo, hi].
  auto bounded = [serve_cmd](const char* name, auto& value, const char* help, auto lo, auto hi) {
    serve_cmd->add_option(name, value, help)->capture_default_str()->check(CLI::Range(lo, hi));
  };
  serve_cmd->add_option("--listen", sa.listen, "address to listen on; port 0 picks a free port")
      ->capture_default_str();
  serve_cmd->add_option("--db", sa.db, "SQLite database file (created and migrated if needed)")->capture_default_str();
  bounded("--workers", sa.workers, "local worker processes (0 = none)", 0, 4096);
  serve_cmd->add_option("--worker-bin", sa.worker_bin, "granlab-worker executable (default: next to granlab-server)");
  bounded("--lease-seconds", sa.lease_seconds,
          "a job's lease without heartbeat (workers heartbeat every third of it; 1-2 s only for fault tests)", 1, 86400);
  bounded("--max-attempts", sa.max_attempts, "expired leases before a job is FAILED", 1, 1000);
  bounded("--max-jobs-per-sweep", sa.max_jobs, "largest sweep accepted", 1, 10000000);
  bounded("--max-watches", sa.max_watches,
          "concurrent Watch streams; one more gets RESOURCE_EXHAUSTED (clients retry)", 1, 100000);
  bounded("--max-watches-per-user", sa.max_watches_per_user,
          "of those, how many one user may hold; one more gets RESOURCE_EXHAUSTED", 1, 100000);
  bounded("--max-memory-mib", sa.max_memory_mib,
          "memory the gRPC transport may hold for all calls together, MiB; beyond it reading slows and calls are "
          "refused (bounds what huge bodies can pin on plaintext ports)",
          64, 1 << 20);
  bounded("--max-threads", sa.max_threads,
          "threads serving calls; one call more gets RESOURCE_EXHAUSTED (0 = --max-watches + 128)", 0, 1 << 20);
  auto* cert = serve_cmd->add_option("--tls-cert", sa.tls_cert, "PEM certificate chain (enables TLS)");
  auto* key = serve_cmd->add_option("--tls-key", sa.tls_key, "PEM private key");
  cert->needs(key);
  key->needs(cert);
  serve_cmd->add_option("--auth", sa.auth, "auto: tokens optional on loopback; required: always")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "required"}));
  serve_cmd->add_option("--port-file", sa.port_file, "write the bound port to this file once serving");
  serve_cmd->add_option("--http", sa.http,
                        "serve the dashboard (pages and /api/v1) on HOST:PORT; non-loopback needs --tls-cert/--tls-key");
  bounded("--http-threads", sa.http_threads, "threads answering dashboard requests (a slow client holds none)", 1,
          1024);
  bounded("--http-max-connections", sa.http_max_connections,
          "open dashboard connections, all clients together (beyond: 503)", 1, 100000);
  bounded("--http-max-per-client", sa.http_max_per_client,
          "open dashboard connections from one client address (beyond: 503)", 1, 100000);
  serve_cmd->add_option("--http-port-file", sa.http_port_file, "write the dashboard's bound port to this file");
  serve_cmd->add_option("--reports", sa.reports,
                        "a folder of programme reports (granlab-programme ... --out DIR/NAME) the dashboard serves "
                        "at /reports, to admins")
      ->check(CLI::ExistingDirectory);
  serve_cmd->add_option("--stats-every-s", sa.stats_every_s,
                        "log a 'load:' line this often while workers call: workers, rows/s, the store's commit time "
                        "and how busy its writer is, queue depth (0: never; also on the dashboard's /server page)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 86400.0));
  serve_cmd->add_option("--physics-version", sa.physics_version,
                        "queue new jobs for workers of this physics version (granlab-worker --version) instead of the "
                        "server's own: for workers built with other flags or another compiler")
      ->capture_default_str();
  serve_cmd->add_option("--log-level", sa.log_level, "trace, debug, info, warn, error")
      ->capture_default_str()
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));

  return serve_cmd;
}

struct TokenArgs {
  std::string db = "granlab.db", name;
  bool admin = false, worker = false;
  CLI::App *add = nullptr, *list = nullptr, *revoke = nullptr;
};

void add_token_commands(CLI::App& app, TokenArgs& t) {
  auto* token_cmd = app.add_subcommand("token", "manage access tokens");
  token_cmd->require_subcommand(1);
  t.add = token_cmd->add_subcommand("add", "create a token for NAME and print it once");
  t.add->add_option("name", t.name, "user (or worker) name")->required();
  auto* fa = t.add->add_flag("--admin", t.admin, "the token may see and cancel every sweep");
  auto* fw = t.add->add_flag("--worker", t.worker, "the token may only call the worker RPCs");
  fa->excludes(fw);
  t.add->add_option("--db", t.db, "SQLite database file")->capture_default_str();
  t.list = token_cmd->add_subcommand("list", "list tokens (names, roles, hash prefixes; never the tokens)");
  t.list->add_option("--db", t.db, "SQLite database file")->capture_default_str();
  t.revoke = token_cmd->add_subcommand("revoke", "delete every token of NAME");
  t.revoke->add_option("name", t.name, "user name")->required();
  t.revoke->add_option("--db", t.db, "SQLite database file")->capture_default_str();
}

}  // namespace

int main(int argc, char** argv) {
  // Every file the server creates (the store and its -wal/-shm, which
  // SQLite makes with the store's mode, port files) is its user's alone:
  // the store holds every sweep and the token hashes.
  umask(077);
  auto logger = spdlog::stderr_color_mt("granlab-server");
  logger->set_pattern("%Y-%m-%d %H:%M:%S.%e [%^%l%$] %v");
  spdlog::set_default_logger(logger);

  CLI::App app{"granlab-server: the granlab job server (gRPC API, SQLite store, local worker pool)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", granlab::version_text("granlab-server"));
  ServeArgs sa;
  CLI::App* serve_cmd = add_serve_command(app, sa);
  TokenArgs t;
  add_token_commands(app, t);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (*serve_cmd) {
    spdlog::set_level(spdlog::level::from_str(sa.log_level));
    return serve(sa);
  }
  if (*t.add) return token_add(t.db, t.name, t.admin, t.worker);
  if (*t.list) return token_list(t.db);
  if (*t.revoke) return token_revoke(t.db, t.name);
  return 2;
}
