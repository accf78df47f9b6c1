// m2d-coascent: fine-tune the predictor P with co-ascent semi-supervised learning (SPEC §6) on
// phrase embeddings, and the two benchmarks of issue 6.
//   m2d-coascent --model IN.m2dw --labelled L.jsonl --unlabelled U.jsonl --out OUT.m2dw
//                [--rounds 10 --tau 0.9 --alpha 0.5 --epochs 10 --batch 64 --lr 1e-3 --val 0.1 ...]
//   m2d-coascent --simulate SEED [--sim-noise 2.0 ...]     prints {"supervised_acc", "coascent_acc", ...}
//   m2d-coascent --bench-step [--batch 64 --threads 2 --iters 30]   one training step, prints JSON
// docs/training.md describes the JSONL formats, the algorithm as implemented and every option.
// Errors: "m2d-coascent: <message>" on stderr, exit code m2d::exit_code(status).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <iostream>
#include <string>

#include <nlohmann/json.hpp>

#include "common/error.h"
#include "nets/weight_file.h"
#include "train/bench_step.h"
#include "train/coascent.h"
#include "train/phrase_jsonl.h"
#include "train/predictor_io.h"
#include "train/rng.h"
#include "tools/tool_main.h"
#include "train/simulate.h"

namespace {

using namespace m2d;
using namespace m2d::train;

struct Options {
  std::string model, labelled, unlabelled, out;
  int rounds = 10;
  double tau = 0.9, alpha = 0.5;
  int epochs = 10, batch = 64;
  double lr = 1e-3, momentum = 0.9, weight_decay = 0.0;
  std::string optimizer = "adam";
  double val = 0.0;
  uint64_t seed = 1;
  int threads = 2;
  std::string init = "file";
  std::string rescale = "filtered";
  // --simulate
  int64_t simulate_seed = -1;
  SimulationConfig sim;
  // --bench-step
  bool bench_step = false;
  int iters = 30, warmup = 5, classes = 1101;
  std::string config = "paper";
};

TrainConfig train_config(const Options& o) {
  TrainConfig t;
  t.epochs = o.epochs;
  t.batch = o.batch;
  t.optimizer.kind = parse_optimizer(o.optimizer);
  t.optimizer.lr = o.lr;
  t.optimizer.momentum = o.momentum;
  t.optimizer.weight_decay = o.weight_decay;
  t.seed = o.seed;
  t.threads = o.threads;
  return t;
}

bool rescale_filtered(const std::string& v) {
  if (v == "filtered") return true;
  if (v == "raw") return false;
  throw Error(Status::bad_argument, "--rescale '" + v + "' is not one of filtered, raw");
}

void run_coascent(const Options& o) {
  for (const auto& [flag, value] : {std::pair<const char*, const std::string&>{"--model", o.model},
                                    {"--labelled", o.labelled}, {"--unlabelled", o.unlabelled}, {"--out", o.out}})
    if (value.empty()) throw Error(Status::bad_argument, std::string(flag) + " is required (or use --simulate / --bench-step)");
  if (!(o.val >= 0 && o.val < 1)) throw Error(Status::bad_argument, "--val " + std::to_string(o.val) + " must be in [0, 1)");
  if (o.init != "file" && o.init != "random")
    throw Error(Status::bad_argument, "--init '" + o.init + "' is not one of file, random");
  auto file = WeightFile::open(o.model);
  const ModelConfig& cfg = file->config();
  const int k = cfg.arch.num_classes;
  PredictorNet<float> net(PredictorShape::from(cfg.arch));
  if (o.init == "file") load_predictor(*file, net);
  else net.init(o.seed);

  const std::vector<PhraseRecord> lab = read_phrase_jsonl(o.labelled, true, cfg.dance_ids, k);
  const std::vector<PhraseRecord> unl = read_phrase_jsonl(o.unlabelled, false, cfg.dance_ids, k);
  for (const auto* set : {&lab, &unl})
    if (static_cast<int>(set->front().u.size()) != cfg.arch.embed_dim)
      throw Error(Status::bad_file, (set == &lab ? o.labelled : o.unlabelled) + ": u has " +
                                        std::to_string(set->front().u.size()) + " values, the model's embed_dim is " +
                                        std::to_string(cfg.arch.embed_dim));
  CoascentData data;
  std::vector<std::string> style_names;
  data.class_style = class_styles(lab, k, &style_names);
  data.labelled = to_sequences(lab, o.labelled);
  data.unlabelled = to_sequences(unl, o.unlabelled);
  if (o.val > 0) {
    // A seeded share of the labelled phrases is held out: marked -1 in place, so the songs
    // keep their order and a held-out phrase breaks its pairs for M_0.
    Rng rng(o.seed ^ 0x5EEDull);
    PhraseSequences& dl = data.labelled;
    for (int64_t i = 0; i < dl.count(); ++i)
      if (rng.uniform() < o.val) {
        data.val_u.insert(data.val_u.end(), dl.u.begin() + i * dl.dim, dl.u.begin() + (i + 1) * dl.dim);
        data.val_labels.push_back(dl.labels[i]);
        dl.labels[i] = -1;
      }
  }
  CoascentConfig cc;
  cc.rounds = o.rounds;
  cc.tau = o.tau;
  cc.alpha = o.alpha;
  cc.filtered = rescale_filtered(o.rescale);
  cc.train = train_config(o);
  std::fprintf(stderr, "m2d-coascent: %lld labelled phrases (%zu held out), %lld unlabelled in %lld songs, K = %d, %zu styles\n",
               static_cast<long long>(data.labelled.count()), data.val_labels.size(),
               static_cast<long long>(data.unlabelled.count()), static_cast<long long>(data.unlabelled.songs()), k,
               style_names.size());
  const CoascentResult r = coascent(net, data, cc, [](const RoundReport& rep) {
    std::printf("round %d: kept %lld/%lld (%.1f%%), mean confidence %.4f, validation accuracy %s, loss %.4f\n",
                rep.round, static_cast<long long>(rep.kept), static_cast<long long>(rep.total),
                rep.total ? 100.0 * rep.kept / rep.total : 0.0, rep.mean_confidence,
                rep.val_accuracy < 0 ? "n/a" : std::to_string(rep.val_accuracy).c_str(), rep.train_loss);
    std::fflush(stdout);
  });
  std::printf("stopped: %s after %zu rounds; initial validation accuracy %s\n", r.stop_reason.c_str(), r.rounds.size(),
              r.init_val_accuracy < 0 ? "n/a" : std::to_string(r.init_val_accuracy).c_str());
  write_with_predictor(*file, net, r.transition, o.out);
  std::printf("wrote %s\n", o.out.c_str());
}

void run_bench(const Options& o) {
  PredictorShape shape;
  if (o.config == "small") shape = PredictorShape::from(small_model_config(o.classes).arch);
  else if (o.config != "paper") throw Error(Status::bad_argument, "--config '" + o.config + "' is not one of paper, small");
  shape.classes = o.classes;
  OptimizerConfig oc;
  oc.kind = parse_optimizer(o.optimizer);
  oc.lr = o.lr;
  oc.momentum = o.momentum;
  oc.weight_decay = o.weight_decay;
  const StepTiming t = bench_step(shape, o.batch, o.iters, o.warmup, o.threads, oc);
  nlohmann::json j;
  j["batch"] = o.batch;
  j["threads"] = o.threads;
  j["classes"] = shape.classes;
  j["iters"] = t.iters;
  j["median_ms"] = t.median_ms;
  j["min_ms"] = t.min_ms;
  j["first_loss"] = t.first_loss;
  j["last_loss"] = t.last_loss;
  std::printf("%s\n", j.dump().c_str());
}

}  // namespace

