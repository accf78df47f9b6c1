#include "dance/batch.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <future>
#include <memory>
#include <mutex>
#include <new>
#include <set>
#include <thread>
#include <unistd.h>

#include "common/error.h"
#include "nets/model.h"
#include "nets/weight_file.h"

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

// Songs finished by the workers, handed to the thread that prints them in order.
struct Results {
  std::mutex mutex;
  std::condition_variable ready;
  std::vector<char> done;
  std::vector<std::string> failure;
  std::vector<std::vector<std::string>> warnings;  // the choreography's, printed with its song
};

}  // namespace

int batch_songs_at_once(int requested, int threads, size_t songs) {
  const int cap = static_cast<int>(std::min<size_t>(std::max(1, threads), std::max<size_t>(1, songs)));
  return requested <= 0 ? cap : std::min(requested, cap);
}

BatchSummary run_batch(const PipelineOptions& options, const std::vector<std::string>& audio, std::FILE* log,
                       const BatchOptions& batch) {
  if (audio.empty()) throw Error(Status::bad_argument, "no audio files given");
  if (batch.songs_at_once < 0) throw Error(Status::bad_argument, "--songs-at-once must be >= 0");
  if (options.threads < 1) throw Error(Status::bad_argument, "--threads must be >= 1");
  // Two inputs with one stem would overwrite each other's outputs: refuse before any work.
  std::set<std::string> stems;
  for (const std::string& a : audio)
    if (!stems.insert(song_name(a)).second)
      throw Error(Status::bad_argument, a + ": another input has the same name '" + song_name(a) +
                                            "', and outputs are named <song>.json; rename one of them");
  const int workers = batch_songs_at_once(batch.songs_at_once, options.threads, audio.size());
  PipelineOptions per_song = options;
  per_song.threads = std::max(1, options.threads / workers);
  Profile* profile = batch.profile;

  // The model loads (reads, packs, the library's BVH files) while the first songs are analysed:
  // the analysis needs only the file's front-end settings. A load failure is thrown once every
  // worker has stopped, before any progress line, as when nothing could run.
  // The checksum (reading all of the file) is verified on the loader thread too, before
  // packing: the songs' analysis starts as soon as the metadata is parsed.
  Profile::Scope open_stage(profile, "model load");
  std::shared_ptr<const WeightFile> file = WeightFile::open_unverified(per_song.model_path);
  open_stage.stop();
  AnalysisConfig analysis = frontend_analysis_config(file->config().frontend, per_song.threads);
  analysis.beat_tracker = per_song.beat_tracker;  // as Pipeline::analysis_config: the same beats as run_song
  std::promise<void> loaded_promise;
  std::shared_future<void> loaded = loaded_promise.get_future().share();
  std::unique_ptr<const Pipeline> pipeline;
  std::thread loader([&] {
    try {
      Profile::Scope load_stage(profile, "model load");
      file->verify();
      pipeline = std::make_unique<const Pipeline>(per_song, file);
      loaded_promise.set_value();
    } catch (...) {
      loaded_promise.set_exception(std::current_exception());
    }
  });

  const bool several = audio.size() > 1;
  Results r;
  r.done.assign(audio.size(), 0);
  r.failure.resize(audio.size());
  r.warnings.resize(audio.size());
  std::atomic<size_t> next{0};
  std::vector<std::thread> pool;
  auto join_all = [&] {
    if (loader.joinable()) loader.join();
    for (std::thread& t : pool) t.join();
  };
  auto worker = [&] {
    Workspace ws;  // kept across this worker's songs: faulted in once
    for (size_t i; (i = next.fetch_add(1)) < audio.size();) {
      std::string failure;
      std::vector<std::string> warnings;
      try {
        const AnalysisResult a = analyze_file(audio[i], analysis);
        add_analysis_stages(profile, a);
        loaded.wait();
        if (!pipeline) return;  // the load failed: the caller throws its error
        warnings = pipeline->finish_song(audio[i], a, several, &ws, profile).choreography.warnings;
      } catch (const Error& e) {
        failure = e.what();
      } catch (const std::bad_alloc&) {
        failure = audio[i] + ": out of memory";
      } catch (const std::exception& e) {
        failure = audio[i] + ": internal error: " + e.what();
      }
      std::lock_guard<std::mutex> lock(r.mutex);
      r.failure[i] = std::move(failure);
      r.warnings[i] = std::move(warnings);
      r.done[i] = 1;
      r.ready.notify_all();
    }
  };
  try {
    for (int w = 0; w < workers; ++w) pool.emplace_back(worker);
    loaded.get();
  } catch (...) {
    next = audio.size();  // no new songs; the ones in flight stop at the wait
    join_all();
    throw;
  }

  // This thread prints each song's progress line before waiting for it, in list order, so the
  // log reads as a one-after-another run's does whatever order the songs finish in.
  const bool tty = isatty(fileno(log));
  const int total = static_cast<int>(audio.size());
  BatchSummary s;
  const auto t0 = std::chrono::steady_clock::now();
  auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
  for (size_t i = 0; i < audio.size(); ++i) {
    progress(log, tty, static_cast<int>(i), total, song_name(audio[i]), elapsed());
    std::unique_lock<std::mutex> lock(r.mutex);
    r.ready.wait(lock, [&] { return r.done[i] != 0; });
    const std::string failure = std::move(r.failure[i]);
    const std::vector<std::string> warnings = std::move(r.warnings[i]);
    lock.unlock();
    for (const std::string& w : warnings) std::fprintf(log, "%sm2d-infer: warning: %s\n", tty ? "\r\033[K" : "", w.c_str());
    if (failure.empty()) {
      ++s.ok;
    } else {
      ++s.failed;
      std::fprintf(log, "%sm2d-infer: %s\n", tty ? "\r\033[K" : "", failure.c_str());
    }
  }
  join_all();
  if (batch.keep_loaded) *batch.keep_loaded = std::shared_ptr<const Pipeline>(std::move(pipeline));
  progress(log, tty, total, total, std::to_string(s.ok) + " written, " + std::to_string(s.failed) + " failed", elapsed());
  if (tty) std::fprintf(log, "\n");
  return s;
}

}  // namespace m2d
