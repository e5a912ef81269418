#include "server/http/http_server.h"

#include <sys/resource.h>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <type_traits>
#include <vector>

namespace beast = boost::beast;
namespace bhttp = boost::beast::http;
namespace net = boost::asio;
namespace ssl = boost::asio::ssl;
using tcp = boost::asio::ip::tcp;

namespace granlab::server::http {
namespace {

// Places for open connections, in total and per client address. A Ticket
// holds one place and gives it back when the connection's session ends.
class Admission {
 public:
  class Ticket {
   public:
    Ticket(Admission& a, std::string addr) : a_(a), addr_(std::move(addr)) {}
    ~Ticket() { a_.release(addr_); }
    Ticket(const Ticket&) = delete;
    Ticket& operator=(const Ticket&) = delete;

   private:
    Admission& a_;
    std::string addr_;
  };

  Admission(int total, int per_client) : total_(total), per_client_(per_client) {}

  std::unique_ptr<Ticket> admit(const std::string& addr) {
    std::lock_guard lk(mu_);
    if (open_ >= total_) return nullptr;
    auto it = per_.find(addr);
    if (it != per_.end() && it->second >= per_client_) return nullptr;
    ++per_[addr];
    ++open_;
    return std::make_unique<Ticket>(*this, addr);
  }

 private:
  void release(const std::string& addr) {
    std::lock_guard lk(mu_);
    --open_;
    if (--per_[addr] <= 0) per_.erase(addr);
  }

  std::mutex mu_;
  const int total_, per_client_;
  int open_ = 0;
  std::map<std::string, int> per_;
};

// What every connection's session shares with the server; held by
// shared_ptr so a session outliving stop() still finds it.
struct Shared {
  HttpLimits limits;
  RequestHandler handler;
  Admission admission;
  std::unique_ptr<ssl::context> tls;
  // Refusals are counted and logged at most every 10 s: a flood must not
  // fill the log either.
  std::mutex log_mu;
  std::chrono::steady_clock::time_point last_log{};
  long refused = 0;

  Shared(const HttpLimits& l, RequestHandler h)
      : limits(l), handler(std::move(h)), admission(l.max_connections, l.max_connections_per_client) {}

  void note_refused(const std::string& addr) {
    std::lock_guard lk(log_mu);
    ++refused;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_log < std::chrono::seconds(10)) return;
    last_log = now;
    spdlog::warn("dashboard: {} connection(s) refused over the limits ({} open in all, {} per client; last from {})",
                 refused, limits.max_connections, limits.max_connections_per_client, addr);
    refused = 0;
  }
};

bool is_parse_error(const beast::error_code& ec) {
  return ec.category() == bhttp::make_error_code(bhttp::error::bad_target).category();
}

template <class Stream>
class Session : public std::enable_shared_from_this<Session<Stream>> {
  static constexpr bool kTls = !std::is_same_v<Stream, beast::tcp_stream>;
  using Self = Session<Stream>;

 public:
  Session(tcp::socket&& socket, std::shared_ptr<Shared> sh, std::unique_ptr<Admission::Ticket> ticket,
          std::string addr)
      : stream_(make_stream(std::move(socket), *sh)),
        sh_(std::move(sh)),
        ticket_(std::move(ticket)),
        addr_(std::move(addr)),
        buffer_(sh_->limits.max_header_bytes + sh_->limits.max_body_bytes + 4096) {}

  void run() { net::dispatch(stream_.get_executor(), beast::bind_front_handler(&Self::begin, this->shared_from_this())); }

 private:
  static Stream make_stream(tcp::socket&& s, Shared& sh) {
    if constexpr (kTls) return Stream(std::move(s), *sh.tls);
    else return Stream(std::move(s));
  }
  beast::tcp_stream& lowest() { return beast::get_lowest_layer(stream_); }
  std::chrono::seconds deadline() const { return std::chrono::seconds(sh_->limits.request_deadline_s); }

  void begin() {
    // One deadline for the handshake and the first request together.
    lowest().expires_after(deadline());
    if constexpr (kTls) {
      stream_.async_handshake(ssl::stream_base::server,
                              beast::bind_front_handler(&Self::on_handshake, this->shared_from_this()));
    } else {
      read_request();
    }
  }

  void on_handshake(beast::error_code ec) {
    if (ec) return close();
    read_request();
  }

  void read_request() {
    parser_.emplace();
    parser_->header_limit(static_cast<std::uint32_t>(sh_->limits.max_header_bytes));
    parser_->body_limit(static_cast<std::uint64_t>(sh_->limits.max_body_bytes));
    bhttp::async_read(stream_, buffer_, *parser_, beast::bind_front_handler(&Self::on_read, this->shared_from_this()));
  }

