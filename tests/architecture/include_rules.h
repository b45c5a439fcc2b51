// The include checker: every #include of a folder's .h/.cpp files against the allow-list
// of docs/architecture.md (its ```include-rules block). Rules, one a line:
//   group NAME = PREFIX [PREFIX ...]   an external library: headers <PREFIX...>
//   FOLDER: FOLDER ... | GROUP ...     what FOLDER's files may include: "X/..." of the
//                                      project folders named, <...> of the groups named
//   FOLDER: *                          anything (tests, benchmarks)
// A "X/..." include of a top-level folder X not named is reported, and so is a <...>
// header of a group not named; other <...> headers (the standard library, POSIX) are
// free. A folder holding .h/.cpp files without a rule is reported too, so a new folder
// gets its line in the document.
#pragma once

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace testbed::architecture {

struct FolderRule {
  bool any = false;
  std::set<std::string> folders;  // project folders it may include
  std::set<std::string> groups;   // external groups it may include
};

struct IncludeRules {
  std::map<std::string, std::vector<std::string>> groups;  // name -> header prefixes
  std::map<std::string, FolderRule> folders;
};

inline std::vector<std::string> words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> w;
  for (std::string x; in >> x;) w.push_back(x);
  return w;
}

// The rules of the first ```include-rules block of a Markdown text. Throws
// std::invalid_argument on a line it cannot read or when there is no block.
inline IncludeRules parse_rules(const std::string& markdown) {
  std::istringstream in(markdown);
  IncludeRules r;
  bool inside = false, found = false;
  int n = 0;
  for (std::string line; std::getline(in, line);) {
    ++n;
    if (!inside) {
      if (line.rfind("```include-rules", 0) == 0) inside = found = true;
      continue;
    }
    if (line.rfind("```", 0) == 0) break;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    const std::vector<std::string> w = words(line);
    if (w.empty()) continue;
    auto bad = [&] { throw std::invalid_argument("line " + std::to_string(n) + ": " + line); };
    if (w[0] == "group") {
      if (w.size() < 4 || w[2] != "=") bad();
      r.groups[w[1]].assign(w.begin() + 3, w.end());
      continue;
    }
    if (w[0].size() < 2 || w[0].back() != ':') bad();
    FolderRule& f = r.folders[w[0].substr(0, w[0].size() - 1)];
    bool external = false;
    for (std::size_t i = 1; i < w.size(); ++i) {
      if (w[i] == "*")
        f.any = true;
      else if (w[i] == "|")
        external = true;
      else
        (external ? f.groups : f.folders).insert(w[i]);
    }
  }
  if (!found) throw std::invalid_argument("no ```include-rules block");
  for (const auto& [name, f] : r.folders)
    for (const std::string& g : f.groups)
      if (!r.groups.count(g)) throw std::invalid_argument(name + ": unknown group " + g);
  return r;
}

// "path:line: what" for every include a rule does not allow, in path order.
inline std::vector<std::string> check_tree(const std::filesystem::path& root,
                                           const IncludeRules& rules) {
  namespace fs = std::filesystem;
  std::set<std::string> top;  // the project's top-level folders
  for (const auto& e : fs::directory_iterator(root))
    if (e.is_directory()) top.insert(e.path().filename().string());
  std::vector<std::string> out;
  std::vector<fs::path> files;
  for (const std::string& folder : top) {
    if (folder.starts_with(".") || folder.starts_with("build")) continue;
    std::vector<fs::path> mine;
    for (const auto& e : fs::recursive_directory_iterator(root / folder)) {
      const std::string ext = e.path().extension().string();
      if (e.is_regular_file() && (ext == ".h" || ext == ".cpp" || ext == ".in"))
        mine.push_back(e.path());
    }
    if (mine.empty() || folder == "web") continue;  // web/node_modules: not ours
    if (!rules.folders.count(folder)) {
      out.push_back(folder + "/: no rule in docs/architecture.md");
      continue;
    }
    files.insert(files.end(), mine.begin(), mine.end());
  }
  std::sort(files.begin(), files.end());
  for (const fs::path& file : files) {
    const std::string rel = fs::relative(file, root).generic_string();
    const FolderRule& rule = rules.folders.at(rel.substr(0, rel.find('/')));
    if (rule.any) continue;
    std::ifstream in(file);
    int n = 0;
    for (std::string line; std::getline(in, line);) {
      ++n;
      std::size_t p = line.find_first_not_of(" \t");
      if (p == std::string::npos || line[p] != '#') continue;
      p = line.find_first_not_of(" \t", p + 1);
      if (p == std::string::npos || line.compare(p, 7, "include") != 0) continue;
      p = line.find_first_of("\"<", p + 7);
      if (p == std::string::npos) continue;
      const std::size_t end = line.find(line[p] == '"' ? '"' : '>', p + 1);
      const std::string name = line.substr(p + 1, end == std::string::npos ? end : end - p - 1);
      const std::string where = rel + ":" + std::to_string(n) + ": ";
      if (line[p] == '"') {
        const std::string folder = name.substr(0, name.find('/'));
        if (name.find('/') != std::string::npos && top.count(folder) && !rule.folders.count(folder))
          out.push_back(where + "\"" + name + "\": " + folder + "/ is not allowed");
        continue;
      }
      for (const auto& [group, prefixes] : rules.groups)
        for (const std::string& prefix : prefixes)
          if (name.starts_with(prefix) && !rule.groups.count(group))
            out.push_back(where + "<" + name + ">: " + group + " is not allowed");
    }
  }
  return out;
}

inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace testbed::architecture
