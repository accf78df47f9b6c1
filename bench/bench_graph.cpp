// m2d-bench's graph entries, on the fast backend: the model from --model, or a random
// paper-configuration model built in memory (timing does not depend on the weights' values).
//   graph/EP/bs{1,8,32}  encoder + predictor          graph/D1/bs8  D1 alone, from u
//   graph/full/bs8       E, D1, D2, D3 and P
// ms is per phrase: the median batch time divided by the batch.
#include "bench/bench_graph.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "common/error.h"
#include "nets/onednn_layers.h"
#include "nets/weight_file.h"

namespace m2d {
namespace {

std::unique_ptr<Model> random_paper_model(const LoadOptions& load) {
  if (load.storage.precision == Precision::int8)
    throw Error(Status::bad_argument, "m2d-bench --precision int8: the graph entries need an int8 model; pass --model "
                                      "FILE made by m2d-convert quantize (docs/precision.md)");
  const ModelConfig cfg;  // the defaults are the paper configuration
  uint32_t seed = 1;
  const TensorReader read = [&](const std::string& name, const std::vector<int64_t>& shape) {
    int64_t count = 1, fan_in = 1;
    for (int64_t d : shape) count *= d;
    for (size_t i = 1; i < shape.size(); ++i) fan_in *= shape[i];
    std::mt19937 rng(++seed);
    // The scales of tools/m2d_torch.py's randomize_(): activations stay O(1) through the trunk
    // (tiny ones would turn denormal and time the FPU's slow path instead of the kernels).
    const auto ends = [&](const char* tail) {
      const std::string t(tail);
      return name.size() > t.size() && name.compare(name.size() - t.size(), t.size(), t) == 0;
    };
    float lo = -0.1f, hi = 0.1f;
    if (shape.size() >= 2) hi = std::sqrt(3.f / float(fan_in)) * 1.4f, lo = -hi;
    else if (ends(".running_var")) lo = 0.5f, hi = 2.f;
    else if (ends(".running_mean") || (ends(".bias") && name.find("bn") != std::string::npos)) lo = -0.2f, hi = 0.2f;
    else if (ends(".weight")) lo = name.find(".bn3.") != std::string::npos ? 0.1f : 0.5f, hi = lo == 0.1f ? 0.3f : 1.5f;
    std::uniform_real_distribution<float> dist(lo, hi);
    std::vector<float> v(static_cast<size_t>(count));
    for (float& x : v) x = dist(rng);
    return v;
  };
  return std::make_unique<Model>(cfg.arch, read, load);
}

constexpr int kMaxBatch = 32;  // the largest graph case; the one workspace is sized for it

// The graph entries, in table order: net, batch (graph/NET/bsBATCH).
struct GraphCase {
  const char* net;
  int batch;
};
constexpr GraphCase kCases[] = {{"EP", 1}, {"EP", 8}, {"EP", 32}, {"D1", 8}, {"full", 8}};

std::string entry_name(const GraphCase& c, Backend backend) {
  const std::string suffix = backend == Backend::fast ? "" : std::string("/") + backend_name(backend);
  return "graph/" + std::string(c.net) + "/bs" + std::to_string(c.batch) + suffix;
}

}  // namespace

LoadOptions graph_load(Precision precision);

struct GraphBench::Case {
  std::string name, net;
  int batch = 1;
  double macs = 0;                 // per phrase; 0 off the paper configuration
  std::vector<float> x, u, dst;    // filled on the first run
  Outputs out;
};

LoadOptions graph_load(Precision precision) {
  LoadOptions o;
  o.storage.precision = precision;
  return o;
}

GraphBench::GraphBench(const std::string& model_path, Isa isa, int threads, Backend backend, Precision precision)
    : isa_(isa), threads_(threads), backend_(backend),
      model_(model_path.empty() ? random_paper_model(graph_load(precision))
                                : std::make_unique<Model>(WeightFile::open(model_path), graph_load(precision))) {
  // MACs per phrase, from the check figures' definitions (SPEC §2): counted here from the layers
  // would need their shapes; the bench reports GFLOP/s against these fixed counts.
  const double macs_e = 1.326e9, macs_d1 = 1.351e9, macs_seq = 6.03e6, macs_p = 4.02e6;
  const ArchConfig& arch = model_->arch();
  const bool paper = arch.base_width == 64 && arch.embed_dim == 512;
  for (const GraphCase& c : kCases) {
    const std::string net = c.net;
    if (net == "D1" && !model_->mel_decoder()) continue;
    auto p = std::make_unique<Case>();
    p->net = net;
    p->batch = c.batch;
    const double macs = net == "D1" ? macs_d1 : macs_e + macs_p + (net == "full" ? macs_d1 + 2 * macs_seq : 0);
    p->macs = paper ? macs : 0;
    p->name = entry_name(c, backend);
    names_.push_back(p->name);
    cases_.push_back(std::move(p));
  }
  ws_.reserve(model_->workspace_bytes(kMaxBatch, threads));
}

GraphBench::~GraphBench() = default;

GraphBench::Case& GraphBench::find(const std::string& name) const {
  for (const auto& c : cases_)
    if (c->name == name) return *c;
  std::string known;
  for (const std::string& n : names_) known += (known.empty() ? "" : ", ") + n;
  throw Error(Status::bad_argument, "no graph entry '" + name + "' (this model has: " + known + ")");
}

double GraphBench::macs_per_phrase(const std::string& name) const { return find(name).macs; }
int GraphBench::batch(const std::string& name) const { return find(name).batch; }

Timing GraphBench::run(const std::string& name, int repeat, int warmup, bool cpu_clock) {
  Case& c = find(name);
  const int n = c.batch;
  const ArchConfig& arch = model_->arch();
  Timing t;
  if (c.net == "D1") {
    const MelDecoder* mel = model_->mel_decoder();
    if (c.u.empty()) {
      c.u.assign(size_t(n) * model_->embed_dim(), 0.1f);
      c.dst.resize(size_t(n) * mel->out_h() * mel->out_w());
    }
    ExecContext ctx{threads_, isa_, ws_.data() + model_->workspace_bytes(n) / sizeof(float), model_->scratch_floats()};
    std::unique_ptr<OnednnRun> dnnl;  // Backend::onednn: the convolutions through oneDNN
    if (backend_ == Backend::onednn) dnnl = std::make_unique<OnednnRun>(model_->onednn_engine(), ctx, nullptr, 0);
    const ExecContext* run_ctx = backend_ == Backend::reference ? nullptr : &ctx;
    t = time_ms(repeat, [&] { mel->run(n, c.u.data(), c.dst.data(), ws_.data(), run_ctx); }, cpu_clock, warmup);
  } else {
    if (c.x.empty()) {
      c.x.resize(size_t(n) * arch.input_frames * arch.input_bands);
      std::mt19937 rng(5);
      std::uniform_real_distribution<float> dist(-1.f, 1.f);
      for (float& v : c.x) v = dist(rng);
    }
    RunOptions opt;
    opt.backend = backend_;
    opt.max_isa = isa_;
    opt.threads = threads_;
    opt.logits = true;
    opt.mel = opt.melody = opt.rhythm = c.net == "full";
    t = time_ms(repeat, [&] { model_->run(c.x.data(), n, c.out, opt, ws_); }, cpu_clock, warmup);
  }
  t.median /= n;
  t.best /= n;
  for (double& ms : t.samples) ms /= n;
  return t;
}

void run_graph_benches(BenchReport& report, const std::regex& filter, const std::string& model_path, Isa isa,
                       int threads, int repeat, bool cpu_clock, Backend backend, int warmup, Precision precision) {
  bool any = false;
  for (const GraphCase& c : kCases) any = any || std::regex_search(entry_name(c, backend), filter);
  if (!any) return;  // no model to build
  GraphBench graph(model_path, isa, threads, backend, precision);
  const std::string variant = std::string(backend_name(backend)) + "/" + precision_name(graph.precision());
  for (const std::string& name : graph.names()) {
    if (!std::regex_search(name, filter)) continue;
    const Timing t = graph.run(name, repeat, warmup, cpu_clock);
    const int n = graph.batch(name);
    report.add({name, t.median, t.best, 2 * graph.macs_per_phrase(name) * n, 0, n, variant, threads, isa, t.samples});
  }
}

}  // namespace m2d
