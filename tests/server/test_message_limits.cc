// How much an unauthenticated peer can make the server hold: a request body
// larger than the receive limit is refused without the server buffering it.
// A real granlab-server process (tokens required), its peak RSS read from
// /proc before and after.
#include <gtest/gtest.h>
#include <grpcpp/grpcpp.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "granlab.grpc.pb.h"
#include "dem/protocol.h"
#include "dem/scene.h"
#include "server_process.h"
#include "server_test_util.h"

namespace granlab::server {
namespace {

namespace v1 = granlab::v1;
using testing::peak_rss_kb;

// granlab-server serve --auth required on loopback, optionally with TLS
// and a memory quota; the database gets a user token first.
struct RequiredAuthServer {
  testing::TempDir dir;
  pid_t pid = 0;
  int port = 0;
  std::string token, cert;
  explicit RequiredAuthServer(bool tls, int memory_mib = 0) {
    const std::string port_file = dir.file("port"), db = dir.file("s.db"), log = dir.file("server.log");
    const std::string tok_file = dir.file("tok");
    if (std::system((std::string(GRANLAB_SERVER_BIN) + " token add u --db " + db + " > " + tok_file + " 2>/dev/null")
                        .c_str()) == 0)
      token = testing::slurp(tok_file).substr(0, testing::slurp(tok_file).find('\n'));
    std::vector<std::string> args = {GRANLAB_SERVER_BIN, "serve", "--listen", "127.0.0.1:0", "--db", db,
                                     "--workers", "0", "--auth", "required", "--port-file", port_file};
    if (tls) {
      cert = dir.file("cert.pem");
      const std::string key = dir.file("key.pem");
      const std::string gen = "openssl req -x509 -newkey rsa:2048 -nodes -days 1 -subj /CN=localhost -addext "
                              "subjectAltName=IP:127.0.0.1,DNS:localhost -keyout " + key + " -out " + cert +
                              " >/dev/null 2>&1";
      if (std::system(gen.c_str()) != 0) return;
      args.insert(args.end(), {"--tls-cert", cert, "--tls-key", key});
    }
    if (memory_mib > 0) args.insert(args.end(), {"--max-memory-mib", std::to_string(memory_mib)});
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid = fork();
    if (pid == 0) {
      dup2(fd, 2);
      dup2(fd, 1);
      execv(argv[0], argv.data());
      _exit(127);
    }
    ::close(fd);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < deadline && !std::filesystem::exists(port_file))
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    port = std::atoi(testing::slurp(port_file).c_str());
  }
  ~RequiredAuthServer() {
    if (pid > 0) {
      kill(pid, SIGKILL);
      waitpid(pid, nullptr, 0);
    }
  }
  std::shared_ptr<grpc::Channel> channel() const {
    grpc::ChannelArguments args;
    args.SetMaxSendMessageSize(-1);
    std::shared_ptr<grpc::ChannelCredentials> creds = grpc::InsecureChannelCredentials();
    if (!cert.empty()) {
      grpc::SslCredentialsOptions o;
      o.pem_root_certs = testing::slurp(cert);
      creds = grpc::SslCredentials(o);
    }
    return grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(port), creds, args);
  }
};