  void on_read(beast::error_code ec, std::size_t) {
    if (ec == bhttp::error::header_limit || ec == bhttp::error::buffer_overflow)
      return refuse(431, "the request's header block is over " + std::to_string(sh_->limits.max_header_bytes) +
                             " bytes");
    if (ec == bhttp::error::body_limit)
      return refuse(413, "the request's body is over " + std::to_string(sh_->limits.max_body_bytes) + " bytes");
    // A client that closed, idled or trickled past the deadline gets nothing.
    if (ec && is_parse_error(ec) && ec != bhttp::error::end_of_stream && ec != bhttp::error::partial_message)
      return refuse(400, "malformed HTTP request: " + ec.message());
    if (ec) return close();

    auto& m = parser_->get();
    const auto fields = std::distance(m.begin(), m.end());
    if (fields > sh_->limits.max_headers)
      return refuse(431, "the request has " + std::to_string(fields) + " headers, more than " +
                             std::to_string(sh_->limits.max_headers));
    Request req;
    req.method = std::string(m.method_string());
    req.target = std::string(m.target());
    for (const auto& f : m) req.headers.emplace(std::string(f.name_string()), std::string(f.value()));
    req.body = std::move(m.body());
    req.remote_addr = addr_;
    version_ = m.version();
    keep_alive_ = m.keep_alive() && ++served_ < sh_->limits.max_requests_per_connection;
    Response res;
    try {
      sh_->handler(req, res);
    } catch (const std::exception& e) {
      spdlog::error("dashboard: a handler threw: {}", e.what());
      res = Response();
      res.status = 500;
      res.set_content(R"({"error":{"status":500,"message":"internal error"}})", "application/json");
    }
    write(std::move(res));
  }

  // An answer to a request that cannot be read, then the connection closes.
  void refuse(int status, const std::string& message) {
    keep_alive_ = false;
    version_ = 11;
    Response res;
    res.status = status;
    std::string quoted;
    for (char c : message) quoted += (c == '"' || c == '\\') ? ' ' : c;
    res.set_content("{\"error\":{\"status\":" + std::to_string(status) + ",\"message\":\"" + quoted + "\"}}",
                    "application/json");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Cache-Control", "no-store");
    write(std::move(res));
  }

  template <class Message>
  void fill(Message& out, const Response& res) {
    out.version(version_);
    out.result(static_cast<unsigned>(res.status));
    for (const auto& [k, v] : res.headers) out.set(k, v);
    out.keep_alive(keep_alive_);
  }

  void write(Response res) {
    lowest().expires_after(std::chrono::seconds(sh_->limits.write_timeout_s));
    if (!res.stream) {
      auto out = std::make_shared<bhttp::response<bhttp::string_body>>();
      fill(*out, res);
      out->body() = std::move(res.body);
      out->prepare_payload();
      bhttp::async_write(stream_, *out, [self = this->shared_from_this(), out](beast::error_code ec, std::size_t) {
        self->on_written(ec);
      });
      return;
    }
    auto head = std::make_shared<bhttp::response<bhttp::empty_body>>();
    fill(*head, res);
    head->chunked(true);
    auto sr = std::make_shared<bhttp::response_serializer<bhttp::empty_body>>(*head);
    source_ = std::move(res.stream);
    bhttp::async_write_header(stream_, *sr,
                              [self = this->shared_from_this(), head, sr](beast::error_code ec, std::size_t) {
                                if (ec) return self->close();
                                self->next_chunk();
                              });
  }

  void next_chunk() {
    for (;;) {
      Chunk c;
      try {
        c = source_();
      } catch (const std::exception&) {
        c.failed = true;
      }
      if (c.failed) return close();  // a truncated transfer, never a short table
      lowest().expires_after(std::chrono::seconds(sh_->limits.write_timeout_s));
      if (!c.data.empty()) {
        pending_ = std::move(c.data);
        const bool last = c.last;
        net::async_write(stream_, bhttp::make_chunk(net::buffer(pending_)),
                         [self = this->shared_from_this(), last](beast::error_code ec, std::size_t) {
                           if (ec) return self->close();
                           if (last) self->last_chunk();
                           else self->next_chunk();
                         });
        return;
      }
      if (c.last) return last_chunk();
    }
  }

  void last_chunk() {
    source_ = nullptr;
    net::async_write(stream_, bhttp::make_chunk_last(),
                     [self = this->shared_from_this()](beast::error_code ec, std::size_t) { self->on_written(ec); });
  }

  void on_written(beast::error_code ec) {
    if (ec || !keep_alive_) return close();
    // The next request on this connection has its own whole deadline.
    lowest().expires_after(deadline());
    read_request();
  }

  void close() {
    beast::error_code ec;
    lowest().socket().shutdown(tcp::socket::shutdown_send, ec);
    lowest().close();
  }

  Stream stream_;
  std::shared_ptr<Shared> sh_;
  std::unique_ptr<Admission::Ticket> ticket_;
  std::string addr_;
  beast::flat_buffer buffer_;
  std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
  unsigned version_ = 11;
  bool keep_alive_ = false;
  int served_ = 0;
  std::function<Chunk()> source_;
  std::string pending_;
};

// A connection over the limits: a 503 written without waiting (it fits the
// socket's send buffer) on plain HTTP, nothing under TLS, then closed, so a
// refused client never holds a descriptor.
void turn_away(tcp::socket& s, bool tls) {
  beast::error_code ec;
  if (!tls) {
    static const std::string answer =
        "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
        "Retry-After: 5\r\nContent-Length: 92\r\n\r\n"
        "{\"error\":{\"status\":503,\"message\":\"too many open connections to the dashboard; retry later\"}}";
    s.non_blocking(true, ec);
    if (!ec) s.write_some(net::buffer(answer), ec);
  }
  s.shutdown(tcp::socket::shutdown_both, ec);
  s.close(ec);
}

}  // namespace

