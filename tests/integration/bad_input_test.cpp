// Bad input to the real testbed-server (issue 6; docs/reliability.md, "Limits"): malformed
// JSON and wrong JSON types on every route that takes a body, bodies and headers over the
// limits, unknown routes, wrong methods, garbage requests, more connections than the cap,
// and garbage datagrams. Each gets its status and a JSON {"error"} (or, for a connection
// past the cap, a close), and after each the server still answers GET /api/robots.
#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/read.hpp>
#include <boost/asio/write.hpp>
#include <random>
#include <string>
#include <vector>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace bhttp = beast::http;
using asio::ip::tcp;
using nlohmann::json;
using namespace std::chrono_literals;

constexpr std::size_t kMaxBody = 1 << 20;     // HttpLimits::max_body of testbed-server
constexpr std::size_t kMaxHeader = 16 << 10;  // HttpLimits::max_header
constexpr std::size_t kMaxPerPeer = 64;       // HttpLimits::max_per_peer

// One connection that writes raw bytes and reads one response (hang guard on both).
struct Raw {
  explicit Raw(unsigned short port) : stream(io) {
    stream.expires_after(10s);
    stream.connect(tcp::endpoint(asio::ip::make_address("127.0.0.1"), port));
  }
  beast::error_code write(const std::string& bytes) {
    beast::error_code ec;
    stream.expires_after(10s);
    asio::write(stream, asio::buffer(bytes), ec);
    return ec;
  }
  beast::error_code read(bhttp::response<bhttp::string_body>& res) {
    beast::error_code ec;
    stream.expires_after(10s);
    bhttp::read(stream, buffer, res, ec);
    return ec;
  }
  asio::io_context io;
  beast::tcp_stream stream;
  beast::flat_buffer buffer;
};

// A request written whole, its response, and whether the server closed afterwards.
struct Answer {
  int status = 0;
  json body;
  std::string content_type, allow;
  bool closed = false;
};
Answer exchange(unsigned short port, const std::string& request) {
  Raw raw(port);
  Answer a;
  const beast::error_code wrote = raw.write(request);  // a refused body may be cut short
  bhttp::response<bhttp::string_body> res;
  if (const beast::error_code ec = raw.read(res); ec) {
    ADD_FAILURE() << "no response (" << ec.message() << "; write: " << wrote.message() << ")";
    return a;
  }
  a.status = static_cast<int>(res.result_int());
  a.body = json::parse(res.body(), nullptr, false);
  a.content_type = std::string(res[bhttp::field::content_type]);
  a.allow = std::string(res[bhttp::field::allow]);
  bhttp::response<bhttp::string_body> next;
  a.closed = !res.keep_alive() && raw.read(next) != beast::error_code{};
  return a;
}
std::string request(const std::string& method, const std::string& target, const std::string& body,
                    const std::string& extra_headers = "") {
  return method + " " + target +
         " HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n" + extra_headers +
         "Content-Length: " + std::to_string(body.size()) + "\r\n\r\n" + body;
}

// A server of its own for every test; each test ends by checking that it still serves.
class BadInput : public ::testing::Test {
 protected:
  void SetUp() override { tb_.start_server(); }
  void TearDown() override { expect_still_serving(); }

  unsigned short port() const { return tb_.http_port(); }
  // The answer has `status` and a JSON {"error": "..."} body.
  static void expect_error(const HttpResult& r, int status, const std::string& what) {
    EXPECT_EQ(r.status, status) << what << ": " << r.text;
    EXPECT_EQ(r.content_type, "application/json") << what;
    EXPECT_TRUE(r.body.is_object() && r.body.contains("error") && r.body["error"].is_string())
        << what << ": " << r.text;
  }
  static void expect_error(const Answer& a, int status, const std::string& what) {
    EXPECT_EQ(a.status, status) << what << ": " << a.body;
    EXPECT_EQ(a.content_type, "application/json") << what;
    EXPECT_TRUE(a.body.is_object() && a.body.contains("error") && a.body["error"].is_string())
        << what << ": " << a.body;
  }
  void expect_still_serving() {
    const HttpResult r = tb_.get("/api/robots");
    EXPECT_EQ(r.status, 200) << r.text;
    EXPECT_TRUE(r.body.is_array()) << r.text;
    EXPECT_TRUE(tb_.server().running()) << tb_.server().err();
  }

