// One HTTP/1.1 connection of HttpServer (internal to server/): reads a request (answering
// Expect: 100-continue), routes it, waits for its reply, writes it whole or streamed, and
// only then reads the next request, so replies keep the order of the requests. A WebSocket
// upgrade for a path with a Router::upgrade handler goes to that handler instead.
#pragma once

#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "server/http_admission.h"
#include "server/http_server.h"

namespace testbed::server::detail {

// What the listener and its sessions share; fixed once the server is built.
struct SessionContext {
  Router router;
  HttpLimits limits;
  boost::asio::thread_pool* workers = nullptr;  // runs streamed-body generators if set
  AdmissionLimits admission;                    // from `limits`
};

// Lives as long as an operation, timer wait or generator call holds it; everything but
// the generator call runs on the socket's executor (the io thread).
class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  // `reserved`: admitted into the reserve (http_admission.h): serves one request, and only
  // one of limits.reserved_for; answers any other 503.
  HttpSession(boost::asio::ip::tcp::socket socket, std::shared_ptr<const SessionContext> context,
              std::uint64_t id = 0, bool reserved = false);
  void run();    // starts reading requests
  void close();  // pending operations end with operation_aborted; a pending reply is dropped
  // What the admission policy sees of this connection; valid while the session lives.
  ConnectionView view() const { return {id_, peer_, phase_, since_, reserved_}; }

 private:
  using error_code = boost::system::error_code;
  enum class Step { more, last, failed };  // what a generator call returned

  // Reading.
  void do_read();
  void read_header();
  void on_header(error_code ec, std::size_t);
  void read_body();
  void on_read(error_code ec, std::size_t);
  void refuse(int status, const std::string& message);
  void upgrade(const UpgradeHandler& handler);  // the connection leaves this session
  // Waiting for the router's reply.
  void await_reply(std::uint64_t id);
  HttpReply make_reply(std::uint64_t id);
  void on_reply(std::uint64_t id, HttpResponse response);
  void respond(HttpResponse response);
  void write_whole(HttpResponse response);
  void on_write(error_code ec, std::size_t);
  // Streamed bodies: generate a piece, write it, repeat.
  void start_stream(HttpResponse response);
  void next_chunk();
  Step call_generator();  // on the pool (or the io thread), never concurrently
  void on_chunk(Step step);
  void write_chunk(bool last);
  void finish_stream();
  void release_generator();
  // Ending.
  void linger();
  void drain();
  void on_drain(error_code ec, std::size_t);
  void fail(error_code ec, const char* what);
  std::chrono::seconds idle() const;
  void enter(ConnectionPhase phase);
  bool reserved_request() const;  // the request read is one of limits.reserved_for

  boost::beast::tcp_stream stream_;
  const boost::beast::tcp_stream::executor_type executor_;
  std::shared_ptr<const SessionContext> context_;
  std::string remote_;
  std::string peer_;  // the remote address without the port
  std::uint64_t id_ = 0;
  bool reserved_ = false;
  ConnectionPhase phase_ = ConnectionPhase::kReading;
  AdmissionClock::time_point since_ = AdmissionClock::now();
  boost::beast::flat_buffer buffer_;
  std::optional<boost::beast::http::request_parser<boost::beast::http::string_body>> parser_;
  boost::beast::http::response<boost::beast::http::empty_body> continue_;  // 100 Continue

  // The request being answered.
  unsigned version_ = 11;
  bool keep_alive_ = true;
  std::uint64_t requests_ = 0;  // requests read so far; each reply carries its number
  std::uint64_t awaiting_ = 0;  // the number whose reply is awaited, 0 for none
  boost::asio::steady_timer reply_timer_;
  bool close_after_ = false;  // the response being written ends the connection

  // The response being written; kept alive until its write completes.
  boost::beast::http::response<boost::beast::http::string_body> response_;
  boost::beast::http::response<boost::beast::http::empty_body> stream_header_;
  std::optional<boost::beast::http::response_serializer<boost::beast::http::empty_body>>
      serializer_;
  std::function<bool(std::string&)> generator_;  // touched by one call or the io thread
  std::string chunk_;                            // the piece being generated or written
  std::string stream_error_;                     // what a failed generator call threw
  bool chunked_ = false;                         // HTTP/1.1: chunked, else until close
  bool header_sent_ = false;
};

}  // namespace testbed::server::detail