// Two 64 MiB bodies without a token, one to each service; returns the growth
// of the server's peak RSS in kB. Every call must be refused.
long peak_growth_kb_after_two_unauthenticated_64MiB_bodies(const RequiredAuthServer& server) {
  auto channel = server.channel();
  auto user = v1::Granlab::NewStub(channel);
  auto worker = v1::Worker::NewStub(channel);
  {
    // Warm up, so the connection and gRPC's first-call allocations are in the baseline.
    grpc::ClientContext ctx;
    v1::ListSweepsResponse r;
    EXPECT_EQ(user->ListSweeps(&ctx, {}, &r).error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const long before = peak_rss_kb(server.pid);
  EXPECT_GT(before, 0);
  const std::string big(64u << 20, 'x');
  for (int k = 0; k < 2; ++k) {
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    grpc::Status st;
    if (k == 0) {
      v1::SubmitSweepRequest req;
      req.mutable_spec()->set_name(big);
      v1::SubmitSweepResponse resp;
      st = user->SubmitSweep(&ctx, req, &resp);
    } else {
      v1::ReportRequest req;
      req.set_job_id(1);
      req.set_json(big);
      v1::ReportResponse resp;
      st = worker->Report(&ctx, req, &resp);
    }
    EXPECT_TRUE(st.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED ||
                st.error_code() == grpc::StatusCode::UNAUTHENTICATED)
        << k << ": " << st.error_code() << " " << st.error_message();
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const long after = peak_rss_kb(server.pid);
  std::printf("server peak RSS %ld kB before, %ld kB after (+%ld kB)\n", before, after, after - before);
  return after - before;
}

// On a TLS port the token is checked on the metadata (TokenGate): the
// bodies are refused unread, and a valid token still gets through.
TEST(MessageLimits, OnTlsAnUnauthenticated64MiBBodyIsRefusedUnread) {
  if (testing::kUnderAsan) GTEST_SKIP() << "peak RSS under ASan counts its quarantine";
  RequiredAuthServer server(true);
  if (server.cert.empty() || server.port == 0) GTEST_SKIP() << "no openssl CLI to make a test certificate";
  ASSERT_FALSE(server.token.empty());
  EXPECT_LT(peak_growth_kb_after_two_unauthenticated_64MiB_bodies(server), 4 * 1024);
  auto user = v1::Granlab::NewStub(server.channel());
  grpc::ClientContext ctx;
  ctx.AddMetadata("authorization", "Bearer " + server.token);
  v1::ListSweepsResponse r;
  const grpc::Status st = user->ListSweeps(&ctx, {}, &r);
  EXPECT_TRUE(st.ok()) << st.error_message();
  grpc::ClientContext bad;
  bad.AddMetadata("authorization", "Bearer glt_0000");
  EXPECT_EQ(user->ListSweeps(&bad, {}, &r).error_code(), grpc::StatusCode::UNAUTHENTICATED);
}

// On a plaintext port gRPC reads a body before any check can run; the
// memory quota bounds what such callers can make the server hold. The quota
// counts gRPC's buffers, not the process: the peak grew by 64-90 MB over
// runs with a 64 MiB quota, by 185 MB without one.
TEST(MessageLimits, OnPlaintextTheMemoryQuotaBoundsWhatBodiesCanPin) {
  if (testing::kUnderAsan) GTEST_SKIP() << "peak RSS under ASan counts its quarantine";
  RequiredAuthServer server(false, 64);
  ASSERT_GT(server.port, 0);
  EXPECT_LT(peak_growth_kb_after_two_unauthenticated_64MiB_bodies(server), (64 + 48) * 1024);
}

// A worker's channel that sends and receives messages of any size, so the
// server's own limit is what a test meets.
std::unique_ptr<v1::Worker::Stub> unlimited_worker(testing::LiveServer& srv) {
  grpc::ChannelArguments args;
  args.SetMaxSendMessageSize(-1);
  args.SetMaxReceiveMessageSize(-1);
  return v1::Worker::NewStub(grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(srv.port()),
                                                       grpc::InsecureChannelCredentials(), args));
}

// Queues one job of this scene and leases it.
v1::LeaseResponse lease_one(testing::LiveServer& srv, v1::Worker::Stub& worker, const Scene& sc) {
  NewJob nj;
  nj.scene_json = sc.canonical();
  nj.scene_hash = sc.hash();
  const std::int64_t owner = srv.store().tokens().local_admin()->user_id;
  EXPECT_TRUE(srv.store().sweeps().submit_sweep(owner, "t", "{}", granlab::kPhysicsVersion, {nj}).ok());
  v1::LeaseResponse lease;
  EXPECT_TRUE(worker.Lease(testing::LiveServer::ctx().get(), testing::worker_lease(), &lease).ok());
  EXPECT_TRUE(lease.has_job());
  return lease;
}

grpc::Status upload_chunks(v1::Worker::Stub& worker, const v1::LeaseResponse& lease, const std::string& data,
                           std::int64_t total_bytes) {
  v1::ReportResponse rr;
  auto ctx = testing::LiveServer::ctx();
  auto w = worker.UploadCheckpointChunks(ctx.get(), &rr);
  for (std::size_t at = 0; at < data.size(); at += 1u << 16) {
    v1::CheckpointChunk c;
    if (at == 0) {
      c.set_job_id(lease.job_id());
      c.set_lease_id(lease.lease_id());
      c.set_next_index(0);
      c.set_total_bytes(total_bytes);
    }
    c.set_data(data.substr(at, 1u << 16));
    if (!w->Write(c)) break;
  }
  w->WritesDone();
  return w->Finish();
}

// The checkpoint the next lease of the job hands out.
std::string released_and_leased_again(v1::Worker::Stub& worker, const v1::LeaseResponse& lease) {
  v1::ReleaseRequest rel;
  rel.set_job_id(lease.job_id());
  rel.set_lease_id(lease.lease_id());
  v1::ReportResponse rr;
  EXPECT_TRUE(worker.Release(testing::LiveServer::ctx().get(), rel, &rr).ok());
  v1::LeaseResponse again;
  EXPECT_TRUE(worker.Lease(testing::LiveServer::ctx().get(), testing::worker_lease(), &again).ok());
  EXPECT_TRUE(again.has_job());
  return again.checkpoint();
}

// A real checkpoint larger than one message (the limit made small here, as
// a full-size scene's is larger than the default) travels in chunks and comes
// back byte for byte with the next lease; in one message it is refused, and a
// chunk stream whose bytes do not add up to total_bytes stores nothing.
TEST(MessageLimits, ACheckpointLargerThanOneMessageUploadsInChunks) {
  ServerOptions opt;
  opt.queue.max_report_bytes = opt.queue.max_snapshot_bytes = 4u << 10;
  testing::LiveServer srv(opt);
  auto sc = Scene::from_json(nlohmann::json::parse(
      R"({"width_rmax":30,"height_rmax":60,"cycles":1,"eps_max":0.05,"polydispersity":0.5})"));
  ASSERT_TRUE(sc.ok());
  auto proto = Protocol::create(*sc);
  ASSERT_TRUE(proto.ok()) << proto.status().message();
  const std::string data = proto->checkpoint();
  ASSERT_GT(data.size(), message_limit(opt));
  auto worker = unlimited_worker(srv);
  const v1::LeaseResponse lease = lease_one(srv, *worker, *sc);

  v1::CheckpointRequest one;
  one.set_job_id(lease.job_id());
  one.set_lease_id(lease.lease_id());
  one.set_data(data);
  v1::ReportResponse rr;
  EXPECT_EQ(worker->UploadCheckpoint(testing::LiveServer::ctx().get(), one, &rr).error_code(),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  const grpc::Status short_total = upload_chunks(*worker, lease, data, static_cast<std::int64_t>(data.size()) - 1);
  EXPECT_EQ(short_total.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << short_total.error_message();
  const grpc::Status ok = upload_chunks(*worker, lease, data, static_cast<std::int64_t>(data.size()));
  ASSERT_TRUE(ok.ok()) << ok.error_message();
  const std::string back = released_and_leased_again(*worker, lease);
  EXPECT_EQ(back.size(), data.size());
  EXPECT_TRUE(back == data);
}

// The server stores only a checkpoint the job could resume from: bytes that
// are not one, a damaged one and another scene's are refused, whole or in
// chunks, and the job keeps the checkpoint it had.
TEST(MessageLimits, ACheckpointTheJobCouldNotResumeFromIsRefused) {
  testing::LiveServer srv;
  auto sc = Scene::from_json(nlohmann::json::parse(testing::tiny_scene()));
  nlohmann::json other_json = nlohmann::json::parse(testing::tiny_scene());
  other_json["seed"] = 7;
  auto other = Scene::from_json(other_json);
  ASSERT_TRUE(sc.ok() && other.ok());
  auto mine = Protocol::create(*sc);
  auto theirs = Protocol::create(*other);
  ASSERT_TRUE(mine.ok() && theirs.ok());
  const std::string good = mine->checkpoint();
  std::string damaged = good;
  damaged[damaged.size() / 2] ^= 0x20;
  auto worker = unlimited_worker(srv);
  const v1::LeaseResponse lease = lease_one(srv, *worker, *sc);

  auto upload_one = [&](const std::string& data) {
    v1::CheckpointRequest ck;
    ck.set_job_id(lease.job_id());
    ck.set_lease_id(lease.lease_id());
    ck.set_data(data);
    v1::ReportResponse rr;
    return worker->UploadCheckpoint(testing::LiveServer::ctx().get(), ck, &rr);
  };
  ASSERT_TRUE(upload_one(good).ok());
  struct Case {
    const char* what;
    std::string data;
    const char* says;
  };
  for (const Case& c : {Case{"not a checkpoint", std::string("\0binary\xff", 8), "checksum"},
                        Case{"one flipped bit", damaged, "checksum"},
                        Case{"another scene's", theirs->checkpoint(), "different scene"}}) {
    for (const grpc::Status& s : {upload_one(c.data), upload_chunks(*worker, lease, c.data, c.data.size())}) {
      EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT) << c.what;
      EXPECT_NE(s.error_message().find(c.says), std::string::npos) << c.what << ": " << s.error_message();
      EXPECT_NE(s.error_message().find("nothing was stored"), std::string::npos) << s.error_message();
    }
  }
  EXPECT_TRUE(released_and_leased_again(*worker, lease) == good);
}

}  // namespace
}  // namespace granlab::server
