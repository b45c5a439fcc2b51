// Text from the store shown on a terminal (issue 12.15c). Names, notes and tags are what
// a user or a scenario file gave: a NUL would cut a printf("%s") short and an escape
// sequence would drive the terminal. Shown escaped instead, one visible character each.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace testbed::db {

// `s` with every control character escaped: \0 \t \n \r \\ as in C, other C0 and DEL as
// \xNN, C1 controls (U+0080..U+009F) as \uNNNN, bytes that are not UTF-8 as \xNN. Printable
// UTF-8 is kept as it is.
std::string terminal_safe(std::string_view s);

// terminal_safe(s) cut to at most `width` code points (never inside one) and padded with
// spaces to `width`: a left-aligned column.
std::string column(std::string_view s, std::size_t width);

}  // namespace testbed::db
