/* m2d — music to dance. The C API for embedding the engine in game servers and tools.
 *
 * Objects:
 *   m2d_model    an opened weight file (+ dance library): immutable, shared by every thread and
 *                context; the weights are mapped read-only, so processes that open the same
 *                file share its pages.
 *   m2d_context  one per thread: its own preallocated workspace, thread count and options.
 *                A context is not thread-safe; different contexts on one model are.
 *   m2d_result   the outcome of one song: the choreography JSON and a few numbers.
 * Errors: every call returns an m2d_status; when `err` is not NULL it receives the status and
 * a message naming the object and what is wrong. No exceptions, no C++ types, no global
 * "last error" cross this boundary. Strings returned by the API are owned by the object they
 * come from and live until it is freed.
 * This header includes only <stddef.h> and <stdint.h>.
 */
#ifndef M2D_H
#define M2D_H

#include <stddef.h>
#include <stdint.h>

/* M2D_API marks the functions libm2d.so exports: the library is built with hidden visibility
 * (and a version script), so these are its only dynamic symbols. */
#if defined(_WIN32)
#define M2D_API
#elif defined(__GNUC__) || defined(__clang__)
#define M2D_API __attribute__((visibility("default")))
#else
#define M2D_API
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef enum m2d_status {
  M2D_STATUS_OK = 0,
  M2D_STATUS_BAD_ARGUMENT = 1,  /* a parameter out of its documented range, a NULL pointer */
  M2D_STATUS_BAD_FILE = 2,      /* corrupt, truncated or wrong kind of file or buffer */
  M2D_STATUS_IO_ERROR = 3,      /* cannot open, read or write */
  M2D_STATUS_UNSUPPORTED = 4,   /* valid but not handled by this build (newer version, codec) */
  M2D_STATUS_OUT_OF_MEMORY = 5,
  M2D_STATUS_INTERNAL = 6
} m2d_status;

typedef struct m2d_error {
  m2d_status status;
  char message[512];
} m2d_error;

typedef struct m2d_model m2d_model;
typedef struct m2d_context m2d_context;
typedef struct m2d_result m2d_result;

/* The library version, e.g. "0.2.0" (CMake's project version). */
M2D_API const char* m2d_version(void);

/* Opens a weight file and a dance library folder (library.json); K must match.
 * The model is immutable and thread-safe; close it after every context on it is freed. */
M2D_API m2d_status m2d_model_open(const char* weights_path, const char* library_dir, m2d_model** out, m2d_error* err);
/* The arithmetic of the encoder and predictor (docs/precision.md). BF16 needs AVX-512 BF16, INT8
 * AVX-512 VNNI; a CPU without it runs FP32 (m2d_model_precision says which runs). INT8 needs a
 * weight file from `m2d-convert quantize` (else BAD_ARGUMENT). */
typedef enum m2d_precision {
  M2D_PRECISION_FP32 = 0,  /* the default */
  M2D_PRECISION_BF16 = 1,  /* bf16 weights and layer inputs, fp32 sums: ~0.5x the time of fp32 */
  M2D_PRECISION_INT8 = 2   /* s8 weights, u8 layer inputs, s32 sums, fp32 epilogues (a quantised file) */
} m2d_precision;
/* m2d_model_open with a precision; any other value than the enum's is BAD_ARGUMENT. */
M2D_API m2d_status m2d_model_open_precision(const char* weights_path, const char* library_dir, m2d_precision precision,
                                            m2d_model** out, m2d_error* err);
/* What the opened model computes in (FP32 where BF16 was asked for and the CPU lacks it). */
M2D_API m2d_precision m2d_model_precision(const m2d_model* model);
M2D_API void m2d_model_close(m2d_model* model);
/* K, the number of dance phrases the predictor chooses from. */
M2D_API int m2d_model_num_classes(const m2d_model* model);
/* The model and its dance library as the choreographies name them, never by a path:
 * {"model": {"id", "file", "checksum"}, "library": {"id", "file", "checksum"}}, where file is
 * the base name and checksum "xxh64:<16 hex digits>" (docs/choreography.md). NUL-terminated
 * JSON, owned by model. */
M2D_API const char* m2d_model_identity_json(const m2d_model* model);

typedef struct m2d_context_options {
  int threads;         /* OpenMP threads for this context's work; 0 = physical cores (default 0) */
  int max_batch;       /* phrases encoded at once; sizes the workspace (default 8) */
  int top_k;           /* alternatives per phrase in the choreography (default 5) */
  float lambda;        /* transition weight in Viterbi decoding (default 1) */
  int no_repeat;       /* 1 forbids the same dance phrase twice in a row (default 0) */
  int beats;           /* beat tracker: M2D_BEATS_M2D (default: downbeats, meter, phrases in bars) or
                          M2D_BEATS_LIBROSA (librosa 0.9.2's beats, the choreography of earlier versions) */
} m2d_context_options;

enum { M2D_BEATS_M2D = 0, M2D_BEATS_LIBROSA = 1 };

/* Fills `options` with the defaults above. */
M2D_API void m2d_context_options_default(m2d_context_options* options);
/* Workspace bytes a context with these options needs on this model (what create allocates). */
M2D_API size_t m2d_context_workspace_bytes(const m2d_model* model, const m2d_context_options* options);
/* options may be NULL (defaults). */
M2D_API m2d_status m2d_context_create(const m2d_model* model, const m2d_context_options* options, m2d_context** out,
                              m2d_error* err);
M2D_API void m2d_context_free(m2d_context* context);

/* Analyses a song (decode, resample, phrases), encodes and predicts every phrase, decodes the
 * sequence, and returns the choreography. `name` is the song's name in the result (the file
 * name for the _file variant). The memory variant reads any format libsndfile reads. */
M2D_API m2d_status m2d_context_choreograph_file(m2d_context* context, const char* audio_path, m2d_result** out,
                                        m2d_error* err);
M2D_API m2d_status m2d_context_choreograph_memory(m2d_context* context, const void* data, size_t bytes, const char* name,
                                          m2d_result** out, m2d_error* err);

/* The choreography as a JSON document (docs/choreography.md), NUL-terminated, owned by result. */
M2D_API const char* m2d_result_json(const m2d_result* result);
M2D_API int m2d_result_num_phrases(const m2d_result* result);
M2D_API double m2d_result_tempo(const m2d_result* result);
M2D_API void m2d_result_free(m2d_result* result);

/* Runs the raw graph on encoder inputs x [n,1,128,128] (float32, normalised) and writes the
 * predictor's logits [n,K] and the embeddings u [n,E] (either may be NULL). n <= max_batch. */
M2D_API m2d_status m2d_context_infer(m2d_context* context, const float* x, int n, float* logits, float* u, m2d_error* err);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* M2D_H */
