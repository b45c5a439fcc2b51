#include "db/export.h"

#include <charconv>
#include <cmath>

namespace testbed::db {
namespace {

void number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 17);
  out.append(buf, r.ptr);
}

void json_string(std::string& out, const std::string& s) {
  out += '"';
  for (const char c : s) {
    if (c == '"' || c == '\\') out += '\\', out += c;
    else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else out += c;
  }
  out += '"';
}

void opt(std::string& out, const char* key, const std::optional<double>& v) {
  out += ",\"";
  out += key;
  out += "\":";
  if (v) number(out, *v);
  else out += "null";
}

}  // namespace

bool parse_export_format(const std::string& s, ExportFormat& out) {
  if (s == "csv") out = ExportFormat::kCsv;
  else if (s == "json") out = ExportFormat::kJson;
  else return false;
  return true;
}

SampleExporter::SampleExporter(SampleCursor cursor, ExportFormat format)
    : cursor_(std::move(cursor)), format_(format) {}

void SampleExporter::row(std::string& out, const SampleRecord& s) {
  if (format_ == ExportFormat::kCsv) {
    const double vals[] = {s.true_x.value_or(s.x), s.true_y.value_or(s.y), s.true_theta.value_or(s.theta),
                           s.v, s.omega, s.ex, s.ey, s.u1, s.u2, s.tau_r, s.tau_l};
    number(out, s.t);
    out += ',';
    out += s.agent;
    for (double v : vals) out += ',', number(out, v);
    out += '\n';
    return;
  }
  if (rows_ > 0) out += ",\n";
  out += "{\"t\":";
  number(out, s.t);
  out += ",\"agent\":";
  json_string(out, s.agent);
  const std::pair<const char*, double> cols[] = {
      {"seq", static_cast<double>(s.seq)}, {"x", s.x}, {"y", s.y}, {"theta", s.theta}, {"v", s.v},
      {"omega", s.omega}, {"ex", s.ex}, {"ey", s.ey}, {"u1", s.u1}, {"u2", s.u2},
      {"tau_r", s.tau_r}, {"tau_l", s.tau_l}, {"overruns", static_cast<double>(s.overruns)}};
  for (const auto& [k, v] : cols) {
    out += ",\"";
    out += k;
    out += "\":";
    number(out, v);
  }
  opt(out, "true_x", s.true_x);
  opt(out, "true_y", s.true_y);
  opt(out, "true_theta", s.true_theta);
  opt(out, "latency", s.latency);
  out += ",\"mode\":";
  json_string(out, s.mode);
  out += '}';
}

bool SampleExporter::next(std::string& out, std::size_t bytes) {
  if (done_) return false;
  const std::size_t start = out.size();
  if (!started_) {
    started_ = true;
    out += format_ == ExportFormat::kCsv ? "t,agent,x,y,theta,v,omega,ex,ey,u1,u2,tau_r,tau_l\n" : "[\n";
  }
  SampleRecord s;
  while (out.size() - start < bytes) {
    if (!cursor_.next(s)) {
      if (format_ == ExportFormat::kJson) out += "\n]\n";
      done_ = true;
      return true;
    }
    row(out, s);
    ++rows_;
  }
  return true;
}

}  // namespace testbed::db
