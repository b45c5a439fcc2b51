// HTTP session: request reading, reply marshalling, whole and streamed responses.
#include "server/http_session.h"

#include <algorithm>
#include <boost/asio/dispatch.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/write.hpp>
#include <boost/beast/websocket/rfc6455.hpp>
#include <cctype>
#include <iostream>
#include <limits>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace testbed::server::detail {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using beast::error_code;

std::string str(beast::string_view s) { return std::string(s.data(), s.size()); }

std::string format_endpoint(const tcp::endpoint& endpoint) {
  const std::string address = endpoint.address().to_string();
  return (endpoint.address().is_v6() ? "[" + address + "]" : address) + ":" +
         std::to_string(endpoint.port());
}

HttpRequest make_request(http::request<http::string_body>& message, const std::string& remote) {
  HttpRequest request;
  request.method = str(message.method_string());
  request.target = str(message.target());
  for (const auto& field : message) {
    std::string name = str(field.name_string());
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    auto [it, inserted] = request.headers.try_emplace(std::move(name), str(field.value()));
    if (!inserted) it->second += ", " + str(field.value());  // repeated fields combine
  }
  request.body = std::move(message.body());
  request.remote = remote;
  return request;
}

bool has_line_break(std::string_view s) { return s.find_first_of("\r\n") != s.npos; }

// Status line and headers. Throws std::invalid_argument for a status or extra header Beast
// cannot send.
template <class Body>
http::response<Body> to_beast(const HttpResponse& in, unsigned version, bool keep_alive) {
  if (in.status < 100 || in.status > 599)
    throw std::invalid_argument("handler returned HTTP status " + std::to_string(in.status));
  http::response<Body> out{static_cast<http::status>(in.status), version};
  out.set(http::field::server, "testbed-server");
  out.set(http::field::content_type, in.content_type);
  if (in.content_type.starts_with("application/json"))
    out.set(http::field::cache_control, "no-store");
  for (const auto& [name, value] : in.headers) {
    if (name.empty() || has_line_break(name) || has_line_break(value))
      throw std::invalid_argument("handler returned a malformed header '" + name + "'");
    out.erase(name);  // an extra header replaces a default of the same name
  }
  for (const auto& [name, value] : in.headers) out.insert(name, value);
  out.keep_alive(keep_alive);
  return out;
}

http::response<http::string_body> to_beast_whole(HttpResponse in, unsigned version,
                                                 bool keep_alive) {
  auto out = to_beast<http::string_body>(in, version, keep_alive);
  out.body() = std::move(in.body);
  out.prepare_payload();
  return out;
}

// Chunked for HTTP/1.1; HTTP/1.0 has no chunks, so the body ends with the connection.
http::response<http::empty_body> to_beast_streamed(const HttpResponse& in, unsigned version,
                                                   bool keep_alive) {
  if (in.status < 200 || in.status == 204 || in.status == 304)
    throw std::invalid_argument("handler streamed a body with HTTP status " +
                                std::to_string(in.status));
  for (const auto& header : in.headers) {
    if (beast::iequals(header.first, "Content-Length") ||
        beast::iequals(header.first, "Transfer-Encoding"))
      throw std::invalid_argument("handler streamed a body with a " + header.first + " header");
  }
  const bool chunked = version >= 11;
  auto out = to_beast<http::empty_body>(in, version, keep_alive && chunked);
  out.chunked(chunked);
  return out;
}

}  // namespace

HttpSession::HttpSession(tcp::socket socket, std::shared_ptr<const SessionContext> context,
                         std::uint64_t id, bool reserved)
    : stream_(std::move(socket)),
      executor_(stream_.get_executor()),
      context_(std::move(context)),
      id_(id),
      reserved_(reserved),
      reply_timer_(executor_) {
  error_code ec;
  const tcp::endpoint remote = stream_.socket().remote_endpoint(ec);
  remote_ = format_endpoint(remote);
  peer_ = remote.address().to_string();
}

void HttpSession::run() { do_read(); }

void HttpSession::close() {
  awaiting_ = 0;
  reply_timer_.cancel();
  stream_.close();
}

