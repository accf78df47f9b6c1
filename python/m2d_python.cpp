// The Python module `m2d` (pybind11): the engine for notebooks. Every heavy call releases the GIL;
// every m2d::Error becomes m2d.Error (a RuntimeError with .status), with the tools' message.
//   m2d.analyze(path, **options) -> dict          what `m2d-analyze --json` writes
//   m2d.Model(path, backend="fast").run(x, threads=1) -> dict of arrays   `m2d-infer --input-tensor`
//   m2d.Pipeline(model=None, library=None, ...).choreograph(path) -> dict  `m2d-infer`'s JSON
// JSON arrays of numbers become numpy arrays (int64 when every element is an integer, else
// float64; equal-length rows of numbers a 2-D array); an empty array stays an empty list.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "audio/analysis.h"
#include "common/error.h"
#include "common/npy.h"
#include "common/version.h"
#include "dance/choreography.h"
#include "dance/pipeline.h"
#include "nets/model.h"
#include "nets/weight_file.h"
#include "phrase/song.h"

namespace py = pybind11;

namespace {

using nlohmann::json;

// ---- JSON -> Python, numeric arrays as numpy ----

template <class J>
bool all_numbers(const J& a, bool& integral) {
  integral = true;
  for (const J& v : a) {
    if (!v.is_number() || v.is_boolean()) return false;
    if (!v.is_number_integer()) integral = false;
  }
  return true;
}

template <class J>
py::object to_python(const J& j);

template <class J>
py::object numeric_array(const J& a, bool integral) {
  if (integral) {
    py::array_t<int64_t> out(static_cast<py::ssize_t>(a.size()));
    auto w = out.mutable_unchecked<1>();
    for (size_t i = 0; i < a.size(); ++i) w(static_cast<py::ssize_t>(i)) = a[i].template get<int64_t>();
    return std::move(out);
  }
  py::array_t<double> out(static_cast<py::ssize_t>(a.size()));
  auto w = out.mutable_unchecked<1>();
  for (size_t i = 0; i < a.size(); ++i) w(static_cast<py::ssize_t>(i)) = a[i].template get<double>();
  return std::move(out);
}

template <class J>
py::object array_to_python(const J& a) {
  if (a.empty()) return py::list();
  bool integral = true;
  if (all_numbers(a, integral)) return numeric_array(a, integral);
  // Rows of numbers, all of one length: a 2-D array ([[start, end], ...]).
  const size_t cols = a[0].is_array() ? a[0].size() : 0;
  bool rows = cols > 0, rows_integral = true;
  for (const J& r : a) {
    bool ri = true;
    if (!r.is_array() || r.size() != cols || !all_numbers(r, ri)) {
      rows = false;
      break;
    }
    rows_integral = rows_integral && ri;
  }
  if (rows) {
    const py::ssize_t n = static_cast<py::ssize_t>(a.size()), m = static_cast<py::ssize_t>(cols);
    py::array_t<double> out({n, m});
    auto w = out.mutable_unchecked<2>();
    for (py::ssize_t i = 0; i < n; ++i)
      for (py::ssize_t k = 0; k < m; ++k) w(i, k) = a[static_cast<size_t>(i)][static_cast<size_t>(k)].template get<double>();
    if (rows_integral) return out.attr("astype")("int64");
    return std::move(out);
  }
  py::list out;
  for (const J& v : a) out.append(to_python(v));
  return std::move(out);
}

template <class J>
py::object to_python(const J& j) {
  using V = typename J::value_t;
  switch (j.type()) {
    case V::null: return py::none();
    case V::boolean: return py::bool_(j.template get<bool>());
    case V::number_integer: return py::int_(j.template get<int64_t>());
    case V::number_unsigned: return py::int_(j.template get<uint64_t>());
    case V::number_float: return py::float_(j.template get<double>());
    case V::string: return py::str(j.template get<std::string>());
    case V::array: return array_to_python(j);
    case V::object: {
      py::dict d;
      for (auto it = j.begin(); it != j.end(); ++it) d[py::str(it.key())] = to_python(it.value());
      return std::move(d);
    }
    default: return py::none();
  }
}

// A truncated file's warnings (also in the result's "warnings") as Python RuntimeWarnings, where
// the tools print them on stderr.
void warn_all(const json& warnings) {
  for (const json& w : warnings)
    if (PyErr_WarnEx(PyExc_RuntimeWarning, w.get<std::string>().c_str(), 1) != 0) throw py::error_already_set();
}

// ---- analyze(path, **options): the flags of m2d-analyze, '-' spelt '_' ----

struct AnalyzeOptions {
  m2d::AnalysisConfig config;
  m2d::SongConfig song;
  AnalyzeOptions() { config.beat_tracker = m2d::BeatTracker::m2d; }  // m2d-analyze's default (--beats m2d)
};

template <class T>
T cast_option(const char* name, const py::handle& v) {
  try {
    return v.cast<T>();
  } catch (const py::cast_error&) {
    throw m2d::Error(m2d::Status::bad_argument, std::string("analyze: option ") + name + " = " + py::str(v).cast<std::string>() +
                                                    " has the wrong type");
  }
}

using Setter = std::function<void(AnalyzeOptions&, const py::handle&)>;

const std::map<std::string, Setter>& analyze_setters() {
  // Built once (immutable afterwards); function-local, so nothing runs at import.
  static const std::map<std::string, Setter> setters = [] {
    std::map<std::string, Setter> s;
#define M2D_OPT(name, type, field) \
  s[name] = [](AnalyzeOptions& o, const py::handle& v) { o.field = cast_option<type>(name, v); }
    M2D_OPT("sr", int, config.sample_rate);
    M2D_OPT("n_fft", int, config.mel.n_fft);
    M2D_OPT("hop_length", int, config.mel.hop_length);
    M2D_OPT("n_mels", int, config.mel.n_mels);
    M2D_OPT("fmin", float, config.mel.fmin);
    M2D_OPT("fmax", float, config.mel.fmax);
    M2D_OPT("power", float, config.mel.power);
    M2D_OPT("top_db", float, config.db.top_db);
    M2D_OPT("start_bpm", float, config.beat.tempo.start_bpm);
    M2D_OPT("tightness", float, config.beat.tightness);
    M2D_OPT("bpm", float, config.beat.bpm);
    M2D_OPT("threads", int, config.threads);
    M2D_OPT("segment_types", int, song.segment.n_types);
    M2D_OPT("min_beats", int, song.phrase.min_beats);
    M2D_OPT("max_beats", int, song.phrase.max_beats);
    M2D_OPT("cap_beat", int, song.phrase.cap_beat);
    M2D_OPT("rest_min", double, song.rest_min_seconds);
    M2D_OPT("long_tone_cents", double, song.long_tone_cents);
    M2D_OPT("melody_hop", int, song.melody.hop_length);
    M2D_OPT("norm_offset", float, song.tensor.norm_offset);
    M2D_OPT("norm_scale", float, song.tensor.norm_scale);
#undef M2D_OPT
    s["resampler"] = [](AnalyzeOptions& o, const py::handle& v) {
      o.config.resampler = m2d::parse_resampler(cast_option<std::string>("resampler", v));
    };
    s["cap_rule"] = [](AnalyzeOptions& o, const py::handle& v) {
      o.song.phrase.cap_rule = m2d::parse_cap_rule(cast_option<std::string>("cap_rule", v));
    };
    s["trim"] = [](AnalyzeOptions& o, const py::handle& v) { o.config.beat.trim = cast_option<bool>("trim", v); };
    s["beats"] = [](AnalyzeOptions& o, const py::handle& v) {
      o.config.beat_tracker = m2d::parse_beat_tracker(cast_option<std::string>("beats", v));
    };
    return s;
  }();
  return setters;
}

py::dict analyze(const std::string& path, const py::kwargs& kwargs) {
  AnalyzeOptions o;
  for (const auto& [key, value] : kwargs) {
    const std::string name = key.cast<std::string>();
    const auto it = analyze_setters().find(name);
    if (it == analyze_setters().end()) {
      std::string known;
      for (const auto& [k, _] : analyze_setters()) known += (known.empty() ? "" : ", ") + k;
      throw py::type_error("analyze() got an unexpected keyword argument '" + name + "' (options: " + known + ")");
    }
    it->second(o, value);
  }
  json j;
  {
    py::gil_scoped_release release;
    j = m2d::analyze_song_file(path, o.config, o.song).json;
  }
  warn_all(j["warnings"]);
  return to_python(j);
}

// ---- Model(path).run(x) ----

class PyModel {
 public:
  PyModel(const std::string& path, const std::string& backend) : backend_(m2d::parse_backend(backend)) {
    py::gil_scoped_release release;
    m2d::LoadOptions load;
    load.storage.reference = backend_ != m2d::Backend::fast;  // as m2d-infer --input-tensor
    model_ = std::make_shared<const m2d::Model>(m2d::WeightFile::open(path), load);
  }

