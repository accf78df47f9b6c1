// Backend names (nets/exec.h).
#include <string>

#include "common/error.h"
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

const char* backend_name(Backend b) {
  switch (b) {
    case Backend::reference: return "reference";
    case Backend::fast: return "fast";
    case Backend::onednn: return "onednn";
  }
  return "?";
}

}  // namespace m2d
