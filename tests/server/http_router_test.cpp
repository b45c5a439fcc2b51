// Tests server/http_server.*: the Router on its own, without sockets (sync and async
// dispatch). The socket-level tests are in http_server_test.cpp and http_stream_test.cpp.
#include <gtest/gtest.h>

#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "server/http_server.h"
#include "tests/server/http_test_client.h"

namespace testbed::server {
namespace {

using namespace test;  // the shared client, fixture and helpers: http_test_client.h

// ---- Router without sockets -----------------------------------------------------------

TEST(JsonResponseTest, ErrorHasMessageAndJsonContentType) {
  const HttpResponse r = json_error(418, "teapot");
  EXPECT_EQ(r.status, 418);
  EXPECT_EQ(r.content_type, "application/json");
  EXPECT_EQ(body_of(r), json({{"error", "teapot"}}));
  EXPECT_NO_THROW(json_error(400, "bad \xff byte"));  // invalid UTF-8 is replaced, not thrown
}

TEST(RouterTest, CapturesPathParamsAndPrefersLiteralSegments) {
  const Router router = make_router();
  HttpRequest r = request("GET", "/api/items/42");
  EXPECT_EQ(body_of(router.dispatch(r)), json({{"id", "42"}}));
  EXPECT_EQ(r.params.at("id"), "42");
  HttpRequest current = request("GET", "/api/items/current");
  EXPECT_EQ(body_of(router.dispatch(current)), json({{"current", true}}));
  HttpRequest empty = request("GET", "/api/items/");
  EXPECT_EQ(router.dispatch(empty).status, 404);  // a capture needs a non-empty segment
}

TEST(RouterTest, UnknownPathIs404NamingMethodAndPath) {
  HttpRequest r = request("GET", "/x");
  const HttpResponse response = make_router().dispatch(r);
  EXPECT_EQ(response.status, 404);
  EXPECT_EQ(body_of(response), json({{"error", "no route for GET /x"}}));
}

TEST(RouterTest, WrongMethodIs405WithAllowListingThePathsMethods) {
  HttpRequest r = request("DELETE", "/api/items/7");
  const HttpResponse response = make_router().dispatch(r);
  EXPECT_EQ(response.status, 405);
  ASSERT_EQ(response.headers.size(), 1u);
  EXPECT_EQ(response.headers[0], (std::pair<std::string, std::string>{"Allow", "GET, POST"}));
  EXPECT_TRUE(body_of(response).contains("error"));
  HttpRequest head = request("HEAD", "/api/ping");  // HEAD is not special
  EXPECT_EQ(make_router().dispatch(head).status, 405);
}

TEST(RouterTest, HandlerExceptionIs500WithItsMessage) {
  HttpRequest r = request("GET", "/api/throw");
  const HttpResponse response = make_router().dispatch(r);
  EXPECT_EQ(response.status, 500);
  EXPECT_EQ(body_of(response), json({{"error", "boom"}}));
}

TEST(RouterTest, DecodesPathAndQuery) {
  HttpRequest r = request("GET", "/api/%71uery?name=a%20b+c&flag&x=%2B&&sp%61ce+key=1");
  const HttpResponse response = make_router().dispatch(r);
  ASSERT_EQ(response.status, 200) << response.body;
  EXPECT_EQ(r.path, "/api/query");
  const std::map<std::string, std::string> expected{
      {"name", "a b c"}, {"flag", ""}, {"x", "+"}, {"space key", "1"}};
  EXPECT_EQ(r.query, expected);
  HttpRequest encoded_slash = request("GET", "/api/items/a%2Fb");  // decoded within the segment
  EXPECT_EQ(body_of(make_router().dispatch(encoded_slash)), json({{"id", "a/b"}}));
}

TEST(RouterTest, MalformedPercentEscapeIs400) {
  for (const char* target : {"/api/ping%", "/api/items/%4", "/api/%zzing", "/api/query?a=%g1",
                             "/api/query?%=1", "/api/query?a=1%"}) {
    HttpRequest r = request("GET", target);
    const HttpResponse response = make_router().dispatch(r);
    EXPECT_EQ(response.status, 400) << target;
    EXPECT_TRUE(body_of(response).contains("error")) << target;
  }
}

TEST(RouterTest, PathWithoutTargetIsUsedAsGiven) {
  HttpRequest r;
  r.method = "GET";
  r.path = "/api/items/9";
  EXPECT_EQ(body_of(make_router().dispatch(r)), json({{"id", "9"}}));
}

TEST(RouterTest, RejectsMalformedPatterns) {
  Router router;
  const Handler ok = [](const HttpRequest&) { return json_response(200, {}); };
  EXPECT_THROW(router.add("GET", "api/x", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/{}", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/{id", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/{a}{b}", ok), std::invalid_argument);
  EXPECT_THROW(router.add("", "/api/x", ok), std::invalid_argument);
  EXPECT_THROW(router.add("GET", "/api/x", Handler{}), std::invalid_argument);
  EXPECT_NO_THROW(router.add("GET", "/api/{id}/x", ok));
}

TEST(RouterTest, PatchIsRoutedAndListedInAllow) {
  const Router router = make_router();
  HttpRequest r = request("PATCH", "/api/robots/4");
  r.body = R"({"name": "r4"})";
  EXPECT_EQ(body_of(router.dispatch(r)), json({{"id", "4"}, {"patch", {{"name", "r4"}}}}));
  HttpRequest get = request("GET", "/api/robots/4");
  const HttpResponse wrong = router.dispatch(get);
  EXPECT_EQ(wrong.status, 405);
  EXPECT_EQ(wrong.headers.at(0).second, "PATCH");
}

// Collects what dispatch_async replies.
struct Replies {
  std::vector<HttpResponse> got;
  HttpReply reply() {
    return [this](HttpResponse r) { got.push_back(std::move(r)); };
  }
};

TEST(RouterGuardTest, SeesTheMatchedPatternAndItsRefusalKeepsTheHandlerFromRunning) {
  Router router;
  int calls = 0;
  router.add("POST", "/api/items/{id}", [&calls](const HttpRequest&) {
    ++calls;
    return json_response(200, {{"ran", true}});
  });
  router.add_async("POST", "/api/async", [&calls](HttpRequest, HttpReply reply) {
    ++calls;
    reply(json_response(200, {{"ran", true}}));
  });
  std::vector<std::string> seen;
  router.guard([&seen](const HttpRequest& r, const std::string& pattern) -> std::optional<HttpResponse> {
    seen.push_back(pattern);
    if (r.headers.contains("x-pass")) return std::nullopt;
    return json_error(401, "no");
  });
  HttpRequest refused = request("POST", "/api/items/7");
  EXPECT_EQ(router.dispatch(refused).status, 401);
  Replies replies;
  router.dispatch_async(request("POST", "/api/async"), replies.reply());
  ASSERT_EQ(replies.got.size(), 1u);
  EXPECT_EQ(replies.got[0].status, 401);
  EXPECT_EQ(calls, 0);
  HttpRequest passed = request("POST", "/api/items/7");
  passed.headers["x-pass"] = "1";
  EXPECT_EQ(router.dispatch(passed).status, 200);
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(seen, (std::vector<std::string>{"/api/items/{id}", "/api/async", "/api/items/{id}"}));
  // Routing errors are answered before the guard is asked.
  HttpRequest unknown = request("POST", "/nowhere");
  EXPECT_EQ(router.dispatch(unknown).status, 404);
  HttpRequest wrong_method = request("GET", "/api/items/7");
  EXPECT_EQ(router.dispatch(wrong_method).status, 405);
  EXPECT_EQ(seen.size(), 3u);
}

TEST(RouterGuardTest, RoutesListsMethodsAndPatternsInOrder) {
  Router router;
  const Handler ok = [](const HttpRequest&) { return json_response(200, {}); };
  router.add("GET", "/a/{id}", ok);
  router.add_async("PATCH", "/b", [](HttpRequest, HttpReply reply) { reply(json_response(200, {})); });
  const auto routes = router.routes();
  ASSERT_EQ(routes.size(), 2u);
  EXPECT_EQ(routes[0].method, "GET");
  EXPECT_EQ(routes[0].pattern, "/a/{id}");
  EXPECT_EQ(routes[1].method, "PATCH");
  EXPECT_EQ(routes[1].pattern, "/b");
}

TEST(RouterAsyncTest, DispatchAsyncAnswersSyncRoutesAndRoutingErrorsAtOnce) {
  const Router router = make_router();
  Replies replies;
  router.dispatch_async(request("GET", "/api/items/5"), replies.reply());
  router.dispatch_async(request("GET", "/nowhere"), replies.reply());
  router.dispatch_async(request("GET", "/api/throw"), replies.reply());
  ASSERT_EQ(replies.got.size(), 3u);
  EXPECT_EQ(body_of(replies.got[0]), json({{"id", "5"}}));
  EXPECT_EQ(replies.got[1].status, 404);
  EXPECT_EQ(body_of(replies.got[2]), json({{"error", "boom"}}));
}

TEST(RouterAsyncTest, AsyncHandlerGetsParamsAndItsSecondReplyIsIgnored) {
  Router router;
  HttpReply kept;
  router.add_async("GET", "/a/{id}", [&kept](HttpRequest r, HttpReply reply) {
    kept = reply;  // a copy shares the guard
    reply(json_response(200, {{"id", r.params.at("id")}}));
    reply(json_response(200, {{"again", true}}));
  });
  Replies replies;
  router.dispatch_async(request("GET", "/a/x"), replies.reply());
  kept(json_response(200, {{"later", true}}));
  ASSERT_EQ(replies.got.size(), 1u);
  EXPECT_EQ(body_of(replies.got[0]), json({{"id", "x"}}));
}

TEST(RouterAsyncTest, AsyncHandlerExceptionIs500UnlessItHadReplied) {
  Router router;
  router.add_async("GET", "/throw",
                   [](HttpRequest, HttpReply) { throw std::runtime_error("async boom"); });
  router.add_async("GET", "/reply-then-throw", [](HttpRequest, HttpReply reply) {
    reply(json_response(201, {}));
    throw std::runtime_error("late");
  });
  Replies replies;
  router.dispatch_async(request("GET", "/throw"), replies.reply());
  router.dispatch_async(request("GET", "/reply-then-throw"), replies.reply());
  ASSERT_EQ(replies.got.size(), 2u);
  EXPECT_EQ(replies.got[0].status, 500);
  EXPECT_EQ(body_of(replies.got[0]), json({{"error", "async boom"}}));
  EXPECT_EQ(replies.got[1].status, 201);
}

TEST(RouterAsyncTest, SyncDispatchOfAnAsyncRouteIs500) {
  Router router;
  router.add_async("GET", "/a",
                   [](HttpRequest, HttpReply reply) { reply(json_response(200, {})); });
  HttpRequest r = request("GET", "/a");
  const HttpResponse response = router.dispatch(r);
  EXPECT_EQ(response.status, 500);
  EXPECT_NE(body_of(response)["error"].get<std::string>().find("dispatch_async"),
            std::string::npos);
  EXPECT_THROW(router.add_async("GET", "/b", AsyncHandler{}), std::invalid_argument);
  EXPECT_THROW(router.add_async("GET", "b", [](HttpRequest, HttpReply) {}), std::invalid_argument);
}

}  // namespace
}  // namespace testbed::server