struct HttpServer::Impl {
  net::io_context ioc;
  tcp::acceptor acceptor{ioc};
  net::steady_timer backoff{ioc};
  std::shared_ptr<Shared> sh;
  std::vector<std::thread> threads;
  int port = 0;
  std::once_flag stop_once;

  void accept() {
    acceptor.async_accept(net::make_strand(ioc),
                          [this](beast::error_code ec, tcp::socket s) { on_accept(ec, std::move(s)); });
  }

  void on_accept(beast::error_code ec, tcp::socket s) {
    if (ec == net::error::operation_aborted) return;  // stopping
    if (ec) {
      // Out of descriptors, or a connection reset before it was taken: the
      // backlog waits, and the loop never spins on the error.
      backoff.expires_after(std::chrono::milliseconds(100));
      backoff.async_wait([this](beast::error_code e) {
        if (!e) accept();
      });
      return;
    }
    beast::error_code e2;
    const auto ep = s.remote_endpoint(e2);
    if (!e2) {
      const std::string addr = ep.address().to_string();
      auto ticket = sh->admission.admit(addr);
      if (!ticket) {
        turn_away(s, sh->tls != nullptr);
        sh->note_refused(addr);
      } else if (sh->tls) {
        std::make_shared<Session<beast::ssl_stream<beast::tcp_stream>>>(std::move(s), sh, std::move(ticket), addr)
            ->run();
      } else {
        std::make_shared<Session<beast::tcp_stream>>(std::move(s), sh, std::move(ticket), addr)->run();
      }
    }
    accept();
  }
};

HttpServer::HttpServer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
HttpServer::~HttpServer() { stop(); }
int HttpServer::port() const { return impl_->port; }

void HttpServer::stop() {
  std::call_once(impl_->stop_once, [this] {
    net::post(impl_->acceptor.get_executor(), [this] {
      beast::error_code ec;
      impl_->acceptor.close(ec);
      impl_->backoff.cancel();
    });
    impl_->ioc.stop();
    for (auto& t : impl_->threads)
      if (t.joinable()) t.join();
  });
}

Result<std::unique_ptr<HttpServer>> HttpServer::start(const std::string& host, int port, const TlsFiles& tls,
                                                      const HttpLimits& limits, RequestHandler handler) {
  auto impl = std::make_unique<Impl>();
  impl->sh = std::make_shared<Shared>(limits, std::move(handler));
  if (tls.enabled()) {
    auto ctx = std::make_unique<ssl::context>(ssl::context::tls_server);
    ctx->set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 | ssl::context::no_sslv3 |
                     ssl::context::no_tlsv1 | ssl::context::no_tlsv1_1);
    try {
      ctx->use_certificate_chain_file(tls.cert_file);
      ctx->use_private_key_file(tls.key_file, ssl::context::pem);
    } catch (const boost::system::system_error&) {
      return Status::FailedPrecondition("--http: cannot load the TLS certificate '" + tls.cert_file + "' and key '" +
                                        tls.key_file + "'");
    }
    impl->sh->tls = std::move(ctx);
  }
  beast::error_code ec;
  tcp::resolver resolver(impl->ioc);
  auto found = resolver.resolve(host, std::to_string(port), tcp::resolver::numeric_service, ec);
  if (ec || found.empty()) return Status::InvalidArgument("--http: cannot resolve the host '" + host + "'");
  const tcp::endpoint ep = found.begin()->endpoint();
  impl->acceptor.open(ep.protocol(), ec);
  if (!ec) impl->acceptor.set_option(net::socket_base::reuse_address(true), ec);
  if (!ec) impl->acceptor.bind(ep, ec);
  if (!ec) impl->acceptor.listen(net::socket_base::max_listen_connections, ec);
  if (ec)
    return Status::Io("--http: cannot listen on '" + host + ":" + std::to_string(port) + "' (" + ec.message() + ")");
  impl->port = impl->acceptor.local_endpoint().port();
  impl->accept();
  Impl* p = impl.get();
  for (int i = 0; i < std::max(1, limits.threads); ++i) p->threads.emplace_back([p] { p->ioc.run(); });
  return std::unique_ptr<HttpServer>(new HttpServer(std::move(impl)));
}

long raise_descriptor_limit() {
  rlimit rl{};
  if (getrlimit(RLIMIT_NOFILE, &rl) != 0) return -1;
  rlim_t want = rl.rlim_max == RLIM_INFINITY ? rlim_t{1} << 20 : rl.rlim_max;
  if (want > rl.rlim_cur) {
    rlimit raised = rl;
    raised.rlim_cur = want;
    if (setrlimit(RLIMIT_NOFILE, &raised) == 0) return static_cast<long>(want);
  }
  return static_cast<long>(rl.rlim_cur);
}

}  // namespace granlab::server::http
