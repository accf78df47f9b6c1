// m2d-bench's graph entries, on the fast backend: the model from --model, or a random
// paper-configuration model built in memory (timing does not depend on the weights' values).
//   graph/EP/bs{1,8,32}  encoder + predictor          graph/D1/bs8  D1 alone, from u
//   graph/full/bs8       E, D1, D2, D3 and P
// ms is per phrase: the median batch time divided by the batch.
#include "bench/bench_graph.h"

#include <cmath>
#include <memory>
#include <random>

#include "nets/model.h"
#include "nets/onednn_layers.h"
#include "nets/weight_file.h"

namespace m2d {
namespace {

std::unique_ptr<Model> random_paper_model() {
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
  return std::make_unique<Model>(cfg.arch, read);
}

struct GraphCase {
  const char* net;
  int batch;
};

}  // namespace

void run_graph_benches(BenchReport& report, const std::regex& filter, const std::string& model_path, Isa isa,
                       int threads, int repeat, bool cpu_clock, Backend backend, int warmup) {
  const GraphCase cases[] = {{"EP", 1}, {"EP", 8}, {"EP", 32}, {"D1", 8}, {"full", 8}};
  const std::string suffix = backend == Backend::fast ? "" : std::string("/") + backend_name(backend);
  bool any = false;
  for (const GraphCase& c : cases)
    any = any || std::regex_search("graph/" + std::string(c.net) + "/bs" + std::to_string(c.batch) + suffix, filter);
  if (!any) return;
  std::unique_ptr<Model> model = model_path.empty() ? random_paper_model()
                                                    : std::make_unique<Model>(WeightFile::open(model_path));
  const ArchConfig& arch = model->arch();
  // MACs per phrase, from the check figures' definitions (SPEC §2): counted here from the layers
  // would need their shapes; the bench reports GFLOP/s against these fixed counts.
  const double macs_e = 1.326e9, macs_d1 = 1.351e9, macs_seq = 6.03e6, macs_p = 4.02e6;
  const bool paper = arch.base_width == 64 && arch.embed_dim == 512;
  for (const GraphCase& c : cases) {
    const std::string name = "graph/" + std::string(c.net) + "/bs" + std::to_string(c.batch) + suffix;
    if (!std::regex_search(name, filter)) continue;
    const int n = c.batch;
    std::vector<float> x(size_t(n) * arch.input_frames * arch.input_bands);
    std::mt19937 rng(5);
    std::uniform_real_distribution<float> dist(-1.f, 1.f);
    for (float& v : x) v = dist(rng);
    RunOptions opt;
    opt.backend = backend;
    opt.max_isa = isa;
    opt.threads = threads;
    const std::string net = c.net;
    opt.logits = true;
    opt.mel = net == "full";
    opt.melody = opt.rhythm = net == "full";
    Workspace ws(model->workspace_bytes(n, threads));
    Outputs out;
    double macs = 0;
    Timing t;
    if (net == "D1") {
      const MelDecoder* mel = model->mel_decoder();
      if (!mel) continue;
      std::vector<float> u(size_t(n) * model->embed_dim(), 0.1f), dst(size_t(n) * mel->out_h() * mel->out_w());
      ExecContext ctx{threads, isa, ws.data() + model->workspace_bytes(n) / sizeof(float), model->scratch_floats()};
      std::unique_ptr<OnednnRun> dnnl;  // Backend::onednn: the convolutions through oneDNN
      if (backend == Backend::onednn) dnnl = std::make_unique<OnednnRun>(model->onednn_engine(), ctx, nullptr, 0);
      const ExecContext* run_ctx = backend == Backend::reference ? nullptr : &ctx;
      t = time_ms(repeat, [&] { mel->run(n, u.data(), dst.data(), ws.data(), run_ctx); }, cpu_clock, warmup);
      macs = macs_d1;
    } else {
      t = time_ms(repeat, [&] { model->run(x.data(), n, out, opt, ws); }, cpu_clock, warmup);
      macs = macs_e + macs_p + (net == "full" ? macs_d1 + 2 * macs_seq : 0);
    }
    std::vector<double> per_phrase;
    for (double ms : t.samples) per_phrase.push_back(ms / n);
    report.add({name, t.median / n, t.best / n, paper ? 2 * macs * n : 0, 0, n, backend_name(backend), threads, isa, per_phrase});
  }
}

}  // namespace m2d
