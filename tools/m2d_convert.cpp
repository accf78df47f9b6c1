// m2d-convert: inspect, verify and rewrite .m2dw weight files (weights_format.md).
//   m2d-convert info FILE [--tensors]     metadata, tensors, sizes, parameters per network
//   m2d-convert verify FILE...            full validation plus a finiteness scan of every tensor
//   m2d-convert fp16 IN OUT [--dtype bf16] [--all]   weights (rank >= 2) to fp16/bf16
//   m2d-convert f32 IN OUT                every tensor back to fp32
//   m2d-convert strip-decoders IN OUT     a deploy file: E and P only
//   m2d-convert set-transition IN M.npy OUT   store (or with --remove, drop) the matrix M
//   m2d-convert compare A B               per-tensor max |a-b| and max |a-b|/max|a| (e.g. fp16 vs f32)
//   m2d-convert quantize IN OUT --calibration PHRASES.npy [--percentile P] [--percentile-only]
//                      [--min-cosine C] [--keep REGEX]
//                                         int8 layers from calibration phrases (docs/precision.md)
// Errors: "m2d-convert: <message>" on stderr, exit code m2d::exit_code(status).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <string>

#include "common/error.h"
#include "common/npy.h"
#include "nets/quantize.h"
#include "nets/weight_file.h"
#include "tools/tool_main.h"

namespace {

using m2d::DType;
using m2d::WeightFile;

std::string human_bytes(uint64_t b) {
  char buf[32];
  if (b >= (uint64_t(1) << 20)) {
    std::snprintf(buf, sizeof buf, "%.1f MiB", double(b) / (1 << 20));
  } else if (b >= 1024) {
    std::snprintf(buf, sizeof buf, "%.1f KiB", double(b) / 1024);
  } else {
    std::snprintf(buf, sizeof buf, "%llu B", static_cast<unsigned long long>(b));
  }
  return buf;
}

std::string with_commas(int64_t v) {
  std::string s = std::to_string(v);
  for (int i = int(s.size()) - 3; i > (s[0] == '-' ? 1 : 0); i -= 3) s.insert(size_t(i), ",");
  return s;
}

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + "]";
}

void info(const std::string& path, bool list_tensors) {
  auto f = WeightFile::open(path);
  char sum[24];
  std::snprintf(sum, sizeof sum, "%016llx", static_cast<unsigned long long>(f->checksum()));
  std::cout << path << ": m2d weight file, version " << f->version() << ", " << with_commas(int64_t(f->file_bytes()))
            << " bytes (" << human_bytes(f->file_bytes()) << "), XXH64 " << sum << "\n\nmetadata:\n";
  std::vector<m2d::MetaEntry> meta = m2d::config_metadata(f->config());
  for (const m2d::MetaEntry& e : meta) std::cout << "  " << e.key << " = " << e.value.to_string() << "\n";
  for (const m2d::MetaEntry& e : f->extra_metadata()) {
    std::cout << "  " << e.key << " = " << e.value.to_string() << "   (not read by this build)\n";
  }
  std::cout << "\nparameters (trainable; BN running statistics not counted):\n";
  int64_t total = 0;
  for (const char* net : {"encoder", "decoder_mel", "decoder_melody", "decoder_rhythm", "predictor"}) {
    const int64_t n = m2d::parameter_count(f->config(), net);
    if (n == 0) continue;
    total += n;
    std::printf("  %-15s %14s\n", net, with_commas(n).c_str());
  }
  std::printf("  %-15s %14s\n", "total", with_commas(total).c_str());
  std::map<std::string, std::pair<int, uint64_t>> by_dtype;
  for (const m2d::TensorInfo& t : f->tensors()) {
    auto& d = by_dtype[m2d::dtype_name(t.dtype)];
    ++d.first;
    d.second += t.bytes;
  }
  std::cout << "\ntensors: " << f->tensors().size() << (f->has_transition() ? " (with the transition matrix)" : "") << "\n";
  for (const auto& [name, d] : by_dtype) {
    std::printf("  %-5s %5d tensors %14s bytes (%s)\n", name.c_str(), d.first, with_commas(int64_t(d.second)).c_str(),
                human_bytes(d.second).c_str());
  }
  if (list_tensors) {
    std::cout << "\n";
    for (const m2d::TensorInfo& t : f->tensors()) {
      char off[24];
      std::snprintf(off, sizeof off, "0x%09llx", static_cast<unsigned long long>(t.offset));
      std::printf("  %-48s %-4s %-22s %12s  @%s\n", t.name.c_str(), m2d::dtype_name(t.dtype), shape_text(t.shape).c_str(),
                  with_commas(int64_t(t.bytes)).c_str(), off);
    }
  }
}

