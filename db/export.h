// Samples out of the store as CSV (the columns of testbed-sim's samples.csv) or JSON,
// produced piece by piece from a cursor so that no experiment is ever held in memory.
#pragma once

#include <string>

#include "db/store.h"

namespace testbed::db {

enum class ExportFormat { kCsv, kJson };

// CSV: t,agent,x,y,theta,v,omega,ex,ey,u1,u2,tau_r,tau_l with 17 significant digits;
// x, y, theta are the true pose where the plant was simulated, else the pose the
// controller used. JSON: an array of objects with every stored column.
class SampleExporter {
 public:
  SampleExporter(SampleCursor cursor, ExportFormat format);
  // Appends the next piece (about `bytes` long) to `out`; false once everything,
  // including the header or the closing bracket, has been produced.
  bool next(std::string& out, std::size_t bytes = 64 * 1024);
  std::size_t rows() const { return rows_; }

 private:
  void row(std::string& out, const SampleRecord& s);
  SampleCursor cursor_;
  ExportFormat format_;
  bool started_ = false, done_ = false;
  std::size_t rows_ = 0;
};

bool parse_export_format(const std::string& s, ExportFormat& out);

}  // namespace testbed::db
