// librosa.power_to_db: 10*log10(max(amin, S)) - 10*log10(max(amin, ref)), floored at
// (max - top_db). Evaluated as librosa 0.9.2 does with a float32 S: the array part in float32, the
// reference term in float64 and then rounded to float32.
#pragma once

#include "audio/mel.h"

namespace m2d {

struct DbConfig {          // defaults = librosa.power_to_db(S, ref=np.max)
  bool  ref_max = true;    // ref = max(S) (np.max); false: ref = ref_value
  float ref_value = 1.f;   // > 0, used when !ref_max (librosa's ref=1.0)
  float amin = 1e-10f;     // > 0
  float top_db = 80.f;     // >= 0; < 0 disables the floor (librosa's top_db=None)
};

// Throws Error(bad_argument) for amin <= 0 or ref_value <= 0.
Matrix power_to_db(const Matrix& power, const DbConfig& config = {});

// Both views the front end needs from one pass of log10: `with_ref` as power_to_db(power,
// config) and `ref_one` as power_to_db(power, ref=1.0, same amin and top_db), the onset
// detector's input. Same values as two power_to_db calls.
struct DbViews { Matrix with_ref, ref_one; };
DbViews power_to_db_views(const Matrix& power, const DbConfig& config = {});

}  // namespace m2d