  Testbed tb_{"bad_input"};
};

TEST_F(BadInput, MalformedJsonAndWrongTypesWhereAScenarioIsExpected) {
  const std::vector<std::string> bodies = {"{not json",
                                           "[1, 2]",
                                           "42",
                                           "\"a scenario\"",
                                           "null",
                                           "true",
                                           "{}",
                                           "{\"name\": 5}",
                                           "{\"name\": \"x\", \"duration\": \"long\"}",
                                           "\xff\xfe{}",
                                           std::string("{\"name\":\"x") + '\0' + "\"}"};
  for (const std::string& body : bodies) {
    expect_error(tb_.post("/api/experiments", body), 400, "POST /api/experiments " + body);
    expect_error(tb_.post("/api/scenarios/reference", body), 400,
                 "POST /api/scenarios/reference " + body);
    // The check answers 200 either way; a body it cannot take says so in ok/error.
    const HttpResult check = tb_.post("/api/scenarios/check", body);
    EXPECT_EQ(check.status, 200) << body;
    EXPECT_EQ(check.body["ok"], false) << body;
    EXPECT_TRUE(check.body["error"].is_string()) << body;
  }
  expect_error(tb_.post("/api/experiments", ""), 400, "an empty body");
  expect_error(tb_.post("/api/scenarios/check", ""), 400, "an empty body");
  expect_error(tb_.post("/api/scenarios/reference?points=abc", "{}"), 400, "points=abc");
  expect_error(tb_.post("/api/scenarios/reference?points=1", "{}"), 400, "points=1");
  expect_error(tb_.post("/api/scenarios/reference?color=red", "{}"), 400, "an unknown parameter");
  // The error names the place in the scenario.
  const HttpResult typed = tb_.post("/api/experiments", "{\"name\": 5}");
  EXPECT_EQ(typed.body["error"], "scenario: name: expected a string");
  EXPECT_EQ(typed.body["path"], "name");
  EXPECT_EQ(tb_.get("/api/experiments").body["total"], 0) << "a bad scenario was recorded";
}

// JSON nested far deeper than any scenario: the parser keeps its own stack (no recursion
// to overflow), so this is one more 400.
TEST_F(BadInput, DeeplyNestedJsonIsA400) {
  const std::string open(400000, '['), deep = open + std::string(400000, ']');
  for (const std::string& body : {open, deep}) {
    expect_error(tb_.post("/api/experiments", body), 400, "nested arrays");
    expect_error(tb_.patch("/api/experiments/1", body), 400, "nested arrays");
    EXPECT_EQ(tb_.post("/api/scenarios/check", body).body["ok"], false);
  }
  const HttpResult objects =
      tb_.post("/api/experiments", "{\"name\": " + std::string(300000, '[') + "}");
  expect_error(objects, 400, "nested arrays in a field");
}

TEST_F(BadInput, WrongTypesInAPatchOfNotesAndTags) {
  const std::vector<std::string> bodies = {"{not json",
                                           "[1]",
                                           "7",
                                           "\"notes\"",
                                           "null",
                                           "{}",
                                           "{\"notes\": 5}",
                                           "{\"notes\": [\"a\"]}",
                                           "{\"tags\": \"baseline\"}",
                                           "{\"tags\": [1, 2]}",
                                           "{\"tags\": [\"\"]}",
                                           "{\"tags\": [{}]}",
                                           "{\"color\": \"red\"}",
                                           "{\"notes\": \"" + std::string(65537, 'n') + "\"}",
                                           "{\"tags\": [\"" + std::string(65, 't') + "\"]}"};
  for (const std::string& body : bodies)
    expect_error(tb_.patch("/api/experiments/1", body), 400, "PATCH " + body.substr(0, 40));
  expect_error(tb_.patch("/api/experiments/99", "{\"notes\": \"x\"}"), 404,
               "an experiment not there");
  expect_error(tb_.patch("/api/experiments/abc", "{\"notes\": \"x\"}"), 404, "a bad id");
  expect_error(tb_.patch("/api/experiments/-1", "{\"notes\": \"x\"}"), 404, "a negative id");
}

