// What the metadata implies: the tensor list of docs/tensor_names.md, parameter counts, the
// range checks of every setting, and the metadata entries a writer stores.
#include <cmath>
#include <sstream>

#include "common/error.h"
#include "nets/weight_file.h"
#include "nets/weight_file_format.h"

namespace m2d {
namespace {

struct Names {
  std::vector<TensorSpec> out;
  void add(const std::string& name, std::vector<int64_t> shape) { out.push_back({name, std::move(shape)}); }
  void bn(const std::string& p, int64_t c) {
    for (const char* s : {".weight", ".bias", ".running_mean", ".running_var"}) add(p + s, {c});
  }
};

bool is_running_stat(const std::string& name) {
  auto ends = [&](const std::string& suffix) {
    return name.size() >= suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
  };
  return ends(".running_mean") || ends(".running_var");
}

void seq_decoder(Names& n, const std::string& p, int64_t e) {
  int64_t c_in = e;
  for (int j = 0; j < 5; ++j) {
    const int64_t c_out = e >> j;
    n.add(p + "deconvs." + std::to_string(j) + ".weight", {c_in, c_out, 2});
    n.add(p + "deconvs." + std::to_string(j) + ".bias", {c_out});
    c_in = c_out;
  }
  n.add(p + "out.weight", {1, c_in, 1});
  n.add(p + "out.bias", {1});
}

}  // namespace

std::vector<TensorSpec> expected_tensors(const ModelConfig& config) {
  const ArchConfig& a = config.arch;
  const int64_t b = a.base_width, e = a.expansion, E = a.embed_dim, H = a.predictor_hidden, S = a.se_width;
  Names n;
  n.add("encoder.conv1.weight", {b, 1, 7, 7});
  n.bn("encoder.bn1", b);
  int64_t c_in = b;
  for (int s = 0; s < 4; ++s) {
    const int64_t p = b << s;
    for (int i = 0; i < a.blocks[s]; ++i) {
      const std::string q = "encoder.stages." + std::to_string(s) + "." + std::to_string(i) + ".";
      n.add(q + "conv1.weight", {p, c_in, 1, 1});
      n.bn(q + "bn1", p);
      n.add(q + "conv2.weight", {p, p, 3, 3});
      n.bn(q + "bn2", p);
      n.add(q + "conv3.weight", {p * e, p, 1, 1});
      n.bn(q + "bn3", p * e);
      if (i == 0) {
        n.add(q + "downsample.0.weight", {p * e, c_in, 1, 1});
        n.bn(q + "downsample.1", p * e);
      }
      c_in = p * e;
    }
  }
  n.add("encoder.conv6.weight", {E, int64_t(a.trunk_out()), 1, 1});
  n.add("encoder.conv6.bias", {E});

  if (a.has_decoder_mel) {
    const int64_t chans[8] = {E, E, E / 2, E / 2, E / 4, E / 4, E / 8, 1};
    const int64_t kernel[8] = {4, 4, 4, 4, 3, 4, 3, 4};
    int64_t ci = E;
    for (int j = 0; j < 8; ++j) {
      n.add("decoder_mel.deconvs." + std::to_string(j) + ".weight", {ci, chans[j], kernel[j], kernel[j]});
      ci = chans[j];
    }
    n.add("decoder_mel.deconvs.7.bias", {1});
    for (int j = 0; j < 7; ++j) n.bn("decoder_mel.bns." + std::to_string(j), chans[j]);
  }
  if (a.has_decoder_melody) seq_decoder(n, "decoder_melody.", E);
  if (a.has_decoder_rhythm) seq_decoder(n, "decoder_rhythm.", E);

  n.add("predictor.input.weight", {E, E});
  n.add("predictor.input.bias", {E});
  for (int r = 0; r < a.resatt_blocks; ++r) {
    const std::string q = "predictor.blocks." + std::to_string(r) + ".";
    n.add(q + "fc1.weight", {H, E});
    n.add(q + "fc1.bias", {H});
    n.bn(q + "bn1", H);
    n.add(q + "fc2.weight", {E, H});
    n.add(q + "fc2.bias", {E});
    n.bn(q + "bn2", E);
    n.add(q + "se_down.weight", {S, E});
    n.add(q + "se_down.bias", {S});
    n.add(q + "se_up.weight", {E, S});
    n.add(q + "se_up.bias", {E});
  }
  n.add("predictor.output.weight", {int64_t(a.num_classes), E});
  n.add("predictor.output.bias", {int64_t(a.num_classes)});
  return n.out;
}

int64_t parameter_count(const ModelConfig& config, const std::string& network) {
  static const char* const kNetworks[] = {"encoder", "decoder_mel", "decoder_melody", "decoder_rhythm", "predictor"};
  bool known = false;
  for (const char* k : kNetworks) known |= network == k;
  if (!known) {
    throw Error(Status::bad_argument, "parameter_count: unknown network '" + network +
                                          "' (expected encoder, decoder_mel, decoder_melody, decoder_rhythm or predictor)");
  }
  const std::string prefix = network + ".";
  int64_t total = 0;
  for (const TensorSpec& t : expected_tensors(config)) {
    if (t.name.compare(0, prefix.size(), prefix) != 0 || is_running_stat(t.name)) continue;
    int64_t numel = 1;
    for (int64_t d : t.shape) numel *= d;
    total += numel;
  }
  return total;
}

namespace m2dw {
namespace {

struct Checker {
  const std::string& where;
  Status status;
  [[noreturn]] void fail(const std::string& key, const std::string& value, const std::string& rule) const {
    throw Error(status, where + ": " + key + " = " + value + " " + rule);
  }
  void range(const char* key, int64_t v, int64_t lo, int64_t hi) const {
    if (v < lo || v > hi) fail(key, std::to_string(v), "is not within [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  void finite(const char* key, double v) const {
    if (!std::isfinite(v)) fail(key, std::to_string(v), "is not a finite number");
  }
  void one_of(const char* key, const std::string& v, std::initializer_list<const char*> allowed) const {
    std::string list;
    for (const char* a : allowed) {
      if (v == a) return;
      list += std::string(list.empty() ? "" : " | ") + "\"" + a + "\"";
    }
    fail(key, quoted(v), "is not one of " + list);
  }
};

}  // namespace

void validate_config(const ModelConfig& c, const std::string& where, Status status) {
  const Checker ck{where, status};
  const ArchConfig& a = c.arch;
  ck.range("m2d.arch.base_width", a.base_width, 1, 4096);
  for (int s = 0; s < 4; ++s) {
    if (a.blocks[s] < 1 || a.blocks[s] > 64) {
      ck.fail("m2d.arch.blocks", "[" + std::to_string(a.blocks[0]) + ", " + std::to_string(a.blocks[1]) + ", " +
                                     std::to_string(a.blocks[2]) + ", " + std::to_string(a.blocks[3]) + "]",
              "has an entry outside [1, 64]");
    }
  }
  ck.range("m2d.arch.expansion", a.expansion, 1, 64);
  if (int64_t(a.base_width) * 8 * a.expansion > (int64_t(1) << 20)) {
    ck.fail("m2d.arch.base_width", std::to_string(a.base_width),
            "with m2d.arch.expansion = " + std::to_string(a.expansion) + " makes the trunk wider than 2^20 channels");
  }
  ck.range("m2d.arch.embed_dim", a.embed_dim, 1, 1 << 16);
  if ((a.has_decoder_melody || a.has_decoder_rhythm) && a.embed_dim % 16 != 0) {
    ck.fail("m2d.arch.embed_dim", std::to_string(a.embed_dim), "is not a multiple of 16 (D2/D3 halve it four times)");
  }
  if (a.has_decoder_mel && a.embed_dim % 8 != 0) {
    ck.fail("m2d.arch.embed_dim", std::to_string(a.embed_dim), "is not a multiple of 8 (D1 halves it three times)");
  }
  ck.range("m2d.arch.predictor_hidden", a.predictor_hidden, 1, 1 << 16);
  ck.range("m2d.arch.se_width", a.se_width, 1, 1 << 16);
  ck.range("m2d.arch.resatt_blocks", a.resatt_blocks, 0, 64);
  ck.range("m2d.arch.num_classes", a.num_classes, 1, 1 << 20);
  if (a.input_frames != 128 || a.input_bands != 128) {
    throw Error(status == Status::bad_file ? Status::unsupported : status,
                where + ": m2d.arch.input_frames x m2d.arch.input_bands = " + std::to_string(a.input_frames) + " x " +
                    std::to_string(a.input_bands) + "; format version 1 supports only 128 x 128");
  }

  const FrontendConfig& f = c.frontend;
  ck.range("m2d.frontend.sample_rate", f.sample_rate, 1, 768000);
  ck.range("m2d.frontend.n_fft", f.n_fft, 2, 1 << 16);
  ck.range("m2d.frontend.hop_length", f.hop_length, 1, 1 << 16);
  ck.range("m2d.frontend.n_mels", f.n_mels, 1, f.n_fft / 2);
  if (f.n_mels != a.input_bands) {
    ck.fail("m2d.frontend.n_mels", std::to_string(f.n_mels),
            "differs from m2d.arch.input_bands = " + std::to_string(a.input_bands) + " (the encoder's width is the mel band)");
  }
  ck.finite("m2d.frontend.fmin", f.fmin);
  ck.finite("m2d.frontend.fmax", f.fmax);
  const double nyquist = f.sample_rate / 2.0;
  if (f.fmin < 0 || f.fmin >= nyquist) ck.fail("m2d.frontend.fmin", std::to_string(f.fmin), "is not within [0, sample_rate/2)");
  if (f.fmax != 0 && (f.fmax <= f.fmin || f.fmax > nyquist)) {
    ck.fail("m2d.frontend.fmax", std::to_string(f.fmax), "is neither 0 (= sample_rate/2) nor within (fmin, sample_rate/2]");
  }
  ck.finite("m2d.frontend.power", f.power);
  if (f.power <= 0) ck.fail("m2d.frontend.power", std::to_string(f.power), "is not > 0");
  ck.one_of("m2d.frontend.mel_scale", f.mel_scale, {"slaney", "htk"});
  ck.one_of("m2d.frontend.mel_norm", f.mel_norm, {"slaney", "none"});
  ck.finite("m2d.frontend.amin", f.amin);
  if (f.amin <= 0) ck.fail("m2d.frontend.amin", std::to_string(f.amin), "is not > 0");
  ck.finite("m2d.frontend.top_db", f.top_db);
  ck.one_of("m2d.frontend.db_ref", f.db_ref, {"max", "one"});

  const InputConfig& in = c.input;
  ck.finite("m2d.input.norm_offset", in.norm_offset);
  ck.finite("m2d.input.norm_scale", in.norm_scale);
  if (in.norm_scale == 0) ck.fail("m2d.input.norm_scale", "0", "would divide by zero");
  ck.one_of("m2d.input.time_resize", in.time_resize, {"linear_half_pixel"});

  const size_t k = size_t(a.num_classes);
  auto count = [&](const char* key, size_t n) {
    if (n != 0 && n != k) {
      ck.fail(key, "(" + std::to_string(n) + " entries)", "should have m2d.arch.num_classes = " + std::to_string(k) + " entries");
    }
  };
  count("m2d.model.dance_ids", c.dance_ids.size());
  count("m2d.model.dance_names", c.dance_names.size());
  count("m2d.model.dance_beats", c.dance_beats.size());
  for (size_t i = 0; i < c.dance_beats.size(); ++i) {
    if (c.dance_beats[i] < 1 || c.dance_beats[i] > 4096) {
      ck.fail("m2d.model.dance_beats", "(entry " + std::to_string(i) + ": " + std::to_string(c.dance_beats[i]) + ")",
              "is not within [1, 4096] beats");
    }
  }
}

void validate_transition(const float* m, int64_t k, const std::string& where, Status status) {
  for (int64_t i = 0; i < k; ++i) {
    double sum = 0;
    for (int64_t j = 0; j < k; ++j) {
      const float v = m[i * k + j];
      if (!std::isfinite(v) || v < 0) {
        std::ostringstream os;
        os << where << ": tensor 'transition': M[" << i << "][" << j << "] = " << v
           << " is not a finite probability >= 0";
        throw Error(status, os.str());
      }
      sum += v;
    }
    if (std::fabs(sum - 1.0) > 1e-3) {
      std::ostringstream os;
      os << where << ": tensor 'transition': row " << i << " sums to " << sum
         << ", expected 1 within 1e-3 (M must be row-stochastic; re-normalise its rows)";
      throw Error(status, os.str());
    }
  }
}

}  // namespace m2dw

std::vector<MetaEntry> config_metadata(const ModelConfig& c) {
  std::vector<MetaEntry> out;
  auto i64 = [&](const char* key, int64_t v) {
    MetaEntry e{key, {}};
    e.value.type = MetaType::i64;
    e.value.ints = {v};
    out.push_back(std::move(e));
  };
  auto f64 = [&](const char* key, double v) {
    MetaEntry e{key, {}};
    e.value.type = MetaType::f64;
    e.value.floats = {v};
    out.push_back(std::move(e));
  };
  auto boolean = [&](const char* key, bool v) {
    MetaEntry e{key, {}};
    e.value.type = MetaType::boolean;
    e.value.ints = {v ? 1 : 0};
    out.push_back(std::move(e));
  };
  auto str = [&](const char* key, const std::string& v) {
    MetaEntry e{key, {}};
    e.value.type = MetaType::string;
    e.value.strings = {v};
    out.push_back(std::move(e));
  };
  const ArchConfig& a = c.arch;
  i64("m2d.arch.base_width", a.base_width);
  {
    MetaEntry e{"m2d.arch.blocks", {}};
    e.value.type = MetaType::array;
    e.value.elem_type = MetaType::i64;
    e.value.ints.assign(a.blocks.begin(), a.blocks.end());
    out.push_back(std::move(e));
  }
  i64("m2d.arch.expansion", a.expansion);
  i64("m2d.arch.embed_dim", a.embed_dim);
  i64("m2d.arch.predictor_hidden", a.predictor_hidden);
  i64("m2d.arch.se_width", a.se_width);
  i64("m2d.arch.resatt_blocks", a.resatt_blocks);
  boolean("m2d.arch.resatt_shortcut", a.resatt_shortcut);
  i64("m2d.arch.num_classes", a.num_classes);
  i64("m2d.arch.decoders", (a.has_decoder_mel ? 1 : 0) | (a.has_decoder_melody ? 2 : 0) | (a.has_decoder_rhythm ? 4 : 0));
  i64("m2d.arch.input_frames", a.input_frames);
  i64("m2d.arch.input_bands", a.input_bands);
  const FrontendConfig& f = c.frontend;
  i64("m2d.frontend.sample_rate", f.sample_rate);
  i64("m2d.frontend.n_fft", f.n_fft);
  i64("m2d.frontend.hop_length", f.hop_length);
  i64("m2d.frontend.n_mels", f.n_mels);
  f64("m2d.frontend.fmin", f.fmin);
  f64("m2d.frontend.fmax", f.fmax);
  f64("m2d.frontend.power", f.power);
  boolean("m2d.frontend.center", f.center);
  str("m2d.frontend.mel_scale", f.mel_scale);
  str("m2d.frontend.mel_norm", f.mel_norm);
  f64("m2d.frontend.amin", f.amin);
  f64("m2d.frontend.top_db", f.top_db);
  str("m2d.frontend.db_ref", f.db_ref);
  f64("m2d.input.norm_offset", c.input.norm_offset);
  f64("m2d.input.norm_scale", c.input.norm_scale);
  str("m2d.input.time_resize", c.input.time_resize);
  str("m2d.model.id", c.model_id);
  auto strings = [&](const char* key, const std::vector<std::string>& v) {
    if (v.empty()) return;
    MetaEntry e{key, {}};
    e.value.type = MetaType::array;
    e.value.elem_type = MetaType::string;
    e.value.strings = v;
    out.push_back(std::move(e));
  };
  strings("m2d.model.dance_ids", c.dance_ids);
  strings("m2d.model.dance_names", c.dance_names);
  if (!c.dance_beats.empty()) {
    MetaEntry e{"m2d.model.dance_beats", {}};
    e.value.type = MetaType::array;
    e.value.elem_type = MetaType::i64;
    e.value.ints.assign(c.dance_beats.begin(), c.dance_beats.end());
    out.push_back(std::move(e));
  }
  return out;
}

}  // namespace m2d