void verify(const std::string& path) {
  auto f = WeightFile::open(path);
  for (const m2d::TensorInfo& t : f->tensors()) {
    const std::vector<float> v = f->read_f32(t.name);
    for (size_t i = 0; i < v.size(); ++i) {
      if (!std::isfinite(v[i])) {
        throw m2d::Error(m2d::Status::bad_file, path + ": tensor '" + t.name + "' element " + std::to_string(i) + " is " +
                                                    std::to_string(v[i]) + ", expected a finite number");
      }
    }
  }
  std::cout << path << ": ok (" << f->tensors().size() << " tensors, " << with_commas(int64_t(f->file_bytes()))
            << " bytes, checksum, shapes and values checked)\n";
}

// L.weight_scale / L.input_quant -> L (weights_format.md, "int8 tensors"), "" for other names.
std::string int8_companion(const std::string& name) {
  for (const std::string suffix : {m2d::kWeightScaleSuffix, m2d::kInputQuantSuffix})
    if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
      return name.substr(0, name.size() - suffix.size());
  return "";
}

// An int8 layer's tensors: kept as they are by a rewrite that keeps the weight's dtype (true: done),
// else the weight is written dequantised and its scales dropped (companions: skipped here).
bool copy_int8(const WeightFile& f, const m2d::TensorInfo& t, m2d::WeightWriter& w, bool keep = true) {
  if (!int8_companion(t.name).empty()) return true;
  if (t.dtype != DType::i8 || !keep) return false;
  m2d::Int8Weight q;
  f.int8_weight(t.name, q);
  w.add_int8(t.name, t.shape, q.values, q.scale, q.input_scale, q.input_zero_point);
  return true;
}

// Rewrites `in` with tensors chosen and re-encoded by `dtype_of` (nullopt: drop the tensor).
template <class Choose>
void rewrite(const std::string& in, const std::string& out, m2d::ModelConfig config, Choose dtype_of) {
  auto f = WeightFile::open(in);
  m2d::WeightWriter w(config);
  for (const m2d::MetaEntry& e : f->extra_metadata()) w.add_metadata(e);
  for (const m2d::TensorInfo& t : f->tensors()) {
    int keep_as = dtype_of(t);
    if (keep_as < 0) continue;
    if (copy_int8(*f, t, w, keep_as == int(DType::i8))) continue;
    const std::vector<float> v = f->read_f32(t.name);
    w.add(t.name, t.shape, v.data(), keep_as == int(DType::i8) ? DType::f32 : DType(keep_as));
  }
  w.write(out);
  auto check = WeightFile::open(out);
  std::cout << out << ": " << check->tensors().size() << " tensors, " << with_commas(int64_t(check->file_bytes()))
            << " bytes (" << in << ": " << with_commas(int64_t(f->file_bytes())) << ")\n";
}

void compare(const std::string& a_path, const std::string& b_path) {
  auto a = WeightFile::open(a_path), b = WeightFile::open(b_path);
  double worst_rel = 0;
  std::string worst;
  size_t only_a = 0;
  std::printf("%-48s %-4s %-4s %12s %12s\n", "tensor", "a", "b", "max|a-b|", "rel");
  for (const m2d::TensorInfo& t : a->tensors()) {
    const m2d::TensorInfo* u = b->find(t.name);
    if (!u || u->shape != t.shape) {
      ++only_a;
      std::printf("%-48s %s\n", t.name.c_str(), u ? "shapes differ" : "only in a");
      continue;
    }
    const std::vector<float> x = a->read_f32(t.name), y = b->read_f32(t.name);
    double diff = 0, scale = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      diff = std::max(diff, std::fabs(double(x[i]) - y[i]));
      scale = std::max(scale, std::fabs(double(x[i])));
    }
    const double rel = scale > 0 ? diff / scale : diff;
    if (rel >= worst_rel) {
      worst_rel = rel;
      worst = t.name;
    }
    std::printf("%-48s %-4s %-4s %12.4g %12.4g\n", t.name.c_str(), m2d::dtype_name(t.dtype), m2d::dtype_name(u->dtype), diff, rel);
  }
  for (const m2d::TensorInfo& t : b->tensors()) {
    if (!a->find(t.name)) {
      ++only_a;
      std::printf("%-48s only in b\n", t.name.c_str());
    }
  }
  std::printf("largest relative difference: %.4g (%s); %zu tensors not in both\n", worst_rel, worst.c_str(), only_a);
}

