#include "nets/model_config.h"

namespace m2d {

ModelConfig small_model_config(int num_classes) {
  ModelConfig c;
  c.arch.base_width = 8;
  c.arch.blocks = {1, 1, 1, 1};
  c.arch.expansion = 4;
  c.arch.embed_dim = 64;
  c.arch.predictor_hidden = 128;
  c.arch.se_width = 8;
  c.arch.resatt_blocks = 3;
  c.arch.num_classes = num_classes;
  c.model_id = "small";
  return c;
}

}  // namespace m2d
