#include "dance/shard.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>

#include "common/error.h"
#include "dance/choreography.h"

namespace m2d {
namespace {

std::string trim(const std::string& s) {
  const char* ws = " \t\r\n";
  const size_t a = s.find_first_not_of(ws);
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(ws) - a + 1);
}

int parse_int(const std::string& text, const std::string& what) {
  size_t used = 0;
  long v = 0;
  try {
    v = std::stol(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || v < 0 || v > 1000000)
    throw Error(Status::bad_argument, "--shard: " + what + " '" + text + "' is not an integer in [0, 1000000]");
  return static_cast<int>(v);
}

}  // namespace

std::vector<std::string> read_manifest(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(Status::io_error, path + ": cannot open the manifest");
  const std::filesystem::path base = std::filesystem::path(path).parent_path();
  std::vector<std::string> songs;
  // Outputs are <song>.json in one folder, so two songs with one stem would overwrite each
  // other, even from different shards: refuse the manifest before any shard starts.
  std::map<std::string, int> stems;
  std::string line;
  for (int n = 1; std::getline(in, line); ++n) {
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    if (t.find('\0') != std::string::npos)
      throw Error(Status::bad_file, path + ":" + std::to_string(n) + ": a NUL byte in a path (is it a manifest?)");
    const std::filesystem::path p(t);
    const auto [at, fresh] = stems.emplace(p.stem().string(), n);
    if (!fresh)
      throw Error(Status::bad_file, path + ":" + std::to_string(n) + ": '" + t + "' has the same name as line " +
                                        std::to_string(at->second) + ", and outputs are named <song>.json");
    songs.push_back(p.is_absolute() ? t : (base / p).lexically_normal().string());
  }
  if (in.bad()) throw Error(Status::io_error, path + ": read error");
  if (songs.empty()) throw Error(Status::bad_file, path + ": the manifest lists no songs");
  return songs;
}

Shard parse_shard(const std::string& text) {
  const size_t slash = text.find('/');
  if (slash == std::string::npos) throw Error(Status::bad_argument, "--shard '" + text + "': expected I/N or env/N");
  Shard s;
  s.count = parse_int(text.substr(slash + 1), "N");
  if (s.count < 1) throw Error(Status::bad_argument, "--shard '" + text + "': N must be >= 1");
  const std::string i = text.substr(0, slash);
  if (i == "env") {
    const char* k8s = std::getenv("JOB_COMPLETION_INDEX");
    const char* slurm = std::getenv("SLURM_ARRAY_TASK_ID");
    const char* v = k8s && *k8s ? k8s : slurm && *slurm ? slurm : nullptr;
    if (!v) throw Error(Status::bad_argument, "--shard env/N: neither JOB_COMPLETION_INDEX nor SLURM_ARRAY_TASK_ID is set");
    s.index = parse_int(v, k8s && *k8s ? "JOB_COMPLETION_INDEX" : "SLURM_ARRAY_TASK_ID");
  } else {
    s.index = parse_int(i, "I");
  }
  if (s.index >= s.count)
    throw Error(Status::bad_argument, "--shard '" + text + "': index " + std::to_string(s.index) + " is not below N = " +
                                          std::to_string(s.count));
  return s;
}

std::vector<std::string> shard_songs(const std::vector<std::string>& songs, const Shard& shard) {
  std::vector<std::string> out;
  for (size_t i = static_cast<size_t>(shard.index); i < songs.size(); i += static_cast<size_t>(shard.count))
    out.push_back(songs[i]);
  return out;
}

bool choreography_done(const std::string& json_path) {
  namespace fs = std::filesystem;
  const fs::path p(json_path);
  std::error_code ec;
  const std::string prefix = p.filename().string() + ".tmp.";
  for (const fs::directory_entry& e : fs::directory_iterator(p.parent_path().empty() ? "." : p.parent_path(), ec))
    if (e.path().filename().string().rfind(prefix, 0) == 0) fs::remove(e.path(), ec);
  if (!fs::is_regular_file(p, ec)) return false;
  try {
    read_choreography(json_path);
    return true;
  } catch (const Error&) {
    return false;
  }
}

}  // namespace m2d