std::chrono::seconds HttpSession::idle() const {
  return std::chrono::seconds(context_->limits.idle_timeout_s);
}

void HttpSession::enter(ConnectionPhase phase) {
  phase_ = phase;
  since_ = AdmissionClock::now();
}

bool HttpSession::reserved_request() const {
  const auto& message = parser_->get();
  const std::string_view target(message.target().data(), message.target().size());
  const std::string request =
      str(message.method_string()) + " " + std::string(target.substr(0, target.find('?')));
  const auto& allowed = context_->limits.reserved_for;
  return std::find(allowed.begin(), allowed.end(), request) != allowed.end();
}

// ---- reading ------------------------------------------------------------------------

// A new connection reads its first header at once (the accept began its reading phase);
// a kept-alive one waits, idle, for the next request's first byte, unless the client has
// already sent it.
void HttpSession::do_read() {
  const HttpLimits& limits = context_->limits;
  parser_.emplace();
  parser_->body_limit(limits.max_body);
  parser_->header_limit(static_cast<std::uint32_t>(
      std::min<std::size_t>(limits.max_header, std::numeric_limits<std::uint32_t>::max())));
  if (requests_ == 0) return read_header();
  if (buffer_.size() > 0) {
    enter(ConnectionPhase::kReading);
    return read_header();
  }
  enter(ConnectionPhase::kIdle);
  stream_.expires_at(phase_deadline(context_->admission, phase_, since_));
  stream_.async_read_some(buffer_.prepare(4096),
                          [self = shared_from_this()](error_code ec, std::size_t n) {
                            if (ec) return self->fail(ec, "read");
                            self->buffer_.commit(n);
                            self->enter(ConnectionPhase::kReading);
                            self->read_header();
                          });
}

// The whole header within header_timeout of the phase's start, or the connection closes.
void HttpSession::read_header() {
  stream_.expires_at(phase_deadline(context_->admission, ConnectionPhase::kReading, since_));
  http::async_read_header(stream_, buffer_, *parser_,
                          beast::bind_front_handler(&HttpSession::on_header, shared_from_this()));
}

// A client that sent "Expect: 100-continue" waits for the 100 before sending the body.
void HttpSession::on_header(error_code ec, std::size_t bytes) {
  if (ec) return on_read(ec, bytes);
  if (reserved_ && !reserved_request())
    return refuse(503,
                  "the server is busy (every connection is in use); only E-STOP is served "
                  "now: retry shortly");
  stream_.expires_after(idle());  // the body
  const auto& message = parser_->get();
  if (message.version() < 11 || parser_->is_done() ||
      !beast::iequals(message[http::field::expect], "100-continue"))
    return read_body();
  continue_ = http::response<http::empty_body>(http::status::continue_, message.version());
  stream_.expires_after(idle());
  http::async_write(stream_, continue_, [self = shared_from_this()](error_code e, std::size_t) {
    if (e) return self->fail(e, "write");
    self->stream_.expires_after(self->idle());
    self->read_body();
  });
}

void HttpSession::read_body() {
  http::async_read(stream_, buffer_, *parser_,
                   beast::bind_front_handler(&HttpSession::on_read, shared_from_this()));
}

void HttpSession::on_read(error_code ec, std::size_t) {
  const HttpLimits& limits = context_->limits;
  if (ec == http::error::end_of_stream) return linger();  // the client is done
  if (ec == http::error::body_limit)
    return refuse(413, "request body exceeds " + std::to_string(limits.max_body) + " bytes");
  if (ec == http::error::header_limit)
    return refuse(431, "request header exceeds " + std::to_string(limits.max_header) + " bytes");
  if (ec && ec.category() == make_error_code(http::error::bad_method).category())
    return refuse(400, "malformed HTTP request: " + ec.message());
  if (ec) return fail(ec, "read");

  auto& message = parser_->get();
  enter(ConnectionPhase::kBusy);
  version_ = message.version();
  keep_alive_ = message.keep_alive() && !reserved_;  // a reserved slot serves one request
  if (beast::websocket::is_upgrade(message))
    if (const UpgradeHandler* handler = context_->router.upgrade_for(str(message.target())))
      return upgrade(*handler);
  const std::uint64_t id = ++requests_;
  await_reply(id);
  try {
    context_->router.dispatch_async(make_request(message, remote_), make_reply(id));
  } catch (const std::exception& e) {  // only from building the request (e.g. bad_alloc)
    on_reply(id, json_error(500, e.what()));
  }
}

