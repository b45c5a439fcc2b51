// Creating an experiment never waits on the store on the io thread (issue 13): while
// another connection holds the store's write lock (as the writer does while it commits a
// long batch), POST /api/experiments' insert waits on the workers, and the hub meanwhile
// answers a HELLO; once the lock is released the experiment is created with the id the
// catalog assigned. No timing is asserted: the lock is held until the WELCOME has come.
#include <gtest/gtest.h>

#include <array>
#include <boost/asio/ip/udp.hpp>
#include <boost/asio/thread_pool.hpp>
#include <chrono>
#include <optional>

#include "db/store.h"
#include "protocol/messages.h"
#include "server/hub.h"
#include "tests/db/store_test_util.h"
#include "tests/protocol/datagram_util.h"

namespace testbed::server {
namespace {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;

constexpr auto kHangGuard = 10s;  // only there so a broken hub cannot hang ctest

const char* const kScenario = R"({
  "name": "created", "duration": 10,
  "reference": {"type": "circle", "speed": 0.5, "turn_rate": 0.1},
  "agents": [{"id": "a1", "robot": "agent1", "leader": "reference", "start": [0, 0, 0]}]
})";

TEST(HubCreate, TheCatalogInsertWaitsOnTheWorkersWhileTheIoThreadAnswers) {
  db::test::TempStore store;
  db::Store catalog = db::Store::open(store.path());
  db::Store other = db::Store::open(store.path());
  for (int i = 0; i < 4; ++i) other.create_experiment(db::test::experiment_record(0, "finished"));
  asio::io_context io;
  asio::thread_pool workers(1);
  Hub hub(io, {.udp = {asio::ip::make_address("127.0.0.1"), 0},
               .verbose = false,
               .catalog = &catalog,
               .workers = &workers});
  hub.start();

  other.begin();  // BEGIN IMMEDIATE: the write lock, as the writer's batch holds it
  std::optional<CommandResult> created;
  hub.create_experiment(kScenario, false, [&](const CommandResult& r) { created = r; });
  EXPECT_FALSE(created.has_value());

  udp::socket peer(io, udp::endpoint(asio::ip::make_address("127.0.0.1"), 0));
  std::array<std::uint8_t, 2048> rx{};
  udp::endpoint from;
  bool pong = false;
  peer.async_receive_from(asio::buffer(rx), from, [&](boost::system::error_code ec, std::size_t n) {
    pong =
        !ec && std::holds_alternative<protocol::Welcome>(protocol::decode({rx.data(), n}).message);
  });
  protocol::Hello h;
  h.name = protocol::Name("a9");
  peer.send_to(asio::buffer(protocol::datagram_of(h, 0, 1)),
               udp::endpoint(asio::ip::make_address("127.0.0.1"), hub.udp_port()));
  const auto deadline = std::chrono::steady_clock::now() + kHangGuard;
  while (!pong && std::chrono::steady_clock::now() < deadline) io.run_one_for(10ms);
  EXPECT_TRUE(pong) << "the io thread did not answer while the insert waited";
  EXPECT_FALSE(created.has_value()) << "created while the store was locked";

  other.commit();  // the lock released: the insert goes through, the hub takes the experiment
  while (!created && std::chrono::steady_clock::now() < deadline) io.run_one_for(10ms);
  ASSERT_TRUE(created.has_value());
  EXPECT_EQ(created->status, CommandStatus::kCreated) << created->body;
  EXPECT_EQ(created->body["id"], 5);  // the catalog's AUTOINCREMENT, after the 4 before
  EXPECT_TRUE(hub.has_experiment(5));
  EXPECT_EQ(catalog.experiment(5)->status, "created");
  workers.join();
}

}  // namespace
}  // namespace testbed::server
