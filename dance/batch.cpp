#include "dance/batch.h"

#include <chrono>
#include <new>
#include <set>
#include <unistd.h>

#include "common/error.h"

namespace m2d {
namespace {

void progress(std::FILE* log, bool tty, int done, int total, const std::string& what, double seconds) {
  constexpr int kWidth = 24;
  const int filled = total ? done * kWidth / total : kWidth;
  std::string bar(filled, '#');
  bar += std::string(kWidth - filled, '.');
  std::fprintf(log, "%s[%s] %d/%d %s (%.1f s)%s", tty ? "\r\033[K" : "", bar.c_str(), done, total, what.c_str(), seconds,
               tty ? "" : "\n");
  std::fflush(log);
}

}  // namespace

BatchSummary run_batch(const PipelineOptions& options, const std::vector<std::string>& audio, std::FILE* log) {
  if (audio.empty()) throw Error(Status::bad_argument, "no audio files given");
  // Two inputs with one stem would overwrite each other's outputs: refuse before any work.
  std::set<std::string> stems;
  for (const std::string& a : audio)
    if (!stems.insert(song_name(a)).second)
      throw Error(Status::bad_argument, a + ": another input has the same name '" + song_name(a) +
                                            "', and outputs are named <song>.json; rename one of them");
  const Pipeline pipeline(options);
  const bool tty = isatty(fileno(log));
  const bool several = audio.size() > 1;
  BatchSummary s;
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  for (size_t i = 0; i < audio.size(); ++i) {
    progress(log, tty, static_cast<int>(i), static_cast<int>(audio.size()), song_name(audio[i]), elapsed());
    std::string failure;
    try {
      const SongResult r = pipeline.run_song(audio[i], several);
      for (const std::string& w : r.choreography.warnings)
        std::fprintf(log, "%sm2d-infer: warning: %s\n", tty ? "\r\033[K" : "", w.c_str());
      ++s.ok;
    } catch (const Error& e) {
      failure = e.what();
    } catch (const std::bad_alloc&) {
      failure = audio[i] + ": out of memory";
    } catch (const std::exception& e) {
      failure = audio[i] + ": internal error: " + e.what();
    }
    if (!failure.empty()) {
      ++s.failed;
      std::fprintf(log, "%sm2d-infer: %s\n", tty ? "\r\033[K" : "", failure.c_str());
    }
  }
  progress(log, tty, static_cast<int>(audio.size()), static_cast<int>(audio.size()),
           std::to_string(s.ok) + " written, " + std::to_string(s.failed) + " failed", elapsed());
  if (tty) std::fprintf(log, "\n");
  return s;
}

}  // namespace m2d