// The request could not be read: answer, then close.
void HttpSession::refuse(int status, const std::string& message) {
  enter(ConnectionPhase::kBusy);
  version_ = 11;
  keep_alive_ = false;
  write_whole(json_error(status, message));
}

// The handler takes the stream (this session then ends, holding nothing) or answers.
void HttpSession::upgrade(const UpgradeHandler& handler) {
  std::optional<HttpResponse> answer;
  try {
    answer = handler(stream_, parser_->get());
  } catch (const std::exception& e) {
    answer = json_error(500, e.what());
  }
  if (!answer) return;
  keep_alive_ = false;
  write_whole(std::move(*answer));
}

// ---- the reply ----------------------------------------------------------------------

// The timer wait keeps the session alive while the reply is pending (the reply itself
// holds only a weak pointer, so a reply kept forever keeps nothing), and bounds the wait.
void HttpSession::await_reply(std::uint64_t id) {
  awaiting_ = id;
  reply_timer_.expires_after(idle());
  reply_timer_.async_wait([self = shared_from_this(), id](error_code ec) {
    if (ec || self->awaiting_ != id) return;
    self->keep_alive_ = false;
    self->on_reply(id, json_error(500, "the handler did not reply within " +
                                           std::to_string(self->idle().count()) + " s"));
  });
}

// Callable from any thread: the response is posted to the session's executor.
HttpReply HttpSession::make_reply(std::uint64_t id) {
  return [weak = weak_from_this(), executor = executor_, id](HttpResponse response) {
    asio::post(executor, [weak, id, response = std::move(response)]() mutable {
      if (auto self = weak.lock()) self->on_reply(id, std::move(response));
    });
  };
}

void HttpSession::on_reply(std::uint64_t id, HttpResponse response) {
  if (id != awaiting_) return;  // after the timeout or close()
  awaiting_ = 0;
  reply_timer_.cancel();
  respond(std::move(response));
}

void HttpSession::respond(HttpResponse response) {
  if (response.stream) return start_stream(std::move(response));
  write_whole(std::move(response));
}

void HttpSession::write_whole(HttpResponse response) {
  try {
    try {
      response_ = to_beast_whole(std::move(response), version_, keep_alive_);
    } catch (const std::exception& e) {
      response_ = to_beast_whole(json_error(500, e.what()), version_, keep_alive_);
    }
  } catch (const std::exception& e) {  // nothing left to send
    std::cerr << "http session " << remote_ << ": " << e.what() << '\n';
    return stream_.close();
  }
  close_after_ = response_.need_eof();
  stream_.expires_after(idle());
  http::async_write(stream_, response_,
                    beast::bind_front_handler(&HttpSession::on_write, shared_from_this()));
}

void HttpSession::on_write(error_code ec, std::size_t) {
  if (ec) return fail(ec, "write");
  if (close_after_) return linger();
  do_read();
}

// ---- streamed bodies ----------------------------------------------------------------

// The first piece is generated before the header is sent, so that a generator failing at
// once still gets a proper 500.
void HttpSession::start_stream(HttpResponse response) {
  serializer_.reset();
  generator_ = std::move(response.stream);
  try {
    stream_header_ = to_beast_streamed(response, version_, keep_alive_);
  } catch (const std::exception& e) {
    release_generator();
    return write_whole(json_error(500, e.what()));
  }
  chunked_ = stream_header_.chunked();
  close_after_ = stream_header_.need_eof();
  header_sent_ = false;
  next_chunk();
}