TEST_F(BadInput, BadIdsAndParametersOnTheOtherRoutes) {
  for (const char* target :
       {"/api/experiments/abc/start", "/api/experiments/0/stop",
        "/api/experiments/99999999999999999999/start", "/api/experiments/7/start"})
    expect_error(tb_.post(target), 404, target);
  for (const char* target :
       {"/api/experiments/abc", "/api/experiments/1/samples", "/api/experiments/x/events",
        "/api/experiments/2/stats", "/api/scenarios/..%2Fetc", "/api/scenarios/.hidden"})
    expect_error(tb_.get(target), 404, target);
  for (const char* target :
       {"/api/experiments?limit=0", "/api/experiments?offset=-1", "/api/experiments?limit=1e3",
        "/api/experiments/1/samples?from=x", "/api/experiments/1/samples?format=xml",
        "/api/experiments/1/samples?zzz=1"})
    expect_error(tb_.get(target), 400, target);
}

TEST_F(BadInput, UnknownRoutesAre404AndWrongMethods405WithAllow) {
  for (const char* target : {"/api/nothing", "/api/robots/1/x", "/api", "/api/experiments/1/2/3"})
    expect_error(tb_.get(target), 404, target);
  struct Case {
    const char* method;
    const char* target;
    const char* allow;
  };
  for (const Case& c :
       {Case{"DELETE", "/api/robots", "GET"}, Case{"PUT", "/api/experiments", "GET, POST"},
        Case{"GET", "/api/estop", "POST"}, Case{"GET", "/api/experiments/1/start", "POST"},
        Case{"POST", "/api/robots", "GET"}, Case{"DELETE", "/api/experiments/1", "GET, PATCH"}}) {
    const Answer a = exchange(port(), request(c.method, c.target, ""));
    expect_error(a, 405, std::string(c.method) + " " + c.target);
    EXPECT_EQ(a.allow, c.allow) << c.method << " " << c.target;
  }
  const Answer odd = exchange(port(), request("BREW", "/api/robots", ""));
  EXPECT_TRUE(odd.status == 400 || odd.status == 405) << odd.status;
  expect_error(exchange(port(), request("GET", "/api/%zz", "")), 400, "a bad percent escape");
}

TEST_F(BadInput, BodiesOverTheLimitAre413AndAtTheLimitAreRead) {
  // Declared too long: refused from the header, before the body is read.
  const std::string big(kMaxBody + 1, ' ');
  Answer a = exchange(port(), request("POST", "/api/experiments", big));
  expect_error(a, 413, "Content-Length over the limit");
  EXPECT_TRUE(a.closed);
  // Chunked, so the size shows only while reading.
  std::string chunked =
      "POST /api/scenarios/check HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n";
  for (int i = 0; i < 17; ++i) chunked += "10000\r\n" + std::string(0x10000, ' ') + "\r\n";
  chunked += "0\r\n\r\n";
  a = exchange(port(), chunked);
  expect_error(a, 413, "a chunked body over the limit");
  EXPECT_TRUE(a.closed);
  // Exactly at the limit: read, parsed, and refused for what it says, not its size.
  std::string at_limit = "{\"name\": 5}";
  at_limit += std::string(kMaxBody - at_limit.size(), ' ');
  const HttpResult r = http(port(), "POST", "/api/experiments", at_limit, tb_.authorization());
  expect_error(r, 400, "a body at the limit");
  EXPECT_EQ(r.body["error"], "scenario: name: expected a string");
}

