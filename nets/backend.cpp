// Backend names (nets/exec.h).
#include <string>

#include "common/error.h"
#include "kernels/gemm_bf16/gemm_bf16.h"
#include "kernels/gemm_int8/gemm_int8.h"
#include "nets/exec.h"
#include "nets/onednn_layers.h"

namespace m2d {

const char* onednn_missing_message() {
  return "backend onednn: this build has no oneDNN; configure with -DM2D_WITH_ONEDNN=ON "
         "(needs libdnnl-dev, scripts/install-deps.sh)";
}

Backend parse_backend(const std::string& name) {
  if (name == "reference") return Backend::reference;
  if (name == "fast") return Backend::fast;
  if (name == "onednn") {
    if (!onednn_compiled()) throw Error(Status::unsupported, onednn_missing_message());
    return Backend::onednn;
  }
  throw Error(Status::bad_argument, "backend '" + name + "': expected fast, reference or onednn");
}

Precision parse_precision(const std::string& name) {
  if (name == "fp32") return Precision::fp32;
  if (name == "bf16") return Precision::bf16;
  if (name == "int8") return Precision::int8;
  throw Error(Status::bad_argument, "precision '" + name + "': expected fp32, bf16 or int8");
}

const char* precision_name(Precision p) {
  switch (p) {
    case Precision::fp32: return "fp32";
    case Precision::bf16: return "bf16";
    case Precision::int8: return "int8";
  }
  return "?";
}

bool precision_runs(Precision p) {
  switch (p) {
    case Precision::fp32: return true;
    case Precision::bf16: return gemm_bf16_fast_available();
    case Precision::int8: return gemm_int8_fast_available();
  }
  return false;
}

std::string precision_fallback_message(Precision asked) {
  const char* ext = asked == Precision::int8 ? "AVX-512 VNNI" : "AVX-512 BF16";
  return std::string("precision ") + precision_name(asked) + ": this CPU (or M2D_MAX_ISA / M2D_CPU_DISABLE, or this build) has no " +
         ext + "; running fp32";
}

const char* backend_name(Backend b) {
  switch (b) {
    case Backend::reference: return "reference";
    case Backend::fast: return "fast";
    case Backend::onednn: return "onednn";
  }
  return "?";
}

}  // namespace m2d
