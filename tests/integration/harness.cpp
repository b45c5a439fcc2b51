// The integration harness's HTTP client (harness.h).
#include "tests/integration/harness.h"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

namespace testbed::it {

HttpResult http(unsigned short port, const std::string& method, const std::string& target,
                const std::string& body, const HttpHeaders& headers) {
  namespace beast = boost::beast;
  namespace http = beast::http;
  boost::asio::io_context io;
  beast::tcp_stream stream(io);
  stream.expires_after(std::chrono::seconds(10));
  stream.connect(boost::asio::ip::tcp::endpoint(boost::asio::ip::make_address("127.0.0.1"), port));
  http::request<http::string_body> req{http::string_to_verb(method), target, 11};
  req.set(http::field::host, "127.0.0.1");
  req.set(http::field::content_type, "application/json");
  for (const auto& [name, value] : headers) req.set(name, value);
  req.body() = body;
  req.prepare_payload();
  http::write(stream, req);
  beast::flat_buffer buf;
  http::response<http::string_body> res;
  http::read(stream, buf, res);
  HttpResult r;
  r.status = static_cast<int>(res.result_int());
  r.body = nlohmann::json::parse(res.body(), nullptr, false);
  r.text = res.body();
  r.content_type = std::string(res[http::field::content_type]);
  return r;
}

}  // namespace testbed::it