// The call counts as work of the io_context, so run() does not return while it is running
// and its result is always handled.
void HttpSession::next_chunk() {
  auto back = asio::prefer(executor_, asio::execution::outstanding_work.tracked);
  auto call = [self = shared_from_this(), back = std::move(back)] {
    const Step step = self->call_generator();
    asio::dispatch(back, [self, step] { self->on_chunk(step); });
  };
  if (context_->workers != nullptr) return asio::post(*context_->workers, std::move(call));
  asio::post(executor_, std::move(call));  // not inline: lets other io work run between
}

HttpSession::Step HttpSession::call_generator() {
  chunk_.clear();
  try {
    return generator_(chunk_) ? Step::more : Step::last;
  } catch (const std::exception& e) {
    stream_error_ = e.what();
  } catch (...) {
    stream_error_ = "non-standard exception";
  }
  return Step::failed;
}

void HttpSession::on_chunk(Step step) {
  if (step != Step::more || !stream_.socket().is_open()) release_generator();
  if (!stream_.socket().is_open()) return;  // stop() meanwhile
  if (step == Step::failed) {
    std::cerr << "http session " << remote_ << ": streamed body: " << stream_error_ << '\n';
    if (!header_sent_) return write_whole(json_error(500, stream_error_));
    return linger();  // the client sees a body without its last chunk
  }
  const bool last = step == Step::last;
  if (header_sent_) return write_chunk(last);
  header_sent_ = true;
  serializer_.emplace(stream_header_);
  stream_.expires_after(idle());
  http::async_write_header(stream_, *serializer_,
                           [self = shared_from_this(), last](error_code ec, std::size_t) {
                             if (ec) return self->fail(ec, "write");
                             self->write_chunk(last);
                           });
}

// One piece in flight: the next is generated only once this write has completed.
void HttpSession::write_chunk(bool last) {
  if (chunk_.empty()) return last ? finish_stream() : next_chunk();
  auto written = [self = shared_from_this(), last](error_code ec, std::size_t) {
    if (ec) return self->fail(ec, "write");
    if (last) return self->finish_stream();
    self->next_chunk();
  };
  stream_.expires_after(idle());
  if (chunked_) return asio::async_write(stream_, http::make_chunk(asio::buffer(chunk_)), written);
  asio::async_write(stream_, asio::buffer(chunk_), written);
}

void HttpSession::finish_stream() {
  serializer_.reset();
  chunk_ = std::string();  // give the piece's memory back
  if (!chunked_) return linger();
  stream_.expires_after(idle());
  asio::async_write(stream_, http::make_chunk_last(),
                    beast::bind_front_handler(&HttpSession::on_write, shared_from_this()));
}

// Only called when no generator call is running; the generator is destroyed on the pool.
void HttpSession::release_generator() {
  auto generator = std::exchange(generator_, nullptr);
  if (generator && context_->workers != nullptr)
    asio::post(*context_->workers, [generator = std::move(generator)] {});
}

// ---- ending -------------------------------------------------------------------------

// After a closing response: half-close, then read and discard what the client still sends
// until it closes (or AdmissionLimits::linger), so unread input does not reset the connection
// before the client has read the response.
void HttpSession::linger() {
  enter(ConnectionPhase::kClosing);
  error_code ec;
  stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  stream_.expires_at(phase_deadline(context_->admission, phase_, since_));
  drain();
}

void HttpSession::drain() {
  stream_.async_read_some(buffer_.prepare(4096),
                          beast::bind_front_handler(&HttpSession::on_drain, shared_from_this()));
}

void HttpSession::on_drain(error_code ec, std::size_t) {
  if (ec) return stream_.close();  // end of stream, timeout or reset: done either way
  drain();
}

// Disconnects, timeouts and stop() are the normal ways a session ends; others are logged.
// No generator call is running when an operation fails, so the generator goes here too.
void HttpSession::fail(error_code ec, const char* what) {
  release_generator();
  if (ec == asio::error::operation_aborted || ec == beast::error::timeout ||
      ec == asio::error::eof || ec == asio::error::connection_reset ||
      ec == asio::error::broken_pipe || ec == asio::error::bad_descriptor)
    return;
  std::cerr << "http session " << remote_ << ": " << what << ": " << ec.message() << '\n';
}

}  // namespace testbed::server::detail
