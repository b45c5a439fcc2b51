// A real testbed-server on loopback refuses changes without its token (401, nothing
// changed), lets E-STOP and reads through, keeps its token file owner-only, and refuses
// a WebSocket upgrade from a foreign page's Origin (403) while the dashboard's succeeds.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <boost/beast/websocket.hpp>

#include "tests/integration/harness.h"

namespace testbed::it {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
namespace beast = boost::beast;
namespace websocket = beast::websocket;

class Auth : public ::testing::Test {
 protected:
  void SetUp() override {
    tb_.start_server({"--quiet"});
    json sc = load_json(source("scenarios/circle_pentagon.json"));
    scenario_ = sc.dump();
  }
  unsigned short port() const { return tb_.http_port(); }
  HttpResult without_token(const std::string& method, const std::string& target, const std::string& body = "") {
    return http(port(), method, target, body);
  }
  static void expect_401(const HttpResult& r, const std::string& what) {
    EXPECT_EQ(r.status, 401) << what << ": " << r.text;
    EXPECT_TRUE(r.body.is_object() && r.body["error"].is_string()) << what << ": " << r.text;
  }

  // The answer to an upgrade request sent as plain HTTP (Beast's handshake does not hand
  // a declined answer back): status and body.
  std::pair<int, std::string> refused_upgrade(const std::string& origin) {
    namespace http = beast::http;
    boost::asio::io_context io;
    beast::tcp_stream stream(io);
    stream.expires_after(10s);
    stream.connect({boost::asio::ip::make_address("127.0.0.1"), port()});
    http::request<http::empty_body> req{http::verb::get, "/ws", 11};
    req.set(http::field::host, "127.0.0.1:" + std::to_string(port()));
    req.set(http::field::upgrade, "websocket");
    req.set(http::field::connection, "Upgrade");
    req.set(http::field::sec_websocket_key, "dGhlIHNhbXBsZSBub25jZQ==");
    req.set(http::field::sec_websocket_version, "13");
    if (!origin.empty()) req.set(http::field::origin, origin);
    http::write(stream, req);
    beast::flat_buffer buffer;
    http::response<http::string_body> res;
    http::read(stream, buffer, res);
    return {static_cast<int>(res.result_int()), res.body()};
  }

  // A WebSocket handshake to /ws with `origin` (none if empty): the HTTP status the
  // server answered (101 when upgraded), and the first message when upgraded.
  std::pair<int, std::string> open_feed(const std::string& origin) {
    boost::asio::io_context io;
    websocket::stream<beast::tcp_stream> ws(io);
    beast::get_lowest_layer(ws).expires_after(10s);
    beast::get_lowest_layer(ws).connect({boost::asio::ip::make_address("127.0.0.1"), port()});
    ws.set_option(websocket::stream_base::decorator([origin](websocket::request_type& req) {
      if (!origin.empty()) req.set(beast::http::field::origin, origin);
    }));
    websocket::response_type res;
    beast::error_code ec;
    ws.handshake(res, "127.0.0.1:" + std::to_string(port()), "/ws", ec);
    const int status = static_cast<int>(res.result_int());
    if (ec == websocket::error::upgrade_declined) return refused_upgrade(origin);
    if (ec) return {status, ec.message()};
    beast::flat_buffer buffer;
    ws.read(buffer, ec);
    if (ec) return {status, "read: " + ec.message()};
    std::string first = beast::buffers_to_string(buffer.data());
    ws.close(websocket::close_code::normal, ec);
    return {status, first};
  }