  py::dict run(const py::array& x, int threads) const {
    if (threads < 1) throw m2d::Error(m2d::Status::bad_argument, "run: threads must be >= 1");
    // Through an NPY array, so that the checks and messages are m2d-infer's.
    m2d::NpyArray a;
    const py::dtype dt = x.dtype();
    if (dt.is(py::dtype::of<float>())) a.dtype = m2d::NpyDtype::f32;
    else if (dt.is(py::dtype::of<double>())) a.dtype = m2d::NpyDtype::f64;
    else throw m2d::Error(m2d::Status::bad_argument, "x: input tensor must be float32 (or float64), not " + py::str(dt.attr("name")).cast<std::string>());
    const py::array c = py::array::ensure(x, py::array::c_style | py::array::forcecast);
    for (py::ssize_t d = 0; d < c.ndim(); ++d) a.shape.push_back(c.shape(d));
    a.bytes.resize(static_cast<size_t>(c.nbytes()));
    std::memcpy(a.bytes.data(), c.data(), a.bytes.size());
    m2d::Outputs out;
    {
      py::gil_scoped_release release;
      const std::vector<float> src = m2d::encoder_input(a, model_->arch(), "x");
      const int n = static_cast<int>(a.shape[0]);
      m2d::RunOptions options;
      options.threads = threads;
      options.backend = backend_;
      m2d::Workspace ws(model_->workspace_bytes(n));
      model_->run(src.data(), n, out, options, ws);
    }
    py::dict d;
    for (const auto& [name, t] : m2d::named_outputs(out)) {
      if (t->shape.empty()) continue;
      std::vector<py::ssize_t> shape(t->shape.begin(), t->shape.end());
      py::array_t<float> arr(shape);
      std::memcpy(arr.mutable_data(), t->data.data(), t->data.size() * sizeof(float));
      d[name] = arr;
    }
    return d;
  }

