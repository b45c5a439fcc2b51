// Experiment store throughput (issue 4): sample ingest through db::Writer against a bare
// prepared-insert loop measured in the same run (the floor), and the CSV export of a
// 1-million-sample experiment. Plain timing: every case runs --reps times, the
// repetitions interleaved (so that a change of load hits every case alike), and the
// median is reported with the range. Run:
//   build/bin/bench-store [--reps 5] [--samples 200000] [--export-samples 1000000]
// Store files go to a fresh directory under the temp directory ($TMPDIR or /tmp), removed
// at the end. Figures and findings: docs/performance.md, "Experiment store (issue 4)".
#include <sqlite3.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "common/cli.h"
#include "db/export.h"
#include "db/sqlite_util.h"
#include "db/store.h"
#include "db/writer.h"

namespace {

using namespace testbed;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

constexpr int kAgents = 4;
const char* const kAgentIds[kAgents] = {"a1", "a2", "a3", "a4"};
constexpr int kFloorBatch = 1000;  // rows per transaction of the floor loops

struct Options {
  int reps = 5;
  int samples = 200'000;           // per ingest repetition
  int export_samples = 1'000'000;  // in the exported experiment
};

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// CPU time of the whole process (all its threads) [s]: what a case costs, whatever the load.
double cpu_seconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }

std::string load_average() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  f >> a >> b >> c;
  return a + " " + b + " " + c;
}