  Testbed tb_{"auth"};
  std::string scenario_;
};

TEST_F(Auth, ChangesWithoutTheTokenAre401AndChangeNothing) {
  expect_401(without_token("POST", "/api/experiments", scenario_), "create");
  EXPECT_EQ(tb_.get("/api/experiments").body["total"], 0) << "created without the token";
  const HttpResult created = tb_.post("/api/experiments", scenario_);
  ASSERT_EQ(created.status, 201) << created.text;
  const std::string base = "/api/experiments/" + std::to_string(created.body["id"].get<int>());
  // The store has it within a writer flush.
  ASSERT_TRUE(eventually([&] { return tb_.get(base).status == 200; }, 10s));
  const json before = tb_.get(base).body;
  const json list_before = tb_.get("/api/experiments").body;

  expect_401(without_token("POST", base + "/start"), "start");
  expect_401(without_token("POST", base + "/stop"), "stop");
  expect_401(without_token("PATCH", base, R"({"notes": "sneaky", "tags": ["x"]})"), "notes");
  expect_401(http(port(), "PATCH", base, R"({"notes": "sneaky"})", {{"Authorization", "Bearer " + std::string(64, '0')}}),
             "a wrong token");
  expect_401(without_token("POST", "/api/experiments", scenario_), "a second create");

  const json after = tb_.get(base).body;
  EXPECT_EQ(after["status"], before["status"]);
  EXPECT_EQ(after["notes"], before["notes"]);
  EXPECT_EQ(after["tags"], before["tags"]);
  EXPECT_EQ(tb_.get("/api/experiments").body, list_before);
  // The same requests with the token do change it.
  EXPECT_EQ(tb_.patch(base, R"({"notes": "dusty floor"})").status, 200);
  EXPECT_EQ(tb_.get(base).body["notes"], "dusty floor");
  EXPECT_EQ(tb_.post(base + "/stop").status, 200);
  EXPECT_EQ(tb_.get(base).body["status"], "stopped");
}

TEST_F(Auth, RefusalsSayHowAndEstopChecksAndReadsNeedNoToken) {
  const HttpResult r = without_token("POST", "/api/experiments", scenario_);
  ASSERT_EQ(r.status, 401);
  EXPECT_NE(r.body["error"].get<std::string>().find("Authorization: Bearer"), std::string::npos) << r.text;
  EXPECT_EQ(r.body["token_file"], fs::absolute(tb_.dir() / "testbed.token").string());
  EXPECT_EQ(without_token("POST", "/api/estop").status, 200);
  EXPECT_EQ(without_token("POST", "/api/scenarios/check", scenario_).body["ok"], true);
  EXPECT_EQ(without_token("POST", "/api/scenarios/reference", scenario_).status, 200);
  EXPECT_EQ(without_token("GET", "/api/robots").status, 200);
  EXPECT_EQ(without_token("GET", "/").status, 200);
}

TEST_F(Auth, TokenFileIsOwnerOnlyAndTheDashboardLineCarriesIt) {
  struct stat st {};
  ASSERT_EQ(::stat((tb_.dir() / "testbed.token").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  EXPECT_EQ(tb_.token().size(), 64u);
  const std::smatch m = tb_.server().wait_for_output(std::regex(R"(dashboard: http://127\.0\.0\.1:(\d+)/#token=([0-9a-f]+))"));
  EXPECT_EQ(std::stoi(m[1]), port());
  EXPECT_EQ(m[2], tb_.token());
  // A restart keeps the token; the log says where it is, never what it is.
  const std::string token = tb_.token();
  tb_.server().stop();
  tb_.start_server();
  EXPECT_EQ(tb_.token(), token);
  const std::string log = tb_.server().err();
  EXPECT_NE(log.find("token in " + fs::absolute(tb_.dir() / "testbed.token").string()), std::string::npos) << log;
  EXPECT_EQ(log.find(token), std::string::npos) << "the token is in the log:\n" << log;
}

TEST_F(Auth, GivenTokenFileMustExistAndBeOwnerOnly) {
  Process missing({bin("testbed-server"), "--http-port", "0", "--udp-port", "0", "--db",
                   (tb_.dir() / "other.db").string(), "--token-file", (tb_.dir() / "nope.token").string()},
                  tb_.dir(), "missing");
  EXPECT_EQ(missing.wait_exit(), 1);
  EXPECT_NE(missing.err().find("nope.token' does not exist"), std::string::npos) << missing.err();
  const fs::path open = tb_.dir() / "open.token";
  std::ofstream(open) << std::string(64, 'a') << "\n";
  fs::permissions(open, fs::perms::owner_read | fs::perms::group_read | fs::perms::others_read);
  Process wide({bin("testbed-server"), "--http-port", "0", "--udp-port", "0", "--db",
                (tb_.dir() / "other.db").string(), "--token-file", open.string()},
               tb_.dir(), "wide");
  EXPECT_EQ(wide.wait_exit(), 1);
  EXPECT_NE(wide.err().find("chmod 600"), std::string::npos) << wide.err();
}

TEST_F(Auth, WebsocketFromAForeignOriginIs403AndFromTheDashboardOpens) {
  const auto [evil, body] = open_feed("http://evil.example");
  EXPECT_EQ(evil, 403) << body;
  EXPECT_NE(body.find("evil.example"), std::string::npos) << body;
  const auto [own, hello] = open_feed("http://127.0.0.1:" + std::to_string(port()));
  EXPECT_EQ(own, 101) << hello;
  EXPECT_EQ(json::parse(hello, nullptr, false)["type"], "hello") << hello;
  const auto [local, hello2] = open_feed("http://localhost:" + std::to_string(port()));
  EXPECT_EQ(local, 101) << hello2;
  const auto [none, hello3] = open_feed("");  // not a browser
  EXPECT_EQ(none, 101) << hello3;
  const auto [other_port, refused] = open_feed("http://127.0.0.1:1");
  EXPECT_EQ(other_port, 403) << refused;
}

}  // namespace
}  // namespace testbed::it