  py::dict info() const {
    const m2d::ArchConfig& a = model_->arch();
    py::dict d;
    d["num_classes"] = a.num_classes;
    d["embed_dim"] = a.embed_dim;
    d["input_frames"] = a.input_frames;
    d["input_bands"] = a.input_bands;
    return d;
  }

 private:
  m2d::Backend backend_;
  std::shared_ptr<const m2d::Model> model_;
};

// ---- Pipeline(model=None, library=None).choreograph(path) ----

std::filesystem::path module_dir() {
  const std::string file = py::module_::import("m2d").attr("__file__").cast<std::string>();
  return std::filesystem::absolute(file).parent_path();
}

class PyPipeline {
 public:
  PyPipeline(const py::object& model, const py::object& library, int threads, const std::string& decode, float lambda,
             int top_k, bool no_repeat, const py::object& transition) {
    m2d::PipelineOptions o;
    if (model.is_none() || library.is_none()) {
      const std::filesystem::path bundled = m2d::find_bundled_models(module_dir());
      if (bundled.empty())
        throw m2d::Error(m2d::Status::io_error, "the bundled demo model and library were not found beside the m2d module (" +
                                                    module_dir().string() + "); give model= and library=");
      o.model_path = (bundled / "demo.m2dw").string();
      o.library_dir = (bundled / "demo_library").string();
    }
    if (!model.is_none()) o.model_path = py::str(model).cast<std::string>();
    if (!library.is_none()) o.library_dir = py::str(library).cast<std::string>();
    if (!transition.is_none()) o.transition_path = py::str(transition).cast<std::string>();
    o.threads = threads;
    o.decode.method = m2d::parse_decode_method(decode);
    o.decode.lambda = lambda;
    o.decode.top_k = top_k;
    o.decode.forbid_repeats = no_repeat;
    py::gil_scoped_release release;
    pipeline_ = std::make_unique<const m2d::Pipeline>(o);
    threads_ = threads;
    decode_ = o.decode;
  }