TEST_F(BadInput, HeadersOverTheLimitAre431) {
  const Answer a = exchange(
      port(), request("GET", "/api/robots", "", "X-Big: " + std::string(kMaxHeader, 'a') + "\r\n"));
  expect_error(a, 431, "a header over the limit");
  EXPECT_TRUE(a.closed);
  std::string many;
  for (int i = 0; i < 2000; ++i) many += "X-" + std::to_string(i) + ": 1\r\n";
  expect_error(exchange(port(), request("GET", "/api/robots", "", many)), 431,
               "many small headers");
  const Answer ok = exchange(
      port(), request("GET", "/api/robots", "", "X-Big: " + std::string(8 << 10, 'a') + "\r\n"));
  EXPECT_EQ(ok.status, 200) << "8 KiB of header is within the limit";
}

TEST_F(BadInput, GarbageRequestsAre400) {
  for (const std::string& junk :
       {std::string("hello\r\n\r\n"), std::string("GET / HTTP/9.9\r\n\r\n"),
        std::string("GET /api/robots HTTP/1.1\r\nContent-Length: -5\r\n\r\n"),
        std::string(
            "POST /api/experiments HTTP/1.1\r\nContent-Length: 3\r\nContent-Length: 4\r\n\r\nabcd"),
        std::string("\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03", 11) + "\r\n\r\n"}) {
    const Answer a = exchange(port(), junk);
    expect_error(a, 400, "garbage " + junk.substr(0, 12));
    EXPECT_TRUE(a.closed);
  }
}

TEST_F(BadInput, ConnectionsPastThePerPeerLimitEvictTheOldestIdleAndTheServerRecovers) {
  std::vector<std::unique_ptr<Raw>> open;
  // Each connection makes a request and gets its answer, then stays open, idle: past the
  // 64 one address may hold, each new one is served and the oldest idle one closed.
  const std::size_t n = kMaxPerPeer + 16;
  for (std::size_t i = 0; i < n; ++i) {
    open.push_back(std::make_unique<Raw>(port()));
    ASSERT_FALSE(open.back()->write(request("GET", "/api/robots", "")));
    bhttp::response<bhttp::string_body> res;
    ASSERT_FALSE(open.back()->read(res)) << "connection " << i + 1 << " was not served";
  }
  for (std::size_t i = 0; i < n; ++i) {
    open[i]->write(request("GET", "/api/robots", ""));  // may fail: closed by the server
    bhttp::response<bhttp::string_body> res;
    const bool served = !open[i]->read(res);
    EXPECT_EQ(served, i >= n - kMaxPerPeer) << "connection " << i + 1 << " of " << n;
  }
  open.clear();  // the server sees the closes and frees the slots
  EXPECT_TRUE(eventually([&] { return http(port(), "GET", "/api/robots").status == 200; }, 10s));
}

TEST_F(BadInput, GarbageDatagramsAreDroppedAndDaemonsStillJoin) {
  asio::io_context io;
  asio::ip::udp::socket socket(io, asio::ip::udp::endpoint(asio::ip::udp::v4(), 0));
  const asio::ip::udp::endpoint server(asio::ip::make_address("127.0.0.1"), tb_.udp_port());
  std::mt19937 rng(6);  // seeded: the same garbage every run
  for (int i = 0; i < 200; ++i) {
    std::vector<std::uint8_t> d(std::uniform_int_distribution<std::size_t>(0, 3000)(rng));
    for (auto& b : d) b = static_cast<std::uint8_t>(rng());
    if (i % 2 == 0 && d.size() >= 4) d[0] = 0x46, d[1] = 0x54, d[2] = 1;  // magic and version
    socket.send_to(asio::buffer(d), server);
  }
  socket.send_to(asio::buffer(std::vector<std::uint8_t>(60000, 0x46)), server);
  Process& daemon = tb_.start_daemon("g1");
  EXPECT_TRUE(eventually([&] { return !robot(tb_.get("/api/robots").body, "g1").is_null(); }, 10s))
      << daemon.err();
  EXPECT_EQ(robot(tb_.get("/api/robots").body, "g1")["link"], "connected");
}

}  // namespace
}  // namespace testbed::it