void quantize(const std::string& in, const std::string& out, const std::string& calibration,
              const m2d::QuantizeOptions& options) {
  auto f = WeightFile::open(in);
  const m2d::ArchConfig& arch = f->config().arch;
  const m2d::NpyArray a = m2d::npy_read(calibration);
  if (a.dtype != m2d::NpyDtype::f32 && a.dtype != m2d::NpyDtype::f64)
    throw m2d::Error(m2d::Status::bad_argument, calibration + ": the phrases must be float32 (or float64), as "
                                                              "m2d-analyze --phrase-tensors writes them");
  const int64_t per = int64_t(arch.input_frames) * arch.input_bands;
  if (a.shape.size() != 4 || a.shape[1] != 1 || a.shape[2] * a.shape[3] != per || a.shape[0] < 1)
    throw m2d::Error(m2d::Status::bad_argument, calibration + ": shape " + shape_text(a.shape) + ", expected [N, 1, " +
                                                    std::to_string(arch.input_frames) + ", " + std::to_string(arch.input_bands) +
                                                    "] with N >= 1 (m2d-analyze --phrase-tensors writes it)");
  const std::vector<float> x = a.to_float();
  for (size_t i = 0; i < x.size(); ++i)
    if (!std::isfinite(x[i]))
      throw m2d::Error(m2d::Status::bad_argument, calibration + ": phrase " + std::to_string(int64_t(i) / per) + ", element " +
                                                      std::to_string(int64_t(i) % per) +
                                                      " is not finite (NaN or Inf); calibration needs real phrases");
  const auto layers = m2d::quantize_weight_file(in, out, x.data(), int(a.shape[0]), options);
  int chosen = 0;
  std::printf("%-40s %-5s %10s %12s %4s %-7s %s\n", "layer", "int8", "cosine", "input scale", "zp", "range", "");
  for (const m2d::QuantizedLayer& l : layers) {
    chosen += l.int8;
    std::printf("%-40s %-5s %10.6f %12.6g %4d %-7s %s\n", l.name.c_str(), l.int8 ? "yes" : "no", l.cosine,
                double(l.input_scale), l.input_zero_point, l.range.c_str(), l.why.c_str());
  }
  auto check = WeightFile::open(out);
  std::cout << out << ": " << chosen << " of " << layers.size() << " layers int8 (calibration: " << a.shape[0]
            << " phrases, " << (options.search_range ? "the best of percentile " : "percentile ") << options.percentile
            << (options.search_range ? ", 99.9, 99.999, max and least error per layer" : "") << "), " << with_commas(int64_t(check->file_bytes()))
            << " bytes (" << in << ": " << with_commas(int64_t(f->file_bytes())) << ")\n";
}