// The run's store files, in a directory of its own that is removed with them.
class TempDir {
 public:
  TempDir()
      : path_(fs::temp_directory_path() / ("bench-store-" + std::to_string(::getpid()))) {
    fs::remove_all(path_);
    fs::create_directory(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string store(const std::string& name) const { return (path_ / (name + ".db")).string(); }
  static void remove_store(const std::string& path) {
    for (const char* suffix : {"", "-wal", "-shm"}) fs::remove(path + suffix);
  }
  std::string str() const { return path_.string(); }

 private:
  fs::path path_;
};

// Samples as a live run logs them: kAgents robots on concentric circles at 100 Hz, the
// agents interleaved in arrival order, with sensor-like noise so that every double needs
// its 17 digits (as real data does).
class SampleSource {
 public:
  explicit SampleSource(std::int64_t experiment) : experiment_(experiment) {}
  void next(db::SampleRecord& s) {
    const int k = n_ % kAgents;
    const std::int64_t tick = n_ / kAgents;
    ++n_;
    const double radius = 1.0 + 0.3 * k;
    const double t = 0.01 * static_cast<double>(tick) + 1e-4 * k;
    const double phase = 0.5 * t + 2 * std::numbers::pi * k / kAgents;
    s.experiment = experiment_;
    s.agent = kAgentIds[k];
    s.t = t;
    s.seq = tick;
    s.x = radius * std::cos(phase) + noise(1e-3);
    s.y = radius * std::sin(phase) + noise(1e-3);
    s.theta = std::remainder(phase + std::numbers::pi / 2 + noise(1e-3), 2 * std::numbers::pi);
    s.v = 0.5 * radius + noise(5e-3);
    s.omega = 0.5 + noise(1e-2);
    s.ex = noise(2e-3);
    s.ey = noise(2e-3);
    s.u1 = noise(0.05);
    s.u2 = noise(0.1);
    s.tau_r = 0.3 + noise(0.05);
    s.tau_l = 0.28 + noise(0.05);
    s.true_x = s.x + noise(5e-4);
    s.true_y = s.y + noise(5e-4);
    s.true_theta = s.theta + noise(1e-4);
    s.latency = 0.002 + 0.004 * uniform_(rng_);
    s.overruns = tick / 50'000;
    s.mode = "running";
  }
  std::vector<db::SampleRecord> take(int n) {
    std::vector<db::SampleRecord> out(static_cast<std::size_t>(n));
    for (db::SampleRecord& s : out) next(s);
    return out;
  }

 private:
  double noise(double sigma) { return sigma * normal_(rng_); }
  std::int64_t experiment_;
  std::int64_t n_ = 0;
  std::mt19937_64 rng_{20240604};
  std::normal_distribution<double> normal_;
  std::uniform_real_distribution<double> uniform_;
};

db::ExperimentRecord experiment_record() {
  db::ExperimentRecord e;
  e.id = 1;
  e.name = "circle pentagon";
  e.status = "running";
  e.scenario = R"({"name": "circle pentagon", "duration": 2500})";
  e.created = 1.7e9;
  e.started = 1.7e9 + 1;
  e.duration = 2500;
  return e;
}

db::AgentRecord agent_record(int k) {
  db::AgentRecord a;
  a.experiment = 1;
  a.agent = kAgentIds[k];
  a.daemon = std::string("robot-") + kAgentIds[k];
  a.plant = "sim";
  a.robot = "agent1";
  a.leader = "reference";
  return a;
}

void add_experiment(db::Store& s) {
  s.begin();
  s.insert_experiment(experiment_record());
  for (int k = 0; k < kAgents; ++k) s.insert_agent(agent_record(k));
  s.commit();
}

void expect_samples(const std::string& path, std::size_t n) {
  const db::Store s = db::Store::open(path, db::Store::Mode::kReadOnly);
  const auto got = static_cast<std::size_t>(s.count_samples(1));
  if (got != n)
    throw std::runtime_error(path + ": " + std::to_string(got) + " samples, expected " + std::to_string(n));
}

std::uint64_t file_size_or_0(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  return ec ? 0 : n;
}

// One ingest repetition: samples/s to the last commit (floor) or to flush() done (writer),
// samples/s until the store is closed (the closing checkpoint included), the CPU time
// until then, the WAL file's size before the close (its high-water mark: SQLite reuses
// the file, never shrinks it).
struct IngestRun {
  double rate = 0, closed_rate = 0, wal_mb = 0;
  double cpu_us = 0;     // CPU time per sample [µs], all threads, until closed
  double push_rate = 0;  // writer: pushes/s of the producer
  std::uint64_t dropped = 0, batches = 0, errors = 0;
};

// The floor: Store::insert_sample in 1000-row transactions on the caller's thread.
IngestRun floor_run(const std::string& path, const std::vector<db::SampleRecord>& rows,
                    bool auto_checkpoint) {
  IngestRun r;
  auto s = std::make_unique<db::Store>(db::Store::open(path));
  if (!auto_checkpoint) db::exec(s->handle(), "PRAGMA wal_autocheckpoint = 0", "autocheckpoint off");
  add_experiment(*s);
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  for (std::size_t i = 0; i < rows.size(); i += kFloorBatch) {
    s->begin();
    for (std::size_t k = i; k < std::min(rows.size(), i + kFloorBatch); ++k) s->insert_sample(rows[k]);
    s->commit();
  }
  r.rate = static_cast<double>(rows.size()) / seconds_since(t0);
  r.wal_mb = static_cast<double>(file_size_or_0(path + "-wal")) / 1e6;
  s.reset();
  r.closed_rate = static_cast<double>(rows.size()) / seconds_since(t0);
  r.cpu_us = (cpu_seconds() - c0) / static_cast<double>(rows.size()) * 1e6;
  expect_samples(path, rows.size());
  return r;
}

// Below the floor: a raw sqlite3 prepared INSERT into a table with the same columns but
// no index, no triggers and no foreign key, in 1000-row transactions.
IngestRun raw_run(const std::string& path, const std::vector<db::SampleRecord>& rows) {
  IngestRun r;
  db::DbHandle db = db::open_db(path, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX);
  db::exec(db.get(),
           "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL;"
           "CREATE TABLE samples (experiment INTEGER NOT NULL, agent TEXT NOT NULL, t REAL NOT NULL,"
           " seq INTEGER NOT NULL, x REAL, y REAL, theta REAL, v REAL, omega REAL, ex REAL, ey REAL,"
           " u1 REAL, u2 REAL, tau_r REAL, tau_l REAL, true_x REAL, true_y REAL, true_theta REAL,"
           " latency REAL, overruns INTEGER NOT NULL DEFAULT 0, mode TEXT NOT NULL DEFAULT 'running')",
           "create bare table");
  db::Stmt ins(db.get(),
               "INSERT INTO samples VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14,"
               " ?15, ?16, ?17, ?18, ?19, ?20, ?21)",
               "insert");
  db::Stmt begin(db.get(), "BEGIN IMMEDIATE", "begin"), commit(db.get(), "COMMIT", "commit");
  sqlite3_stmt* st = ins.get();
  const auto opt = [&](int i, const std::optional<double>& v) {
    if (v) sqlite3_bind_double(st, i, *v);
    else sqlite3_bind_null(st, i);
  };
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  for (std::size_t i = 0; i < rows.size(); i += kFloorBatch) {
    begin.run();
    for (std::size_t k = i; k < std::min(rows.size(), i + kFloorBatch); ++k) {
      const db::SampleRecord& s = rows[k];
      sqlite3_bind_int64(st, 1, s.experiment);
      sqlite3_bind_text(st, 2, s.agent.data(), static_cast<int>(s.agent.size()), SQLITE_STATIC);
      sqlite3_bind_double(st, 3, s.t);
      sqlite3_bind_int64(st, 4, s.seq);
      const double vals[] = {s.x, s.y, s.theta, s.v, s.omega, s.ex, s.ey, s.u1, s.u2, s.tau_r, s.tau_l};
      int col = 5;
      for (double v : vals) sqlite3_bind_double(st, col++, v);
      opt(16, s.true_x);
      opt(17, s.true_y);
      opt(18, s.true_theta);
      opt(19, s.latency);
      sqlite3_bind_int64(st, 20, s.overruns);
      sqlite3_bind_text(st, 21, s.mode.data(), static_cast<int>(s.mode.size()), SQLITE_STATIC);
      if (sqlite3_step(st) != SQLITE_DONE) db::fail(db.get(), "raw insert");
      sqlite3_reset(st);
    }
    commit.run();
  }
  r.rate = static_cast<double>(rows.size()) / seconds_since(t0);
  r.wal_mb = static_cast<double>(file_size_or_0(path + "-wal")) / 1e6;
  ins = db::Stmt();
  begin = db::Stmt();
  commit = db::Stmt();
  db.reset();
  r.closed_rate = static_cast<double>(rows.size()) / seconds_since(t0);
  r.cpu_us = (cpu_seconds() - c0) / static_cast<double>(rows.size()) * 1e6;
  return r;
}

// The real path: a producer thread pushes every sample into db::Writer as fast as it can,
// then flush(); timed from the first push to flush() done, and to the Writer closed.
IngestRun writer_run(const std::string& path, const std::vector<db::SampleRecord>& rows,
                     db::Checkpoint checkpoint) {
  IngestRun r;
  db::WriterOptions opt;
  opt.max_queued = rows.size();  // never drop: the figure is the writer's, not the queue's
  opt.checkpoint = checkpoint;
  auto w = std::make_unique<db::Writer>(path, opt);
  w->push(experiment_record());
  for (int k = 0; k < kAgents; ++k) w->push(agent_record(k));
  w->flush();
  const std::uint64_t batches0 = w->batches();
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  std::thread producer([&] {
    for (const db::SampleRecord& s : rows) w->push(s);
    r.push_rate = static_cast<double>(rows.size()) / seconds_since(t0);
  });
  producer.join();
  w->flush();
  r.rate = static_cast<double>(rows.size()) / seconds_since(t0);
  r.dropped = w->dropped();
  r.batches = w->batches() - batches0;
  r.errors = w->errors();
  r.wal_mb = static_cast<double>(file_size_or_0(path + "-wal")) / 1e6;
  if (r.errors) std::fprintf(stderr, "bench-store: writer errors: %s\n", w->last_error().c_str());
  w.reset();
  r.closed_rate = static_cast<double>(rows.size()) / seconds_since(t0);
  r.cpu_us = (cpu_seconds() - c0) / static_cast<double>(rows.size()) * 1e6;
  expect_samples(path, rows.size() - r.dropped);
  return r;
}

// One experiment of n samples, written directly in large transactions, then finished.
void build_export_store(const std::string& path, int n) {
  db::Store s = db::Store::open(path);
  add_experiment(s);
  SampleSource src(1);
  db::SampleRecord rec;
  for (int i = 0; i < n; i += 50'000) {
    s.begin();
    for (int k = i; k < std::min(n, i + 50'000); ++k) {
      src.next(rec);
      s.insert_sample(rec);
    }
    s.commit();
  }
  s.update_status(1, "finished", 0, 1.7e9 + 2502, "duration reached");
}

struct ExportRun {
  double seconds = 0, cpu = 0;  // wall, CPU [s]
  std::size_t rows = 0, bytes = 0;
};

// As `testbed-db export 1 > /dev/null` does: open read-only, the exporter's 64 KiB pieces
// written out. With csv false: the cursor alone, every row read and decoded, no text.
ExportRun export_run(const std::string& path, bool csv) {
  ExportRun r;
  const auto t0 = Clock::now();
  const double c0 = cpu_seconds();
  const db::Store s = db::Store::open(path, db::Store::Mode::kReadOnly);
  if (csv) {
    std::unique_ptr<std::FILE, int (*)(std::FILE*)> out(std::fopen("/dev/null", "wb"), &std::fclose);
    if (!out) throw std::runtime_error("cannot open /dev/null");
    db::SampleExporter ex(s.samples(1), db::ExportFormat::kCsv);
    std::string chunk;
    while (ex.next(chunk)) {
      if (std::fwrite(chunk.data(), 1, chunk.size(), out.get()) != chunk.size())
        throw std::runtime_error("write to /dev/null failed");
      r.bytes += chunk.size();
      chunk.clear();
    }
    r.rows = ex.rows();
  } else {
    db::SampleCursor c = s.samples(1);
    db::SampleRecord rec;
    while (c.next(rec)) ++r.rows;
  }
  r.seconds = seconds_since(t0);
  r.cpu = cpu_seconds() - c0;
  return r;
}

// The median and the range of one figure over the repetitions.
struct Stat {
  double median = 0, min = 0, max = 0;
};
Stat stat(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return {n % 2 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2, v.front(), v.back()};
}
template <class T>
Stat stat_of(const std::vector<T>& runs, double T::*field) {
  std::vector<double> v;
  for (const T& r : runs) v.push_back(r.*field);
  return stat(std::move(v));
}

struct IngestCase {
  const char* name;
  std::function<IngestRun(const std::string&, const std::vector<db::SampleRecord>&)> run;
  bool writer = false;
  std::vector<IngestRun> runs;
};

// The median over the repetitions of a's figure over b's in the same repetition: the two
// ran one after the other, under about the same load.
double paired_ratio(const IngestCase& a, const IngestCase& b, double IngestRun::*field) {
  std::vector<double> v;
  for (std::size_t i = 0; i < a.runs.size(); ++i) v.push_back(a.runs[i].*field / (b.runs[i].*field));
  return stat(std::move(v)).median;
}

void print_ingest(const std::vector<IngestCase>& cases, const IngestCase& floor, const IngestCase& before,
                  const IngestCase& after) {
  std::printf("  %-44s %22s %6s %22s %6s %7s %8s\n", "case", "samples/s [range]", "ratio", "until closed [range]",
              "ratio", "CPU us", "WAL MB");
  for (const IngestCase& c : cases) {
    const Stat rate = stat_of(c.runs, &IngestRun::rate), closed = stat_of(c.runs, &IngestRun::closed_rate);
    std::printf("  %-44s %8.0f [%5.0fk-%4.0fk] %6.2f %8.0f [%5.0fk-%4.0fk] %6.2f %7.2f %8.1f\n", c.name,
                rate.median, rate.min / 1e3, rate.max / 1e3, paired_ratio(c, floor, &IngestRun::rate),
                closed.median, closed.min / 1e3, closed.max / 1e3, paired_ratio(c, floor, &IngestRun::closed_rate),
                stat_of(c.runs, &IngestRun::cpu_us).median, stat_of(c.runs, &IngestRun::wal_mb).max);
  }
  for (const IngestCase& c : cases) {
    if (!c.writer) continue;
    std::uint64_t dropped = 0, errors = 0;
    std::vector<double> batches;
    for (const IngestRun& r : c.runs) {
      dropped += r.dropped;
      errors += r.errors;
      batches.push_back(static_cast<double>(r.batches));
    }
    std::printf("  %s: producer %.2f M pushes/s, %.0f batches, dropped %llu, errors %llu (all repetitions)\n",
                c.name, stat_of(c.runs, &IngestRun::push_rate).median / 1e6, stat(batches).median,
                static_cast<unsigned long long>(dropped), static_cast<unsigned long long>(errors));
  }
  std::printf("  checkpoint change, Writer between batches / SQLite's: samples/s x %.2f, until closed x %.2f,"
              " CPU per sample x %.2f\n",
              paired_ratio(after, before, &IngestRun::rate), paired_ratio(after, before, &IngestRun::closed_rate),
              paired_ratio(after, before, &IngestRun::cpu_us));
  std::printf("  samples/s: to the last commit (floor, raw) or to flush() done (Writer); until closed: to the\n"
              "  connection closed (its final checkpoint included); ratio: to the floor's, median of the\n"
              "  repetitions' ratios; CPU us: per sample, all threads, until closed; WAL MB: largest -wal file\n");
}

void ingest(const Options& o, const TempDir& dir) {
  const auto writer = [](db::Checkpoint c) {
    return [c](auto& p, auto& rows) { return writer_run(p, rows, c); };
  };
  std::vector<IngestCase> cases = {
      {"raw sqlite3 INSERT, no index/triggers/FK", raw_run, false, {}},
      {"floor: Store::insert_sample, 1000-row txns", [](auto& p, auto& rows) { return floor_run(p, rows, true); },
       false, {}},
      {"floor, wal_autocheckpoint = 0", [](auto& p, auto& rows) { return floor_run(p, rows, false); }, false, {}},
      {"Writer, SQLite's automatic checkpoints", writer(db::Checkpoint::kSqlite), true, {}},
      {"Writer, checkpoints between batches", writer(db::Checkpoint::kBetweenBatches), true, {}},
  };
  const std::vector<db::SampleRecord> rows = SampleSource(1).take(o.samples);
  std::printf("ingest: %d samples (%d agents, interleaved) per repetition into a fresh WAL store\n",
              o.samples, kAgents);
  for (int rep = 0; rep < o.reps; ++rep) {
    for (IngestCase& c : cases) {
      const std::string path = dir.store("ingest");
      c.runs.push_back(c.run(path, rows));
      TempDir::remove_store(path);
    }
  }
  print_ingest(cases, cases[1], cases[3], cases[4]);
}

void export_csv(const Options& o, const TempDir& dir) {
  const std::string path = dir.store("export");
  const auto t0 = Clock::now();
  build_export_store(path, o.export_samples);
  std::printf("export: one finished experiment of %d samples (%d agents x %d), store %.0f MB, built in %.1f s\n",
              o.export_samples, kAgents, o.export_samples / kAgents,
              static_cast<double>(file_size_or_0(path)) / 1e6, seconds_since(t0));
  std::vector<ExportRun> scan, csv;
  for (int rep = 0; rep < o.reps; ++rep) {
    scan.push_back(export_run(path, false));
    csv.push_back(export_run(path, true));
  }
  for (const auto& runs : {scan, csv})
    if (runs.front().rows != static_cast<std::size_t>(o.export_samples))
      throw std::runtime_error("export read " + std::to_string(runs.front().rows) + " rows");
  const Stat s = stat_of(scan, &ExportRun::seconds), c = stat_of(csv, &ExportRun::seconds);
  const double mb = static_cast<double>(csv.front().bytes) / 1e6;
  std::printf("  %-44s %8.3f s [%.3f-%.3f] (CPU %.3f s) %5.2f M rows/s\n",
              "cursor only (read + decode, no text)", s.median, s.min, s.max, stat_of(scan, &ExportRun::cpu).median,
              o.export_samples / s.median / 1e6);
  std::printf("  %-44s %8.3f s [%.3f-%.3f] (CPU %.3f s) %5.2f M rows/s, %.0f MB at %.0f MB/s, %.2f x cursor\n",
              "SampleExporter CSV to /dev/null", c.median, c.min, c.max, stat_of(csv, &ExportRun::cpu).median,
              o.export_samples / c.median / 1e6, mb, mb / c.median, c.median / s.median);
  TempDir::remove_store(path);
}

void add_options(CLI::App& app, Options& o) {
  testbed::cli::setup(app, "Exit codes: 0 ok, 1 a store failed, 2 bad usage.");
  const auto count = testbed::cli::whole_in(1, 100'000'000);
  app.add_option("--reps", o.reps, "repetitions (interleaved)")
      ->type_name("N")
      ->check(count)
      ->capture_default_str();
  app.add_option("--samples", o.samples, "samples ingested per run")
      ->type_name("N")
      ->check(count)
      ->capture_default_str();
  app.add_option("--export-samples", o.export_samples, "samples exported per run")
      ->type_name("N")
      ->check(count)
      ->capture_default_str();
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{
      "bench-store: ingest through db::Writer against a bare insert loop, and the CSV "
      "export.",
      "bench-store"};
  add_options(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Error& e) {
    return testbed::cli::exit(app, e);
  }
  try {
    const TempDir dir;
    std::printf("bench-store: %d repetitions (interleaved), medians [range]; store files in %s\n", o.reps,
                dir.str().c_str());
    std::printf("load average at start: %s; SQLite %s\n", load_average().c_str(), sqlite3_libversion());
    const auto t0 = Clock::now();
    ingest(o, dir);
    export_csv(o, dir);
    std::printf("load average at end: %s; total %.0f s\n", load_average().c_str(), seconds_since(t0));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench-store: %s\n", e.what());
    return 1;
  }
  return 0;
}