  py::dict choreograph(const std::string& path) const {
    std::string text;
    {
      py::gil_scoped_release release;
      const m2d::AnalysisResult a = m2d::analyze_file(path, pipeline_->analysis_config(threads_));
      m2d::ChoreographRequest request;
      request.threads = threads_;
      request.decode = decode_;
      m2d::Workspace ws;
      text = m2d::choreography_to_json(pipeline_->choreograph(a, path, request, ws));
    }
    const nlohmann::ordered_json c = nlohmann::ordered_json::parse(text);
    for (const auto& w : c["warnings"])
      if (PyErr_WarnEx(PyExc_RuntimeWarning, w.get<std::string>().c_str(), 1) != 0) throw py::error_already_set();
    return to_python(c);  // in the file's key order
  }

 private:
  std::unique_ptr<const m2d::Pipeline> pipeline_;
  int threads_ = 1;
  m2d::DecodeOptions decode_;
};

}  // namespace

PYBIND11_MODULE(m2d, m) {
  m.doc() = "m2d: music to dance. analyze(), Model, Pipeline; errors raise m2d.Error (a RuntimeError with .status).";
  m.attr("__version__") = m2d::version_string();

  // m2d.Error(message) with .status: "bad_argument", "bad_file", "io_error", "unsupported",
  // "out_of_memory" or "internal" (docs/errors.md), as the tools' exit codes distinguish them.
  static py::exception<m2d::Error> error(m, "Error", PyExc_RuntimeError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const m2d::Error& e) {
      static const char* const names[] = {"ok", "bad_argument", "bad_file", "io_error", "unsupported", "out_of_memory", "internal"};
      const int s = static_cast<int>(e.status());
      py::object exc = py::handle(error.ptr())(e.what());
      exc.attr("status") = names[s >= 0 && s <= 6 ? s : 6];
      PyErr_SetObject(error.ptr(), exc.ptr());
    }
  });

  m.def("analyze", &analyze, py::arg("path"),
        "The front end, melody, structure and phrases of one audio file: the dict m2d-analyze --json writes "
        "(numeric arrays as numpy arrays). Options are m2d-analyze's flags with '_' for '-' (sr, n_fft, hop_length, "
        "n_mels, fmin, fmax, power, top_db, start_bpm, tightness, bpm, trim, threads, resampler, segment_types, "
        "min_beats, max_beats, cap_beat, cap_rule, beats, rest_min, long_tone_cents, melody_hop, norm_offset, norm_scale).");

  py::class_<PyModel>(m, "Model", "A weight file, opened once; run() may be called many times.")
      .def(py::init<const std::string&, const std::string&>(), py::arg("path"), py::arg("backend") = "fast")
      .def("run", &PyModel::run, py::arg("x"), py::arg("threads") = 1,
           "Encoder inputs x [N,1,frames,bands] float32 (or float64) -> dict of float32 arrays: logits [N,K], "
           "u [N,E], ft [N,E,steps], and mel, melody, rhythm where the model has those decoders "
           "(the files m2d-infer --input-tensor writes).")
      .def_property_readonly("info", &PyModel::info);

  py::class_<PyPipeline>(m, "Pipeline", "Model + dance library: songs in, choreographies out (m2d-infer's main job).")
      .def(py::init<const py::object&, const py::object&, int, const std::string&, float, int, bool, const py::object&>(),
           py::arg("model") = py::none(), py::arg("library") = py::none(), py::arg("threads") = 1,
           py::arg("decode") = "viterbi", py::arg("lambda_") = 1.0f, py::arg("top_k") = 5, py::arg("no_repeat") = false,
           py::arg("transition") = py::none(),
           "model / library None: the bundled demo model / library (as m2d-infer without --model / --library).")
      .def("choreograph", &PyPipeline::choreograph, py::arg("path"),
           "One song -> the choreography as a dict (the JSON m2d-infer writes; numeric arrays as numpy arrays).");
}
