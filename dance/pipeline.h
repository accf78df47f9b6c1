// The main job of m2d-infer: audio files to choreographies. Per song: analysis (audio/: decode,
// mel, beats; melody rests and long tones), structure and music phrases (phrase/), phrase
// tensors, the model's probabilities (nets/), sequence decoding with M, the choreography JSON,
// and on request the assembled motion (BVH, joints NPY, 2D NPY), the SVG timeline and the HTML
// viewer. A Pipeline holds the model, library and M (immutable); run_song() may be called from
// several threads at once.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "audio/analysis.h"
#include "common/profile.h"
#include "dance/choreography.h"
#include "dance/decode.h"
#include "dance/library.h"
#include "dance/motion.h"
#include "nets/exec.h"

namespace m2d {

class Model;
class WeightFile;
class Workspace;
struct SongPhrases;

struct PipelineOptions {
  std::string model_path;       // .m2dw
  std::string library_dir;      // dance library folder
  std::string transition_path;  // optional .npy [K,K]; else the model's "transition", else uniform
  std::string out_dir = ".";
  int threads = 1;              // OpenMP threads inside one song, >= 1
  // E and P's arithmetic (docs/precision.md); a CPU without bf16 runs fp32 (Pipeline::model().precision()).
  Precision precision = Precision::fp32;
  DecodeOptions decode;
  bool write_motion = false;    // <song>.bvh, <song>.joints.npy, <song>.2d.npy
  std::string plot_path;        // SVG; "" = none. With several songs "{song}" is replaced, or "-<song>" inserted before the extension
  std::string html_path;        // HTML viewer; same naming rule
  bool embed_audio = true;      // the viewer carries the song (base64) or references it
  AssemblyOptions assembly;
  BeatTracker beat_tracker = BeatTracker::m2d;  // librosa: the beats and phrases of earlier versions, byte for byte
};

// What one choreography call may vary per caller (a C API context, a server worker): the
// Pipeline's own options are the defaults m2d-infer uses.
struct ChoreographRequest {
  int threads = 1;     // OpenMP threads inside this song, >= 1
  int max_batch = 8;   // phrases through the graph at once (the workspace is sized for it)
  DecodeOptions decode;
  Profile* profile = nullptr;  // may be null; receives melody, structure, phrase tensors, graph, decoding
};

struct SongResult {
  Choreography choreography;
  std::vector<std::string> written;  // every file written for this song
};

class Pipeline {
 public:
  // Opens the model and the library, checks K and the dance ids, reads M. Throws Error.
  explicit Pipeline(const PipelineOptions& options);
  // Same with the model file already open (options.model_path names it in messages).
  Pipeline(const PipelineOptions& options, std::shared_ptr<const WeightFile> file);
  ~Pipeline();
  // One song, every output written atomically. `several` tells the naming rule of plot/html
  // paths that there is more than one song. Throws Error naming the song on any failure.
  // `ws` (may be null: a fresh one) is the graph's scratch, kept by a caller that runs many songs
  // so that its pages are faulted in once; `profile` (may be null) receives every stage.
  SongResult run_song(const std::string& audio_path, bool several, Workspace* ws = nullptr,
                      Profile* profile = nullptr) const;
  // run_song after its analysis: `a` is analyze_file(audio_path, analysis_config(threads)),
  // which a caller may compute before the Pipeline exists (frontend_analysis_config of the
  // file's config), e.g. while the model loads.
  SongResult finish_song(const std::string& audio_path, const AnalysisResult& a, bool several, Workspace* ws = nullptr,
                         Profile* profile = nullptr) const;
  // The choreography of an analysed song (analysis_config() gives the front end the model
  // wants); writes nothing. `source` names the song in messages and in the result. Safe to call
  // from several threads at once, each with its own Workspace. Throws Error.
  Choreography choreograph(const AnalysisResult& a, const std::string& source, const ChoreographRequest& request,
                           Workspace& ws) const;
  AnalysisConfig analysis_config(int threads) const;  // with PipelineOptions::beat_tracker
  AnalysisConfig analysis_config(int threads, BeatTracker tracker) const;
  // Bytes of workspace choreograph() needs for max_batch phrases at once.
  size_t workspace_bytes(int max_batch) const;
  int num_classes() const { return config_.arch.num_classes; }
  const Model& model() const { return *model_; }
  const DanceLibrary& library() const { return library_; }
  const std::vector<float>& transition() const { return transition_; }
  // What the choreographies name the model and the library by (id, base file name, checksum).
  const ArtifactRef& model_ref() const { return model_ref_; }
  const ArtifactRef& library_ref() const { return library_ref_; }

 private:
  Choreography choreograph(const AnalysisResult& a, const std::string& source, const ChoreographRequest& request,
                           Workspace& ws, SongPhrases& phrases) const;

  PipelineOptions options_;
  std::shared_ptr<const Model> model_;
  ModelConfig config_;
  DanceLibrary library_;
  std::vector<float> transition_;
  ArtifactRef model_ref_, library_ref_;
};

// "<dir>/a.svg" for one song; for several "{song}" is replaced, or the song goes before the
// extension ("a-<song>.svg").
std::string per_song_path(const std::string& pattern, const std::string& song, bool several);
std::string song_name(const std::string& audio_path);  // the file's stem

// The folder holding the bundled demo.m2dw and demo_library/, looked for from `start` (the folder
// of an executable or of the Python module) and its parents, four levels up: an installed tree
// (<prefix>/bin, <prefix>/lib/python3/dist-packages -> <prefix>/share/m2d/models) or the source
// tree (<repo>/<build>/bin, <repo>/<build>/python -> <repo>/models). Empty when there is none.
std::filesystem::path find_bundled_models(const std::filesystem::path& start);

// The front-end settings a model was trained with (its file's m2d.frontend.*), as an analysis
// config with `threads` threads and the samples kept (melody needs them).
AnalysisConfig frontend_analysis_config(const FrontendConfig& frontend, int threads);

// Phrase timing for assembly, end capped at one beat period after the last beat, so a long
// silent tail doesn't slow the last beat down to a crawl.
// A phrase that begins before its first downbeat (a pickup) starts its dance on that downbeat
// (PhraseChoice::pickup: the pickup beats dance the dance's last beats leading into it).
std::vector<PhraseChoice> phrase_choices_capped(const Choreography& c);

}  // namespace m2d