void set_transition(const std::string& in, const std::string& npy, const std::string& out, bool remove) {
  auto f = WeightFile::open(in);
  const int64_t k = f->config().arch.num_classes;
  std::vector<float> m;
  if (!remove) {
    const m2d::NpyArray a = m2d::npy_read(npy);
    if (a.shape != std::vector<int64_t>{k, k}) {
      std::string shape = "[";
      for (size_t i = 0; i < a.shape.size(); ++i) shape += (i ? "," : "") + std::to_string(a.shape[i]);
      throw m2d::Error(m2d::Status::bad_argument, npy + ": shape " + shape + "], expected [" + std::to_string(k) + "," +
                                                      std::to_string(k) + "] (K = m2d.arch.num_classes of " + in + ")");
    }
    m = a.to_float();
  }
  m2d::WeightWriter w(f->config());
  for (const m2d::MetaEntry& e : f->extra_metadata()) w.add_metadata(e);
  for (const m2d::TensorInfo& t : f->tensors()) {
    if (t.name == "transition" || copy_int8(*f, t, w)) continue;
    const std::vector<float> v = f->read_f32(t.name);
    w.add(t.name, t.shape, v.data(), t.dtype);
  }
  if (!remove) w.add("transition", {k, k}, m.data());  // the writer checks it is row-stochastic
  w.write(out);
  std::cout << out << ": " << (remove ? "without a transition matrix" : "transition matrix from " + npy) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"m2d-convert: inspect, verify and rewrite m2d weight files (.m2dw, see weights_format.md)"};
  app.require_subcommand(1);
  std::string in, out, dtype = "f16";
  std::vector<std::string> files;
  bool list_tensors = false, all = false;

  CLI::App* info_cmd = app.add_subcommand("info", "metadata, tensors, sizes and parameter counts of a file");
  info_cmd->add_option("FILE", in, "weight file")->required();
  info_cmd->add_flag("--tensors,-t", list_tensors, "list every tensor (name, dtype, shape, bytes, data offset)");
  CLI::App* verify_cmd = app.add_subcommand("verify", "validate files completely (structure, checksum, shapes, finite values)");
  verify_cmd->add_option("FILE", files, "weight files")->required();
  CLI::App* fp16_cmd = app.add_subcommand("fp16", "store the weights (tensors of rank >= 2) as fp16 or bf16");
  fp16_cmd->add_option("IN", in)->required();
  fp16_cmd->add_option("OUT", out)->required();
  fp16_cmd->add_option("--dtype", dtype, "f16 (default) or bf16")->check(CLI::IsMember({"f16", "bf16"}));
  fp16_cmd->add_flag("--all", all, "also biases and BN parameters (1-D tensors); the transition matrix stays f32");
  CLI::App* f32_cmd = app.add_subcommand("f32", "store every tensor as fp32");
  f32_cmd->add_option("IN", in)->required();
  f32_cmd->add_option("OUT", out)->required();
  CLI::App* strip_cmd = app.add_subcommand("strip-decoders", "drop D1, D2 and D3 (a deploy file needs only E and P)");
  strip_cmd->add_option("IN", in)->required();
  strip_cmd->add_option("OUT", out)->required();

  bool remove = false;
  CLI::App* trans_cmd = app.add_subcommand("set-transition", "store the transition matrix M (K x K, row-stochastic, .npy)");
  std::vector<std::string> trans_args;
  trans_cmd->add_option("IN M.npy OUT", trans_args, "M: .npy of shape [K,K], float32 or float64 (with --remove: IN OUT)")
      ->required();
  trans_cmd->add_flag("--remove", remove, "drop the matrix instead");
  std::string other;
  CLI::App* compare_cmd = app.add_subcommand("compare", "per-tensor differences of two files (e.g. an fp16 file against its f32 source)");
  compare_cmd->add_option("A", in)->required();
  compare_cmd->add_option("B", other)->required();

  std::string calibration;
  m2d::QuantizeOptions qopt;
  CLI::App* quant_cmd = app.add_subcommand("quantize", "int8 layers from calibration phrases (docs/precision.md)");
  quant_cmd->add_option("IN", in)->required();
  quant_cmd->add_option("OUT", out)->required();
  quant_cmd->add_option("--calibration", calibration,
                        "phrases.npy [N,1,frames,bands]: encoder inputs (m2d-analyze --phrase-tensors)")->required();
  quant_cmd->add_option("--percentile", qopt.percentile, "of |x| at each layer's input: its activation range (100: max)")
      ->capture_default_str()->check(CLI::Range(1e-6, 100.0));
  bool percentile_only = false;
  quant_cmd->add_flag("--percentile-only", percentile_only,
                      "every layer's range at --percentile (default: per layer the best output cosine of --percentile, "
                      "99.9, 99.999, max and the range of least squared error)");
  quant_cmd->add_option("--min-cosine", qopt.min_cosine, "a layer's int8 output vs fp32 below this: the layer stays as stored")
      ->capture_default_str();
  quant_cmd->add_option("--keep", qopt.keep, "layers whose name matches this regex stay as stored (e.g. '^predictor')");

  m2d::tool::add_version_flag(app, "m2d-convert", {m2d::kWeightFile, m2d::kNpy});
  return m2d::tool::run_main("m2d-convert", app, argc, argv, [&] {
    if (*info_cmd) {
      info(in, list_tensors);
    } else if (*verify_cmd) {
      int failed = 0;
      m2d::Status last = m2d::Status::ok;
      for (const std::string& f : files) {
        try {
          verify(f);
        } catch (const m2d::Error& e) {
          if (files.size() == 1) throw;
          std::cerr << "m2d-convert: " << e.what() << "\n";
          ++failed;
          last = e.status();
        }
      }
      if (failed) return failed == int(files.size()) ? m2d::exit_code(last) : 1;
    } else if (*fp16_cmd) {
      const DType target = dtype == "bf16" ? DType::bf16 : DType::f16;
      auto f = WeightFile::open(in);
      rewrite(in, out, f->config(), [&](const m2d::TensorInfo& t) {
        const bool convert = t.name != "transition" && (all || t.shape.size() >= 2);
        return int(convert ? target : t.dtype);
      });
    } else if (*f32_cmd) {
      auto f = WeightFile::open(in);
      rewrite(in, out, f->config(), [](const m2d::TensorInfo&) { return int(DType::f32); });
    } else if (*compare_cmd) {
      compare(in, other);
    } else if (*trans_cmd) {
      if (trans_args.size() != (remove ? 2u : 3u)) {
        throw m2d::Error(m2d::Status::bad_argument, "set-transition: expected IN M.npy OUT, or --remove IN OUT; got " +
                                                        std::to_string(trans_args.size()) + " paths");
      }
      set_transition(trans_args[0], remove ? "" : trans_args[1], trans_args.back(), remove);
    } else if (*quant_cmd) {
      qopt.search_range = !percentile_only;
      quantize(in, out, calibration, qopt);
    } else if (*strip_cmd) {
      auto f = WeightFile::open(in);
      m2d::ModelConfig c = f->config();
      c.arch.has_decoder_mel = c.arch.has_decoder_melody = c.arch.has_decoder_rhythm = false;
      rewrite(in, out, c, [](const m2d::TensorInfo& t) {
        return t.name.rfind("decoder_", 0) == 0 ? -1 : int(t.dtype);
      });
    }
    return 0;
  });
}