int main(int argc, char** argv) {
  Options o;
  CLI::App app{"m2d-coascent: co-ascent fine-tuning of the predictor (SPEC 6); see docs/training.md"};
  app.add_option("--model", o.model, "input weight file (.m2dw): its P is the starting point, its E is copied");
  app.add_option("--labelled", o.labelled, "labelled phrases (JSONL: song, index, u, dance_id or label, style)");
  app.add_option("--unlabelled", o.unlabelled, "unlabelled phrases (JSONL: song, index, u), e.g. from m2d-embed");
  app.add_option("--out", o.out, "output weight file: the input with the trained predictor.* and transition");
  app.add_option("--rounds", o.rounds, "maximum co-ascent rounds")->capture_default_str();
  app.add_option("--tau", o.tau, "keep a pseudo-label when its rescaled probability exceeds this")->capture_default_str();
  app.add_option("--alpha", o.alpha, "momentum of the transition matrix update")->capture_default_str();
  app.add_option("--epochs", o.epochs, "epochs of each (re)training")->capture_default_str();
  app.add_option("--batch", o.batch, "mini-batch size (>= 2)")->capture_default_str();
  app.add_option("--lr", o.lr, "learning rate")->capture_default_str();
  app.add_option("--optimizer", o.optimizer, "adam | sgd")->capture_default_str();
  app.add_option("--momentum", o.momentum, "SGD momentum")->capture_default_str();
  app.add_option("--weight-decay", o.weight_decay, "L2 weight decay (torch.optim semantics)")->capture_default_str();
  app.add_option("--val", o.val, "fraction of labelled phrases held out for validation accuracy")->capture_default_str();
  app.add_option("--seed", o.seed, "shuffling, validation split, --init random")->capture_default_str();
  app.add_option("--threads", o.threads, "OpenMP threads")->capture_default_str();
  app.add_option("--init", o.init, "file: start from the model's P; random: seeded torch-style init")->capture_default_str();
  app.add_option("--rescale", o.rescale,
                 "filtered: p_{t-1} is the previous phrase's rescaled probability (forward recursion); raw: its network output")
      ->capture_default_str();
  app.add_option("--simulate", o.simulate_seed, "run the synthetic benchmark with this seed and print JSON");
  app.add_option("--sim-classes", o.sim.classes, "simulation: K")->capture_default_str();
  app.add_option("--sim-songs", o.sim.songs, "simulation: songs")->capture_default_str();
  app.add_option("--sim-noise", o.sim.noise, "simulation: embedding noise std")->capture_default_str();
  app.add_option("--sim-labelled", o.sim.labelled_fraction, "simulation: labelled share of songs")->capture_default_str();
  app.add_flag("--bench-step", o.bench_step, "time one training step of the predictor and print JSON");
  app.add_option("--iters", o.iters, "bench: timed steps")->capture_default_str();
  app.add_option("--warmup", o.warmup, "bench: untimed steps first")->capture_default_str();
  app.add_option("--classes", o.classes, "bench: K")->capture_default_str();
  app.add_option("--config", o.config, "bench: paper | small predictor")->capture_default_str();
  m2d::tool::add_version_flag(app, "m2d-coascent", {m2d::kWeightFile, m2d::kPhraseJsonl});
  return m2d::tool::run_main("m2d-coascent", app, argc, argv, [&] {
    if (o.bench_step) {
      run_bench(o);
    } else if (o.simulate_seed >= 0) {
      SimulationConfig sc = o.sim;
      // The simulation's own defaults (small data) unless the options were given explicitly.
      if (app.count("--epochs")) sc.coascent.train.epochs = o.epochs;
      if (app.count("--batch")) sc.coascent.train.batch = o.batch;
      if (app.count("--lr")) sc.coascent.train.optimizer.lr = o.lr;
      if (app.count("--weight-decay")) sc.coascent.train.optimizer.weight_decay = o.weight_decay;
      if (app.count("--optimizer")) sc.coascent.train.optimizer.kind = parse_optimizer(o.optimizer);
      if (app.count("--rounds")) sc.coascent.rounds = o.rounds;
      if (app.count("--tau")) sc.coascent.tau = o.tau;
      if (app.count("--alpha")) sc.coascent.alpha = o.alpha;
      if (app.count("--rescale")) sc.coascent.filtered = rescale_filtered(o.rescale);
      sc.coascent.train.threads = o.threads;
      const SimulationResult r = simulate(static_cast<uint64_t>(o.simulate_seed), sc);
      std::printf("%s\n", r.to_json().c_str());
    } else {
      run_coascent(o);
    }
    return 0;
  });
}
