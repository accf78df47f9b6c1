// m2d-analyze AUDIO --json OUT.json [--mel OUT.npy] [--mel-db OUT.npy] [--onset OUT.npy] [--beat-activation OUT.npy]
//             [--phrase-tensors OUT.npy] [phrase options]
// The librosa-compatible front end on one file (audio/analysis.h); the settings are options with
// SPEC §3's defaults. Outputs are written atomically.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "audio/analysis.h"
#include "audio/beat_net.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/npy.h"
#include "common/profile.h"
#include "phrase/song.h"
#include "tools/tool_main.h"

namespace {

struct Options {
  std::string audio, json, mel, mel_db, onset, beat_activation, tempo_candidates, resampler = "kaiser_best", beats = "m2d";
  m2d::AnalysisConfig config;
  std::string phrase_tensors, cap_rule = "cap_beat";
  m2d::SongConfig song;
  bool profile = false;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("audio", o.audio, "audio file (WAV, FLAC, Ogg Vorbis/Opus, MP3: what libsndfile reads)")->required();
  app.add_option("--json", o.json, "write sample_rate, duration, tempo, beats (s) here")->required();
  app.add_option("--mel", o.mel, "write the mel power spectrogram [n_mels, frames] float32 .npy");
  app.add_option("--mel-db", o.mel_db, "write power_to_db(mel, ref=max) [n_mels, frames] float32 .npy");
  app.add_option("--onset", o.onset, "write the onset envelope [frames] float32 .npy");
  app.add_option("--beat-activation", o.beat_activation,
                 "write the beat network's beat and downbeat activations [2, frames] float32 .npy (128 mel bands)");
  app.add_option("--tempo-candidates", o.tempo_candidates,
                 "write the tempi the m2d tracker weighed, with their features and scores, as JSON");
  app.add_option("--sr", o.config.sample_rate, "analysis sample rate, Hz")->capture_default_str();
  app.add_option("--resampler", o.resampler, "kaiser_best (librosa/resampy parity) or soxr (faster)")->capture_default_str();
  app.add_option("--n-fft", o.config.mel.n_fft, "FFT size, samples")->capture_default_str();
  app.add_option("--hop-length", o.config.mel.hop_length, "hop, samples")->capture_default_str();
  app.add_option("--n-mels", o.config.mel.n_mels, "mel bands")->capture_default_str();
  app.add_option("--fmin", o.config.mel.fmin, "lowest mel frequency, Hz")->capture_default_str();
  app.add_option("--fmax", o.config.mel.fmax, "highest mel frequency, Hz (0: sr/2)")->capture_default_str();
  app.add_option("--power", o.config.mel.power, "spectrogram exponent (2: power)")->capture_default_str();
  app.add_option("--top-db", o.config.db.top_db, "power_to_db floor below the max, dB")->capture_default_str();
  app.add_option("--beats", o.beats, "beat tracker: m2d (with downbeats and meter) or librosa (librosa 0.9.2 parity)")
      ->capture_default_str();
  app.add_option("--start-bpm", o.config.beat.tempo.start_bpm, "tempo prior centre, BPM")->capture_default_str();
  app.add_option("--tightness", o.config.beat.tightness, "beat tracker tightness")->capture_default_str();
  app.add_option("--bpm", o.config.beat.bpm, "use this tempo instead of estimating it (0: estimate)")->capture_default_str();
  app.add_flag("!--no-trim", o.config.beat.trim, "keep weak leading/trailing beats");
  app.add_option("--threads", o.config.threads, "threads")->capture_default_str();
  app.add_flag("--profile", o.profile, "print each stage's wall and CPU time on stderr (also M2D_PROFILE=1)");
  // Melody, structure and phrases (phrase/song.h); every number of SPEC §3-§4 is an option.
  app.add_option("--phrase-tensors", o.phrase_tensors, "write the encoder inputs of all phrases [N,1,128,128] float32 .npy");
  app.add_option("--segment-types", o.song.segment.n_types, "structure: segment types k (0: automatic, eigengap)")->capture_default_str();
  app.add_option("--min-beats", o.song.phrase.min_beats, "phrase: at least this many beats")->capture_default_str();
  app.add_option("--max-beats", o.song.phrase.max_beats, "phrase: cap, beats")->capture_default_str();
  app.add_option("--cap-beat", o.song.phrase.cap_beat, "phrase: a capped phrase ends on this beat")->capture_default_str();
  app.add_option("--cap-rule", o.cap_rule, "phrase: cap_beat or strongest_onset")->capture_default_str();
  app.add_option("--rest-min", o.song.rest_min_seconds, "melody: shortest rest, s")->capture_default_str();
  app.add_option("--long-tone-cents", o.song.long_tone_cents, "melody: a long tone stays within +- this")->capture_default_str();
  app.add_option("--melody-hop", o.song.melody.hop_length, "melody: hop, samples")->capture_default_str();
  app.add_option("--norm-offset", o.song.tensor.norm_offset, "phrase tensor: x = (dB - offset) / scale")->capture_default_str();
  app.add_option("--norm-scale", o.song.tensor.norm_scale, "phrase tensor: x = (dB - offset) / scale")->capture_default_str();
}

void run(Options& o) {
  o.config.resampler = m2d::parse_resampler(o.resampler);
  o.config.beat_tracker = m2d::parse_beat_tracker(o.beats);
  o.song.phrase.cap_rule = m2d::parse_cap_rule(o.cap_rule);
  const double t0 = m2d::wall_seconds();
  m2d::Profile profile_data;
  m2d::Profile* profile = o.profile || m2d::profile_requested_by_env() ? &profile_data : nullptr;
  const m2d::SongAnalysis sa = m2d::analyze_song_file(o.audio, o.config, o.song, profile);
  const m2d::AnalysisResult& r = sa.analysis;
  for (const std::string& w : r.native.warnings) std::fprintf(stderr, "m2d-analyze: warning: %s\n", w.c_str());
  m2d::Profile::Scope tensor_stage(profile, "phrase tensors");
  if (!o.phrase_tensors.empty()) {
    const std::vector<float> x = m2d::song_phrase_tensors(r, sa.song, o.song.tensor);
    m2d::npy_write_f32(o.phrase_tensors, x.data(),
                       {static_cast<int64_t>(sa.song.phrases.size()), 1, o.song.tensor.frames, r.mel_db.rows});
  }
  tensor_stage.stop();
  m2d::Profile::Scope outputs_stage(profile, "outputs");
  if (!o.mel.empty()) m2d::npy_write_f32(o.mel, r.mel.data.data(), {r.mel.rows, r.mel.cols});
  if (!o.mel_db.empty()) m2d::npy_write_f32(o.mel_db, r.mel_db.data.data(), {r.mel_db.rows, r.mel_db.cols});
  if (!o.onset.empty()) m2d::npy_write_f32(o.onset, r.onset.data(), {static_cast<int64_t>(r.onset.size())});
  if (!o.beat_activation.empty()) {
    const m2d::BeatActivation a = r.activation.beat.empty() ? m2d::beat_activation(r.mel, o.config.threads) : r.activation;
    std::vector<float> both = a.beat;
    both.insert(both.end(), a.downbeat.begin(), a.downbeat.end());
    m2d::npy_write_f32(o.beat_activation, both.data(), {2, static_cast<int64_t>(a.beat.size())});
  }
  if (!o.tempo_candidates.empty()) {
    nlohmann::json cands = nlohmann::json::array();
    for (const m2d::TempoCandidate& k : r.tempo_candidates)
      cands.push_back({{"bpm", k.bpm}, {"features", m2d::tempo_features(k)}, {"score", k.score}, {"chosen", k.chosen}});
    m2d::write_file_atomic(o.tempo_candidates, cands.dump(1) + "\n");
  }
  m2d::write_file_atomic(o.json, sa.json.dump(2) + "\n");
  outputs_stage.stop();
  if (profile) std::fprintf(stderr, "m2d-analyze: profile of %s\n%s", o.audio.c_str(), profile->table(m2d::wall_seconds() - t0).c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"m2d-analyze: librosa-compatible audio front end (mel, onset, tempo, beats), melody, structure and music phrases"};
  Options o;
  add_options(app, o);
  m2d::tool::add_version_flag(app, "m2d-analyze", {m2d::kAnalysis, m2d::kNpy});
  return m2d::tool::run_main("m2d-analyze", app, argc, argv, [&] {
    run(o);
    return 0;
  });
}
