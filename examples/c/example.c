/* The smallest embedding of m2d: open a model and a dance library once, create a context per
 * thread, turn a song into a choreography. Build against the installed package:
 *   cmake -S examples/c -B build-example -DCMAKE_PREFIX_PATH=<prefix>     (find_package(m2d))
 *   cc example.c $(pkg-config --cflags --libs m2d) -o example             (pkg-config)
 * Usage: example MODEL.m2dw LIBRARY_DIR SONG [OUT.json]
 */
#include <stdio.h>
#include <string.h>

#include <m2d.h>

int main(int argc, char** argv) {
  if (argc < 4) {
    fprintf(stderr, "usage: %s MODEL.m2dw LIBRARY_DIR SONG [OUT.json]\n", argv[0]);
    return 2;
  }
  m2d_error err;
  m2d_model* model = NULL;
  if (m2d_model_open(argv[1], argv[2], &model, &err) != M2D_STATUS_OK) {
    fprintf(stderr, "example: %s\n", err.message);
    return 3;
  }
  m2d_context_options options;
  m2d_context_options_default(&options);
  options.threads = 2;
  printf("m2d %s, K = %d, workspace %zu bytes\n", m2d_version(), m2d_model_num_classes(model),
         m2d_context_workspace_bytes(model, &options));

  m2d_context* context = NULL;
  if (m2d_context_create(model, &options, &context, &err) != M2D_STATUS_OK) {
    fprintf(stderr, "example: %s\n", err.message);
    m2d_model_close(model);
    return 3;
  }
  m2d_result* result = NULL;
  int rc = 0;
  if (m2d_context_choreograph_file(context, argv[3], &result, &err) != M2D_STATUS_OK) {
    fprintf(stderr, "example: %s\n", err.message);
    rc = 1;
  } else {
    printf("%s: %d phrases at %.1f BPM\n", argv[3], m2d_result_num_phrases(result), m2d_result_tempo(result));
    if (argc > 4) {
      FILE* f = fopen(argv[4], "w");
      if (!f) {
        fprintf(stderr, "example: cannot write %s\n", argv[4]);
        rc = 4;
      } else {
        fputs(m2d_result_json(result), f);
        fclose(f);
      }
    }
    m2d_result_free(result);
  }
  m2d_context_free(context);
  m2d_model_close(model);
  return rc;
}
